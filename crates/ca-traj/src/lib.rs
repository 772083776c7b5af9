//! ca-traj (work in progress).
