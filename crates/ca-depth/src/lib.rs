//! Depth-space core of `ca` (SPEC §3; Flacco, Kröger, De Luca, Khatib, ICRA 2012):
//! the camera model, depth frames, collision primitives, the distance kernel with the
//! occlusion rule and repulsive vectors, the obstacle-velocity estimate with the rotation of
//! the repulsive direction, and the robot self-filter.
//!
//! ```
//! use ca_depth::{Camera, CameraIntrinsics, ControlSphere, DepthFrame, DistanceKernel,
//!                PointDistance, RepulsionParams};
//!
//! let camera = Camera::new(CameraIntrinsics::kinect_vga())?;
//! // A wall 2 m in front of the camera, as it would come from a 16-bit PNG in millimetres.
//! let frame = DepthFrame::from_mm_u16(640, 480, &vec![2000; 640 * 480])?;
//! let params = RepulsionParams { rho_m: 0.4, alpha: 6.0, v_max_m_s: 0.5 };
//! let mut kernel = DistanceKernel::new(&camera, params, 8)?;
//! // A control sphere of radius 0.1 m whose centre is 0.3 m in front of the wall.
//! let spheres = [ControlSphere { center_in_camera_m: [0.0, 0.0, 1.7], radius_m: 0.1 }];
//! let mut out = [PointDistance::default()];
//! kernel.compute(&frame, &spheres, &mut out)?;
//! let d = out[0].min_distance_m.unwrap();
//! assert!((d - 0.2).abs() < 1e-4);
//! // The repulsion pushes the point away from the wall, towards the camera (−z), with the
//! // magnitude of the closest pixel: v(0.2 m) = v_max / 2 for ρ = 0.4 m.
//! let rep = out[0].repulsive_in_camera_m_s;
//! assert!(rep[2] < 0.0 && (rep[2] + 0.25).abs() < 1e-3);
//! # Ok::<(), ca_depth::DepthError>(())
//! ```
#![warn(missing_docs)]
// `!(x > y)` is deliberate throughout the crate: unlike `x <= y` it is also true for NaN,
// which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod camera;
mod error;
mod frame;
mod geometry;
mod kernel;
mod moving;
mod noise;
mod ray_cast;
mod self_filter;

pub use camera::{Camera, CameraIntrinsics, PixelWindow};
pub use error::DepthError;
pub use frame::{quantise_mm_slice, DepthFrame, MAX_FRAME_PIXELS};
pub use geometry::{Capsule, Primitive, Sphere};
pub use kernel::{
    repulsive_magnitude, CameraInput, CameraRig, CandidateSet, ClearingContext, ClearingFrame,
    ControlSphere, Coverage, DistanceKernel, MultiCameraKernel, MultiCandidateSet,
    MultiPointDistance, PointDistance, RepulsionParams, WorldSphere, MAX_CAMERAS, NEAR_LIMIT_M,
};
pub use moving::{
    rotate_repulsive, ObstacleVelocityEstimator, ObstacleVelocityParams, HEAD_ON_BLEND_SIN,
    HEAD_ON_SIN,
};
pub use noise::DepthNoise;
pub use ray_cast::{RayCaster, RowCaster};
pub use self_filter::{SelfFilter, REMOVED_M};
