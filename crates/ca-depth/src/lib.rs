//! Depth-space core of `ca` (SPEC §3; Flacco, Kröger, De Luca, Khatib, ICRA 2012):
//! the camera model, depth frames, collision primitives, the distance kernel with the
//! occlusion rule and repulsive vectors, the obstacle-velocity estimate with the rotation of
//! the repulsive direction, and the robot self-filter.
//!
//! ```
//! use ca_depth::{Camera, CameraIntrinsics, Primitive, Sphere};
//! use nalgebra::Point3;
//!
//! let camera = Camera::new(CameraIntrinsics::kinect_vga())?;
//! let ball = Primitive::Sphere(Sphere { center: Point3::new(0.0, 0.0, 2.0), radius_m: 0.1 });
//! let window = ball.image_window(&camera, 0.05).unwrap();
//! assert!(window.contains(314, 235));
//! assert!((ball.ray_hit_depth(0.0, 0.0).unwrap() - 1.9).abs() < 1e-12);
//! # Ok::<(), ca_depth::DepthError>(())
//! ```
#![warn(missing_docs)]

mod camera;
mod error;
mod frame;
mod geometry;

pub use camera::{Camera, CameraIntrinsics, PixelWindow};
pub use error::DepthError;
pub use frame::DepthFrame;
pub use geometry::{Capsule, Primitive, Sphere};
