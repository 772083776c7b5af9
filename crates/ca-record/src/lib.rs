//! ca-record (work in progress).
