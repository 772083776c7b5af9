//! The `ca` depth-space collision-avoidance controller as a library (SPEC §1, §10): the
//! per-frame [`perception`] (self-filter with the arm at capture time, support filter,
//! distance kernel, obstacle velocity and rotation), the control law ([`controller`]: task,
//! repulsion, DLS, null space, body constraints, return, limit shaping, the trajectory
//! stage), the fault policy ([`faults`]) and the per-cycle [`core`], built from plain
//! [`settings`]. Its boundaries are traits ([`io`]): a [`DepthSource`], a [`RobotBackend`]
//! and a [`RecordSink`]; the `ca-daemon` binary plugs in the simulated Kinect and LWR, MCAP
//! recordings and the MCAP recorder, and drives them in lockstep, in real time or as a replay.
//!
//! It depends on `ca-depth`, `ca-kin`, `ca-traj` and general-purpose crates only.
//!
//! # A tour
//!
//! The controller against a hand-written depth source, a flat wall 15 cm behind the tool as
//! a camera one metre in front of the tool sees it, and a hand-written arm that integrates
//! the commanded joint velocities. Half a second of 1 kHz cycles, a frame every 33 ms; the
//! wall repels the tool, which backs away from it towards the camera.
//!
//! ```
//! use ca_control::{
//!     CapturedFrame, CommandRejected, ControlCore, Controller, DepthSource, JointSample,
//!     Perception, PerceptionResult, RobotBackend, Settings,
//! };
//! use ca_depth::{Camera, CameraIntrinsics};
//! use ca_kin::{Chain, LinkPoses};
//! use nalgebra::{Isometry3, Point3, Vector3};
//!
//! /// A wall perpendicular to the optical axis: every pixel at the same planar depth.
//! struct Wall { camera: Camera, world_from_camera: Isometry3<f64>, depth_m: f32 }
//!
//! impl DepthSource for Wall {
//!     type Scene = (); // sees the real world, nothing of the backend's
//!     fn camera(&self) -> &Camera { &self.camera }
//!     fn world_from_camera(&self) -> &Isometry3<f64> { &self.world_from_camera }
//!     fn capture(&mut self, t_ns: u64, _: &(), out: &mut CapturedFrame) -> anyhow::Result<bool> {
//!         out.stamp_ns = t_ns;
//!         out.depth.depth_m_mut().fill(self.depth_m);
//!         Ok(true)
//!     }
//! }
//!
//! /// An arm that follows the commanded joint velocities exactly.
//! struct Arm { q_rad: [f64; 7] }
//!
//! impl RobotBackend for Arm {
//!     type Scene = ();
//!     fn measured_rad(&mut self, _t_ns: u64) -> [f64; 7] { self.q_rad }
//!     fn command(&mut self, _t_ns: u64, c: &JointSample, period_ns: u64)
//!         -> Result<(), CommandRejected> {
//!         let dt_s = period_ns as f64 * 1e-9;
//!         for (q, v) in self.q_rad.iter_mut().zip(&c.velocity_rad_s) {
//!             *q += v * dt_s;
//!         }
//!         Ok(())
//!     }
//!     fn scene(&self) -> &() { &() }
//! }
//!
//! let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
//! let chain = Chain::from_urdf_path(urdf.as_ref())?;
//! let start_q_rad = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
//! let mut poses = LinkPoses::new(&chain);
//! chain.forward(&start_q_rad, &mut poses);
//! let tool0 = Point3::from(poses.world_from_tool().translation.vector);
//!
//! // The camera 1 m in front of the tool (+x), looking back at it, image +y down.
//! let eye = tool0 + Vector3::x();
//! let world_from_camera = Isometry3::face_towards(&eye, &tool0, &-Vector3::z());
//! let camera = Camera::new(CameraIntrinsics {
//!     width: 160, height: 120, fx: 140.0, fy: 140.0, cx: 79.5, cy: 59.5,
//! })?;
//! let mut source = Wall { camera, world_from_camera, depth_m: 1.15 };
//! let mut arm = Arm { q_rad: start_q_rad };
//!
//! let (period_ns, frame_period_ns) = (1_000_000, 33_000_000);
//! let settings = Settings::new(start_q_rad, period_ns, frame_period_ns);
//! let mut perception =
//!     Perception::new(&settings.perception, chain.clone(), source.camera(), world_from_camera)?;
//! let (events, _fault_log) = crossbeam_channel::bounded(64);
//! let controller = Controller::new(&settings, chain)?;
//! // `()` records nothing; the daemon passes its MCAP recorder.
//! let mut core = ControlCore::new(&settings, controller, (), events, false);
//!
//! let mut frame = CapturedFrame::new(source.camera());
//! let mut result = PerceptionResult::default();
//! let (mut tool, mut first_m, mut last_m) = (tool0, None, None);
//! for k in 0..500 {
//!     let t_ns = k * period_ns;
//!     let q = arm.measured_rad(t_ns);
//!     if t_ns.is_multiple_of(frame_period_ns) && source.capture(t_ns, &(), &mut frame)? {
//!         // The arm at capture time is the arm now: this source has no latency.
//!         perception.process(&frame.depth, frame.stamp_ns, &q, &mut result);
//!         core.apply_result(&result, t_ns);
//!         last_m = result.min_distance_m();
//!         first_m = first_m.or(last_m);
//!     }
//!     let (out, _status) = core.cycle(t_ns, &q);
//!     tool = out.tool_in_world;
//!     let command = out.command;
//!     let verdict = arm.command(t_ns, &command, period_ns);
//!     core.backend_fault(verdict.is_err(), t_ns);
//! }
//! // The wall is at x = tool0.x − 0.15 m: the tool moved away from it (towards the camera,
//! // +x), the arm's nearest perceived distance grew, and no fault stopped it.
//! let (first_m, last_m) = (first_m.unwrap(), last_m.unwrap());
//! assert!(first_m < 0.25, "the wall is within reach: {first_m} m");
//! assert!(tool.x - tool0.x > 0.03, "moved {:.3} m away", tool.x - tool0.x);
//! assert!(last_m > first_m + 0.03, "{first_m} m -> {last_m} m");
//! assert_eq!(core.faults().counts().total, 0);
//! # Ok::<(), anyhow::Error>(())
//! ```
#![warn(missing_docs)]

pub mod controller;
pub mod core;
pub mod faults;
pub mod history;
pub mod io;
pub mod per_cycle;
pub mod perception;
pub mod settings;
pub mod speed_bound;
pub mod ssm;
pub mod ssm_extent;
pub mod support;

pub use crate::controller::{joint_limits, ControlInput, ControlOutput, Controller};
pub use crate::core::{ControlCore, CoreStats, FaultEvent};
pub use crate::faults::{FaultCounts, FaultEdge, FaultKind, FaultMonitor};
pub use crate::history::JointHistory;
pub use crate::io::{
    CapturedFrame, CommandRejected, CycleRecord, DepthSource, RecordSink, RobotBackend, Scene,
};
pub use crate::per_cycle::{CameraCandidates, CandidateQueue, FrameCandidates, PerCycle};
pub use crate::perception::{
    control_point_specs, Perception, PerceptionResult, PointResult, MAX_POINTS,
};
pub use crate::settings::{
    ControlConfig, FaultPolicy, PerceptionConfig, Settings, TrajectoryConfig,
};
pub use crate::ssm::{
    DepthUncertainty, HumanSpeedSource, PointSafety, SafetyConfig, SafetyMode, SafetyRecord,
    SafetyState, Ssm, SsmTerms,
};
pub use crate::support::SupportFilter;
pub use ca_traj::JointSample;
