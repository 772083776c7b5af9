//! ca-kin (work in progress).
