//! Jerk-limited trajectory stage of the ca controller (SPEC §5 steps 4–5): joint-velocity
//! targets in, a smooth joint command (position, velocity, acceleration) out every control
//! cycle, never breaking a velocity, acceleration, jerk or position limit.
//!
//! Execution runs on the upstream Ruckig library (velocity interface, joints phase- or
//! time-synchronised), compiled by the `ruckig` crate and called through our bridge, kept
//! behind one private type in `backend.rs`.
//! Position limits — which the community Ruckig ignores — are enforced here: the target is
//! shaped with the closed-form stopping distance of a jerk-limited stop, and a guard checks
//! every proposed state against the exact excursion of the time-optimal stop from it (see
//! [`TrajectoryStage`] and [`max_speed_for_stop_distance`]).
//!
//! Stopping distance (a = 0, speed v, bounds A, J): v·√(v/J) if v ≤ A²/J, else
//! v²/(2A) + v·A/(2J); stop time 2√(v/J), resp. v/A + A/J. From a general state (v, a) the
//! stop is three constant-jerk phases (documented on the private `BrakeProfile`), used for
//! the guard, for [`stop_time_bound_s`] and for the safe stop when Ruckig fails.
//!
//! Allocation: none after `new`, on the Rust or the C++ side: Ruckig runs through our own
//! bridge to the upstream core with the seven degrees of freedom fixed at compile time
//! (`ruckig::Ruckig<7>`, all `std::array`; see `backend.rs`). The integration test
//! `tests/alloc.rs` counts both sides, `tests/bridge.rs` checks the bridge against the
//! `ruckig` crate's own wrapper bit for bit, and `benches/trajectory.rs` prices an update.
//! The stage is not `Send` (the C++ object is not): build it on the thread that runs the
//! control loop.
//!
//! ```compile_fail
//! fn needs_send<T: Send>() {}
//! needs_send::<ca_traj::TrajectoryStage>();
//! ```
//!
//! ```
//! use ca_traj::{JointLimits, JointSample, Status, TrajectoryStage};
//!
//! let limits = JointLimits {
//!     max_velocity_rad_s: [1.9, 1.9, 2.2, 2.2, 3.5, 3.2, 3.2],
//!     max_acceleration_rad_s2: [5.0; 7],
//!     max_jerk_rad_s3: [50.0; 7],
//!     position_min_rad: [-2.9, -2.0, -2.9, -2.0, -2.9, -2.0, -2.9],
//!     position_max_rad: [2.9, 2.0, 2.9, 2.0, 2.9, 2.0, 2.9],
//! };
//! let start = JointSample::at_rest([0.0; 7]);
//! let mut stage = TrajectoryStage::new(limits, 1_000_000, &start)?; // 1 kHz
//! let mut out = JointSample::default();
//! let target = [0.5, -0.3, 0.0, 0.2, 0.0, 0.0, 1.0]; // rad/s
//! let mut cycles = 0;
//! while stage.update(&target, &mut out) != Status::Reached {
//!     cycles += 1;
//!     assert!(cycles < 2000);
//! }
//! assert!((out.velocity_rad_s[6] - 1.0).abs() < 1e-9);
//!
//! // Stop and hold.
//! stage.request_stop();
//! let bound_s = ca_traj::stop_time_bound_s(stage.limits(), stage.state());
//! let mut t_s = 0.0;
//! while stage.update(&target, &mut out) != Status::Stopped {
//!     t_s += 1e-3;
//! }
//! assert!(t_s <= bound_s + 1e-3);
//! assert_eq!(out.velocity_rad_s, [0.0; 7]);
//! # Ok::<(), ca_traj::TrajError>(())
//! ```
#![warn(missing_docs)]

// The upstream core's compiled sources are in the `ruckig` crate's static library: naming
// the crate here links it, after our bridge, which calls into it.
extern crate ruckig as _;

mod backend;
mod brake;
mod bridge;
mod error;
mod limits;
mod stage;

pub use error::TrajError;
pub use limits::{max_speed_for_stop_distance, JointLimits, JointSample, DOF};
pub use stage::{
    joint_stop_bound, stop_time_bound_s, JointStopBound, SafeStopCause, Status, TrajectoryStage,
    POSITION_MARGIN_RAD,
};
