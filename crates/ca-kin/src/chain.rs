//! The serial chain: flat fixed-size model, forward kinematics and Jacobians.

use std::io::Read;
use std::path::Path;

use ca_depth::Primitive;
use nalgebra::{Isometry3, Point3, SMatrix, Unit, UnitQuaternion, Vector3};

use crate::error::KinError;
use crate::urdf_load;

/// 3×7 matrix (point Jacobian); nalgebra names aliases only up to 6.
pub type Matrix3x7<T> = SMatrix<T, 3, 7>;
/// 6×7 matrix (tool Jacobian).
pub type Matrix6x7<T> = SMatrix<T, 6, 7>;
/// 7×6 matrix (pseudo-inverse of the tool Jacobian).
pub type Matrix7x6<T> = SMatrix<T, 7, 6>;
/// 7×7 matrix (null-space projector).
pub type Matrix7<T> = SMatrix<T, 7, 7>;

/// Number of movable joints of the arm (KUKA LWR IV: A1..A7).
pub const DOF: usize = 7;

/// Capacity for links along the chain (base, 7 joint links, flange and tool frames); the
/// arrays in [`Chain`] and [`LinkPoses`] have this fixed size so that no per-cycle call
/// allocates.
pub const MAX_LINKS: usize = 16;

/// Largest URDF file read, bytes (ours is a few kB).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// A serial kinematic chain with [`DOF`] revolute joints, loaded once from URDF.
///
/// Link 0 is the URDF root link; its frame is the world (= robot base) frame. Link `i > 0`
/// is the child of the `i`-th joint along the chain (movable or fixed); its frame is that
/// joint's frame, as in URDF. The last link is the tip (tool) link.
///
/// All per-cycle methods ([`Chain::forward`], [`Chain::tool_jacobian`],
/// [`Chain::point_jacobian`], [`Chain::collision_primitives`]) work on fixed-size arrays:
/// no allocation, no locks, no panics (NaN in gives NaN out, never a panic).
#[derive(Debug, Clone)]
pub struct Chain {
    pub(crate) link_names: Vec<String>,
    pub(crate) joint_names: [String; DOF],
    pub(crate) num_links: usize,
    /// `parent_from_link[i]`: pose of link `i` in link `i − 1` at zero joint angle (the URDF
    /// joint origin), metres; entry 0 is the identity.
    pub(crate) parent_from_link: [Isometry3<f64>; MAX_LINKS],
    /// Index of the movable joint whose child is link `i`, if any.
    pub(crate) joint_of_link: [Option<usize>; MAX_LINKS],
    /// Index of the child link of movable joint `j`.
    pub(crate) link_of_joint: [usize; DOF],
    /// Unit rotation axis of joint `j`, in its child link's frame.
    pub(crate) axis_in_link: [Unit<Vector3<f64>>; DOF],
    pub(crate) position_min_rad: [f64; DOF],
    pub(crate) position_max_rad: [f64; DOF],
    pub(crate) max_velocity_rad_s: [f64; DOF],
    pub(crate) max_effort_nm: [f64; DOF],
    /// Collision primitives in their link's frame, with the link index.
    pub(crate) primitives_in_link: Vec<(usize, Primitive)>,
    pub(crate) ignored_collision_elements: usize,
}

impl Chain {
    /// Loads a chain from a URDF file.
    ///
    /// # Errors
    /// [`KinError::Read`] if the file cannot be read, otherwise as [`Chain::from_urdf_str`].
    pub fn from_urdf_path(path: &Path) -> Result<Chain, KinError> {
        let read_err = |source| KinError::Read {
            path: path.to_path_buf(),
            source,
        };
        // Bounded: the path may come from a recording's embedded config (or be /dev/zero).
        let mut text = String::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_URDF_BYTES + 1).read_to_string(&mut text))
            .map_err(read_err)?;
        if text.len() as u64 > MAX_URDF_BYTES {
            return Err(read_err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("larger than {MAX_URDF_BYTES} bytes"),
            )));
        }
        Chain::from_urdf_str(&text)
    }

    /// Loads a chain from URDF text.
    ///
    /// The robot must be one serial chain (every link has at most one child joint, one root)
    /// with exactly [`DOF`] revolute or continuous joints; fixed joints are kept as links.
    /// Collision geometry becomes [`Primitive`]s as described in the crate docs.
    ///
    /// # Errors
    /// [`KinError::Parse`] for malformed XML/URDF, [`KinError::NotSerial`],
    /// [`KinError::UnsupportedJoint`], [`KinError::JointCount`], [`KinError::TooManyLinks`],
    /// [`KinError::BadJoint`] or [`KinError::BadGeometry`] for a URDF we cannot use.
    pub fn from_urdf_str(text: &str) -> Result<Chain, KinError> {
        let robot = urdf_rs::read_from_string(text).map_err(|err| KinError::Parse {
            message: one_line(&err.to_string()),
        })?;
        urdf_load::chain_from_robot(&robot)
    }

    /// Names of the movable joints, base to tip.
    pub fn joint_names(&self) -> &[String; DOF] {
        &self.joint_names
    }

    /// Names of all links along the chain, base to tip; the index is the link index.
    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }

    /// Number of links along the chain (including the base and fixed frames).
    pub fn num_links(&self) -> usize {
        self.num_links
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_names.iter().position(|n| n == name)
    }

    /// Index of the child link of movable joint `joint` (0-based, base to tip); `None` if
    /// `joint >= DOF`.
    pub fn joint_link(&self, joint: usize) -> Option<usize> {
        self.link_of_joint.get(joint).copied()
    }

    /// Name of the last link of the chain (the tool frame for `models/lwr4.urdf`).
    pub fn tip_link(&self) -> &str {
        self.link_names.last().map_or("", String::as_str)
    }

    /// Lower position limits, rad (`−∞` for continuous joints).
    pub fn position_min_rad(&self) -> [f64; DOF] {
        self.position_min_rad
    }

    /// Upper position limits, rad (`+∞` for continuous joints).
    pub fn position_max_rad(&self) -> [f64; DOF] {
        self.position_max_rad
    }

    /// Velocity limits, rad/s (URDF `limit/@velocity`).
    pub fn max_velocity_rad_s(&self) -> [f64; DOF] {
        self.max_velocity_rad_s
    }

    /// Effort limits, N·m (URDF `limit/@effort`).
    pub fn max_effort_nm(&self) -> [f64; DOF] {
        self.max_effort_nm
    }

    /// Forward kinematics: writes `world_from_link` of every link for joint angles `q`
    /// (rad). No allocation.
    pub fn forward(&self, q: &[f64; DOF], poses: &mut LinkPoses) {
        poses.num_links = self.num_links;
        poses.world_from_link[0] = Isometry3::identity();
        for i in 1..self.num_links {
            let mut pose = poses.world_from_link[i - 1] * self.parent_from_link[i];
            if let Some(j) = self.joint_of_link[i] {
                pose.rotation *= UnitQuaternion::from_axis_angle(&self.axis_in_link[j], q[j]);
            }
            poses.world_from_link[i] = pose;
        }
    }

    /// Position Jacobian (m/rad, world frame) of the point `point_in_link` (metres, frame of
    /// link `link`) with respect to the joint angles: ṗ = J·q̇. Columns of joints after the
    /// link are zero; an out-of-range `link` gives the zero matrix.
    pub fn point_jacobian(
        &self,
        poses: &LinkPoses,
        link: usize,
        point_in_link: &Point3<f64>,
    ) -> Matrix3x7<f64> {
        let mut jac = Matrix3x7::zeros();
        if link >= self.num_links {
            return jac;
        }
        let point_in_world = poses.world_from_link(link) * point_in_link;
        for j in 0..DOF {
            let joint_link = self.link_of_joint[j];
            if joint_link > link {
                break;
            }
            let (axis_in_world, origin_in_world) = self.joint_axis_in_world(poses, j);
            let col = axis_in_world.cross(&(point_in_world.coords - origin_in_world));
            jac.set_column(j, &col);
        }
        jac
    }

    /// Geometric Jacobian of the tool (tip link) frame in the world/base frame, rows
    /// `vx vy vz` (m/rad, velocity of the tool origin) and `wx wy wz` (rad/rad): [v; ω] = J·q̇.
    pub fn tool_jacobian(&self, poses: &LinkPoses) -> Matrix6x7<f64> {
        let mut jac = Matrix6x7::zeros();
        let tip = self.num_links.saturating_sub(1);
        let tool_in_world = poses.world_from_link(tip).translation.vector;
        for j in 0..DOF {
            let (axis, origin) = self.joint_axis_in_world(poses, j);
            let v = axis.cross(&(tool_in_world - origin));
            jac.fixed_view_mut::<3, 1>(0, j).copy_from(&v);
            jac.fixed_view_mut::<3, 1>(3, j).copy_from(&axis);
        }
        jac
    }

    /// Number of collision primitives of the whole chain.
    pub fn num_primitives(&self) -> usize {
        self.primitives_in_link.len()
    }

    /// A buffer for [`Self::collision_primitives`]: one zero-radius placeholder per
    /// primitive. Allocates: build it once, outside the per-cycle path.
    pub fn primitive_buffer(&self) -> Vec<Primitive> {
        let placeholder = Primitive::Sphere(ca_depth::Sphere {
            center: Point3::origin(),
            radius_m: 0.0,
        });
        vec![placeholder; self.num_primitives()]
    }

    /// How many of the first primitives belong to the base and link 1, which sit on the
    /// mount (primitives are ordered by link): they touch the table by construction, so
    /// table and floor checks skip them.
    pub fn mounted_primitives(&self) -> usize {
        self.primitives_in_link
            .iter()
            .take_while(|(link, _)| *link <= 1)
            .count()
    }

    /// Link index that collision primitive `i` is attached to (`None` if out of range).
    pub fn primitive_link(&self, i: usize) -> Option<usize> {
        self.primitives_in_link.get(i).map(|(link, _)| *link)
    }

    /// Collision elements of the URDF that were not turned into primitives (meshes).
    pub fn ignored_collision_elements(&self) -> usize {
        self.ignored_collision_elements
    }

    /// Writes the chain's collision primitives in frame F (metres), given `f_from_world`
    /// (the identity for the world frame, `camera_from_world` for the camera frame).
    ///
    /// Writes `min(out.len(), num_primitives())` entries and returns that count. No
    /// allocation.
    pub fn collision_primitives(
        &self,
        poses: &LinkPoses,
        f_from_world: &Isometry3<f64>,
        out: &mut [Primitive],
    ) -> usize {
        let mut written = 0;
        for (slot, (link, prim)) in out.iter_mut().zip(&self.primitives_in_link) {
            let f_from_link = f_from_world * poses.world_from_link(*link);
            *slot = prim.transformed(&f_from_link);
            written += 1;
        }
        written
    }

    /// World-frame unit axis and a point on the axis (the child link origin) of joint `j`.
    fn joint_axis_in_world(&self, poses: &LinkPoses, j: usize) -> (Vector3<f64>, Vector3<f64>) {
        let frame = poses.world_from_link(self.link_of_joint[j]);
        (
            frame.rotation * self.axis_in_link[j].into_inner(),
            frame.translation.vector,
        )
    }
}

/// Poses of every link of a [`Chain`] in the world (= robot base) frame, metres; written by
/// [`Chain::forward`]. Fixed size, `Copy`-cheap, no heap.
#[derive(Debug, Clone)]
pub struct LinkPoses {
    /// One spare identity entry at index [`MAX_LINKS`] answers out-of-range queries.
    world_from_link: [Isometry3<f64>; MAX_LINKS + 1],
    num_links: usize,
}

impl LinkPoses {
    /// All-identity poses sized for `chain` (call [`Chain::forward`] before use).
    pub fn new(chain: &Chain) -> LinkPoses {
        LinkPoses {
            world_from_link: [Isometry3::identity(); MAX_LINKS + 1],
            num_links: chain.num_links,
        }
    }

    /// Pose of link `i` in the world frame; the identity for an index past the chain.
    pub fn world_from_link(&self, i: usize) -> &Isometry3<f64> {
        if i < self.num_links {
            &self.world_from_link[i]
        } else {
            &self.world_from_link[MAX_LINKS]
        }
    }

    /// Pose of the tool (tip link) frame in the world frame.
    pub fn world_from_tool(&self) -> &Isometry3<f64> {
        self.world_from_link(self.num_links.saturating_sub(1))
    }

    /// Number of links the poses describe.
    pub fn num_links(&self) -> usize {
        self.num_links
    }
}

/// Flattens a multi-line error message into one line.
fn one_line(message: &str) -> String {
    message.split_whitespace().collect::<Vec<_>>().join(" ")
}
