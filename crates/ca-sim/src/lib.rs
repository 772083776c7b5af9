//! ca-sim (work in progress).
