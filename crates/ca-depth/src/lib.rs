//! ca-depth (work in progress).
