//! Simulation for `ca` (SPEC §6): the lab scene, a scripted human and ball, a depth renderer,
//! the Kinect sensor model, a simulated KUKA LWR IV backend and the ground-truth monitor.
//!
//! World frame = robot base frame (z up, metres; the table top is z = 0); the camera frame is
//! the REP 103 optical frame (+x right, +y down, +z forward). Time is `u64` nanoseconds from
//! the caller's clock; nothing here reads the wall clock.
//!
//! Per control cycle: [`World::step`], [`SimLwr::command`], [`ground_truth`]. Per camera
//! frame: [`DepthRenderer::render`] then [`KinectNoise::apply`].
//!
//! ```
//! use ca_depth::{Camera, DepthFrame, Primitive, Sphere};
//! use ca_sim::{ground_truth, BallConfig, DepthRenderer, HumanConfig, KinectConfig, KinectNoise,
//!              LwrLimits, SceneConfig, SimLwr, World};
//! use nalgebra::Point3;
//!
//! let kinect = KinectConfig::default();
//! let mut world = World::new(&SceneConfig::default(), &HumanConfig::default(), &BallConfig::default())?;
//! let camera = Camera::new(kinect.intrinsics())?;
//! let mut renderer = DepthRenderer::new(&camera, &kinect.world_from_camera()?);
//! let mut noise = KinectNoise::new(&kinect)?;
//!
//! // A stand-in robot: one sphere where the tool is.
//! let tool = Point3::new(-0.6, 0.0, 0.4);
//! let robot = [Primitive::Sphere(Sphere { center: tool, radius_m: 0.08 })];
//! world.step(6_000_000_000, &tool); // t = 6 s: the human is reaching for the tool
//!
//! let mut frame = DepthFrame::new(kinect.width, kinect.height);
//! renderer.render(&world, &robot, &mut frame)?;
//! noise.apply(&mut frame, 180)?; // frame 180 at 30 Hz
//! assert!(frame.depth_m().iter().filter(|&&d| d > 0.0).count() > 100_000);
//!
//! let truth = ground_truth(&robot, 0, &world);
//! assert!(truth.human_m.unwrap() < 0.5);
//!
//! let limits = LwrLimits { position_min_rad: [-2.9; 7], position_max_rad: [2.9; 7],
//!                          max_velocity_rad_s: [1.9; 7] };
//! let mut arm = SimLwr::new(&limits, [0.0; 7], 1)?;
//! arm.command(&[0.001; 7], 1_000_000)?;
//! assert_eq!(arm.measured_rad(), [0.0; 7]); // one cycle late
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]
// `!(x > y)` is deliberate: it is also true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod config;
mod error;
mod human;
mod kinect;
mod lwr;
mod render;
mod script;
mod shapes;
mod silhouette;
mod ssm_truth;
mod truth;
mod world;

pub use config::{
    BallConfig, BodyConfig, BoxConfig, CapsuleConfig, HandScript, HumanConfig, Keyframe,
    KinectConfig, PassScript, PathScript, PlaneConfig, SceneConfig, Side, SphereConfig,
};
pub use error::{SimError, SimFault};
pub use human::HUMAN_PRIMITIVES;
pub use kinect::KinectNoise;
pub use lwr::{LwrLimits, SimLwr, MAX_DELAY_CYCLES};
pub use render::DepthRenderer;
pub use shapes::{
    distance_primitive_primitive, distance_primitive_shape, HalfSpace, OrientedBox, SceneShape,
};
pub use ssm_truth::{closest_pair_human, ClosestPair, PairMotion, SsmTruth};
pub use truth::{ground_truth, GroundTruthSample};
pub use world::{ShapeRole, StaticShape, World};
