//! Kinematics of the KUKA LWR IV for depth-space collision avoidance (SPEC §4).
//!
//! A [`Chain`] is loaded once from URDF (`models/lwr4.urdf`) into flat fixed-size arrays.
//! Per control cycle the caller runs [`Chain::forward`] into a caller-owned [`LinkPoses`],
//! then asks for the tool Jacobian, point Jacobians, control-point positions and collision
//! primitives; none of these calls allocates, locks or panics.
//!
//! Frames and units: the world frame is the robot base frame (URDF root link), z up,
//! metres; joint angles in rad. Jacobian rows are `vx vy vz` (m/rad) then `wx wy wz`.
//!
//! Collision primitives ([`ca_depth::Primitive`]) come from each link's URDF `<collision>`
//! elements: a cylinder (or URDF capsule) of length L and radius r along its local z becomes
//! the capsule whose segment is the cylinder axis (±L/2) with radius r; a sphere stays a
//! sphere; a box becomes its circumscribed sphere; meshes are skipped and counted
//! ([`Chain::ignored_collision_elements`]). Spheres contained in another primitive of the
//! same link (the end caps that make a cylinder a capsule for standard URDF tools) are
//! dropped. For `models/lwr4.urdf` this gives one primitive per link: capsules of radius
//! 0.07 m for links 0–5, a 0.07 m sphere at A6 and a 0.04 m flange capsule ending at the
//! flange face; the base capsule stops 0.01 m above the table.
//!
//! The control law (SPEC §5) uses [`dls_inverse_6x7`] (damping grows as the smallest
//! singular value drops below ε), [`null_space_projector`], [`ControlPoints`] (spheres for
//! the distance kernel, tool point first) and [`TableAvoidance`] (paper §V).
//!
//! ```
//! use ca_kin::{
//!     default_control_points, dls_inverse_6x7, null_space_projector, Chain, ControlPoints,
//!     DampingParams, LinkPoses, TableAvoidance, TableAvoidanceParams,
//! };
//! use nalgebra::{Point3, Vector6};
//!
//! let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
//! let chain = Chain::from_urdf_path(std::path::Path::new(urdf))?;
//! let points = ControlPoints::new(&chain, &default_control_points())?;
//! let table = TableAvoidance::new(&chain, &TableAvoidanceParams::default())?;
//!
//! // Set-up (may allocate).
//! let mut poses = LinkPoses::new(&chain);
//! let mut centres = vec![Point3::origin(); points.len()];
//!
//! // One control cycle (no allocation).
//! let q = [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0];
//! chain.forward(&q, &mut poses);
//! let jac = chain.tool_jacobian(&poses);
//! let jac_pinv = dls_inverse_6x7(&jac, &DampingParams::default());
//! let null = null_space_projector(&jac, &jac_pinv);
//! points.positions_in_world(&poses, &mut centres);
//! let task = Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0); // m/s, rad/s
//! let qdot = jac_pinv * task + null * nalgebra::SVector::from(table.gradient(&chain, &poses));
//! assert!(((jac * qdot) - task).norm() < 1e-9);
//! assert_eq!(centres[0], poses.world_from_tool().translation.vector.into());
//! # Ok::<(), ca_kin::KinError>(())
//! ```

#![warn(missing_docs)]

mod chain;
mod dls;
mod error;
mod points;
mod urdf_load;

pub use chain::{Chain, LinkPoses, Matrix3x7, Matrix6x7, Matrix7, Matrix7x6, DOF, MAX_LINKS};
pub use dls::{
    dls_inverse_6x7, dls_inverse_6x7_with_info, null_space_projector, DampingParams, DlsInfo,
};
pub use error::KinError;
pub use points::{
    default_control_points, ControlPointSpec, ControlPoints, TableAvoidance, TableAvoidanceParams,
    TablePointSpec,
};
