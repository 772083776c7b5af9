//! Configuration sections of the simulator: `[camera]`, `[scene]`, `[human]`, `[ball]`.
//!
//! Every struct is `deny_unknown_fields` with `Default`s matching SPEC §6 and the lab of the
//! paper (§VI); every key carries its unit. World frame = robot base frame, z up, metres.

use ca_depth::CameraIntrinsics;
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// `[camera]`: the simulated Kinect (SPEC §6). Defaults are the Kinect v1 depth camera.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinectConfig {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point column, pixels (pixel centres at integers).
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Nearest valid depth, metres (closer reads 0 = invalid).
    pub min_range_m: f64,
    /// Farthest valid depth, metres (farther reads 0 = invalid).
    pub max_range_m: f64,
    /// Projector–camera baseline b, metres; sets the disparity quantisation.
    pub baseline_m: f64,
    /// Disparity sub-pixel steps per pixel (8 for the Kinect: Δz ≈ z²/(8·f·b)).
    pub disparity_steps_per_px: f64,
    /// Master switch of every noise effect (axial noise, quantisation, dropouts). `false`
    /// gives the exact rendered depth, only clipped to the valid range.
    pub noise: bool,
    /// Constant term of the axial noise σ_z = a + c·(z − z0)², metres.
    pub axial_sigma_const_m: f64,
    /// Quadratic coefficient c of the axial noise, 1/m (σ in metres for z in metres).
    pub axial_sigma_quad_per_m: f64,
    /// Offset z0 of the quadratic axial noise term, metres.
    pub axial_sigma_offset_m: f64,
    /// Drop pixels at depth discontinuities (the Kinect's shadow/edge holes).
    pub edge_dropouts: bool,
    /// A 4-neighbour depth jump above this makes a pixel an edge pixel, metres.
    pub edge_jump_m: f64,
    /// Probability that an edge pixel reads invalid, 0..1.
    pub edge_dropout_probability: f64,
    /// Seed of the sensor noise; frame k uses the stream (seed, k).
    pub seed: u64,
    /// Camera optical centre in the world frame, metres.
    pub position_m: [f64; 3],
    /// Point the optical axis (+z) goes through, world frame, metres.
    pub look_at_m: [f64; 3],
    /// Phase of the frame clock, ms: the first frame is captured one period plus this after
    /// the session starts (several cameras are not synchronised), 0 ≤ phase < 10⁴.
    pub phase_ms: f64,
}

impl Default for KinectConfig {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 575.8,
            fy: 575.8,
            cx: 314.5,
            cy: 235.5,
            rate_hz: 30.0,
            min_range_m: 0.5,
            max_range_m: 4.0,
            baseline_m: 0.075,
            disparity_steps_per_px: 8.0,
            noise: true,
            axial_sigma_const_m: 0.0012,
            axial_sigma_quad_per_m: 0.0019,
            axial_sigma_offset_m: 0.4,
            edge_dropouts: false,
            edge_jump_m: 0.1,
            edge_dropout_probability: 0.5,
            seed: 1,
            // 2 m planar distance and 1.2 m height from the robot base (paper §VI), in front
            // of the arm (the lab start pose reaches toward −x), looking between the tool and
            // the place where the human stands.
            position_m: [-2.0, 0.0, 1.2],
            look_at_m: [-0.3, -0.15, 0.3],
            phase_ms: 0.0,
        }
    }
}

impl KinectConfig {
    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> CameraIntrinsics {
        CameraIntrinsics {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
        }
    }

    /// Frame period, nanoseconds (rounded).
    pub fn frame_period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }

    /// Camera pose in the world: `world_from_camera * point_in_camera = point_in_world`.
    ///
    /// Built from `position_m` and `look_at_m` in the REP 103 optical convention: +z is the
    /// viewing direction toward the target, +x = z × world-up (image right, the horizon stays
    /// level), +y = z × x (image down). Fails when the camera looks straight up or down or
    /// the target equals the position (no level horizon defined).
    pub fn world_from_camera(&self) -> Result<Isometry3<f64>, SimError> {
        let eye = Point3::from(self.position_m);
        let target = Point3::from(self.look_at_m);
        let z_axis = target - eye;
        if !(z_axis.norm() > 1e-9) {
            return Err(SimError::config(
                "camera.look_at_m",
                "equals camera.position_m",
            ));
        }
        let z_axis = z_axis.normalize();
        let x_axis = z_axis.cross(&Vector3::z());
        if !(x_axis.norm() > 1e-6) {
            return Err(SimError::config(
                "camera.look_at_m",
                "camera looks straight up or down; the horizon is undefined",
            ));
        }
        let x_axis = x_axis.normalize();
        let y_axis = z_axis.cross(&x_axis);
        let rotation = Rotation3::from_basis_unchecked(&[x_axis, y_axis, z_axis]);
        Ok(Isometry3::from_parts(
            Translation3::from(eye.coords),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ))
    }

    /// Checks ranges and finiteness; `new` of the sensor stages calls it.
    pub fn validate(&self) -> Result<(), SimError> {
        let positive = [
            ("camera.fx", self.fx),
            ("camera.fy", self.fy),
            ("camera.rate_hz", self.rate_hz),
            ("camera.min_range_m", self.min_range_m),
            ("camera.baseline_m", self.baseline_m),
            ("camera.disparity_steps_per_px", self.disparity_steps_per_px),
            ("camera.edge_jump_m", self.edge_jump_m),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::config(key, format!("must be > 0, got {value}")));
            }
        }
        let finite = [
            ("camera.cx", self.cx),
            ("camera.cy", self.cy),
            ("camera.axial_sigma_const_m", self.axial_sigma_const_m),
            ("camera.axial_sigma_quad_per_m", self.axial_sigma_quad_per_m),
            ("camera.axial_sigma_offset_m", self.axial_sigma_offset_m),
        ];
        for (key, value) in finite {
            if !value.is_finite() {
                return Err(SimError::config(key, "must be finite"));
            }
        }
        for (key, value) in [
            ("camera.axial_sigma_const_m", self.axial_sigma_const_m),
            ("camera.axial_sigma_quad_per_m", self.axial_sigma_quad_per_m),
        ] {
            if value < 0.0 {
                return Err(SimError::config(key, format!("must be >= 0, got {value}")));
            }
        }
        if !(self.max_range_m > self.min_range_m) || !self.max_range_m.is_finite() {
            return Err(SimError::config(
                "camera.max_range_m",
                "must be finite and > min_range_m",
            ));
        }
        if !(self.phase_ms.is_finite() && (0.0..1e4).contains(&self.phase_ms)) {
            return Err(SimError::config("camera.phase_ms", "must be in 0..10000"));
        }
        if !(0.0..=1.0).contains(&self.edge_dropout_probability) {
            return Err(SimError::config(
                "camera.edge_dropout_probability",
                "must be in 0..1",
            ));
        }
        if self.width == 0 || self.height == 0 {
            return Err(SimError::config(
                "camera.width",
                "image size must be non-zero",
            ));
        }
        if u64::from(self.width) * u64::from(self.height) > ca_depth::MAX_FRAME_PIXELS {
            return Err(SimError::config(
                "camera.width",
                format!(
                    "image of {}x{} pixels is larger than the {} a depth frame may have",
                    self.width,
                    self.height,
                    ca_depth::MAX_FRAME_PIXELS
                ),
            ));
        }
        // The frame period is converted to ns and added up over a session.
        if !(0.1..=1000.0).contains(&self.rate_hz) {
            return Err(SimError::config(
                "camera.rate_hz",
                format!("must be 0.1 to 1000 Hz, got {}", self.rate_hz),
            ));
        }
        check_finite3("camera.position_m", &self.position_m)?;
        check_finite3("camera.look_at_m", &self.look_at_m)?;
        self.world_from_camera().map(|_| ())
    }
}

/// A half-space: the solid lies behind the plane through `point_m` with outward `normal`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneConfig {
    /// Name; `floor` is reported separately by the ground truth.
    pub name: String,
    /// A point on the plane, world frame, metres.
    pub point_m: [f64; 3],
    /// Outward normal (toward free space), world frame, any length > 0.
    pub normal: [f64; 3],
}

/// A solid oriented box.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxConfig {
    /// Name; `table` is reported separately by the ground truth.
    pub name: String,
    /// Box centre, world frame, metres.
    pub center_m: [f64; 3],
    /// Full edge lengths along the box's own x, y, z axes, metres.
    pub size_m: [f64; 3],
    /// Orientation as roll, pitch, yaw (URDF convention R = Rz(yaw)·Ry(pitch)·Rx(roll)), rad.
    #[serde(default)]
    pub rpy_rad: [f64; 3],
}

/// A static sphere.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SphereConfig {
    /// Name, for logs.
    pub name: String,
    /// Centre, world frame, metres.
    pub center_m: [f64; 3],
    /// Radius, metres.
    pub radius_m: f64,
}

/// A static capsule (segment a–b swept by a sphere).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleConfig {
    /// Name, for logs.
    pub name: String,
    /// First segment end, world frame, metres.
    pub a_m: [f64; 3],
    /// Second segment end, world frame, metres.
    pub b_m: [f64; 3],
    /// Radius, metres.
    pub radius_m: f64,
}

/// `[scene]`: the static scene. Default: the lab of SPEC §6 — a 0.8 m × 1.0 m table whose top
/// is z = 0 with the robot base at its centre, the floor at z = −0.8 m and a wall 1.2 m
/// behind the robot (seen from the camera, which stands on the −x side).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneConfig {
    /// Half-spaces (floor, walls).
    pub planes: Vec<PlaneConfig>,
    /// Solid boxes (the table).
    pub boxes: Vec<BoxConfig>,
    /// Static spheres.
    pub spheres: Vec<SphereConfig>,
    /// Static capsules.
    pub capsules: Vec<CapsuleConfig>,
}

/// Floor height of the lab, metres (world z).
pub(crate) const LAB_FLOOR_Z_M: f64 = -0.8;

impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            planes: vec![
                PlaneConfig {
                    name: "floor".into(),
                    point_m: [0.0, 0.0, LAB_FLOOR_Z_M],
                    normal: [0.0, 0.0, 1.0],
                },
                PlaneConfig {
                    name: "wall".into(),
                    point_m: [1.2, 0.0, 0.0],
                    normal: [-1.0, 0.0, 0.0],
                },
            ],
            boxes: vec![BoxConfig {
                name: "table".into(),
                center_m: [0.0, 0.0, 0.5 * LAB_FLOOR_Z_M],
                size_m: [0.8, 1.0, -LAB_FLOOR_Z_M],
                rpy_rad: [0.0; 3],
            }],
            spheres: Vec::new(),
            capsules: Vec::new(),
        }
    }
}

/// One keyframe of a scripted path.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Scene time, seconds.
    pub t_s: f64,
    /// Position, world frame, metres.
    pub xyz_m: [f64; 3],
}

/// Straight-line passes between two points at constant speed, alternating direction
/// (`mode = "pass"` of a [`PathScript`] or [`HandScript`]).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PassScript {
    /// Start of the first pass, world frame, metres.
    pub from_m: [f64; 3],
    /// End of the first pass, world frame, metres.
    pub to_m: [f64; 3],
    /// Speed along the line, m/s.
    pub speed_m_s: f64,
    /// Scene time the first pass starts, seconds.
    pub start_s: f64,
    /// Number of passes (2 = there and back).
    pub count: u32,
}

/// A scripted path of a point (the ball, or the human's hand), world frame.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "mode", rename_all = "lowercase", deny_unknown_fields)]
pub enum PathScript {
    /// Piecewise-linear through keyframes (strictly increasing times); active from the first
    /// to the last keyframe time.
    Keyframes {
        /// At least two keyframes.
        keyframes: Vec<Keyframe>,
    },
    /// Straight-line passes between two points at constant speed, alternating direction.
    Pass(PassScript),
}

/// How the human's active hand moves.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "mode", rename_all = "lowercase", deny_unknown_fields)]
pub enum HandScript {
    /// The hand hangs at rest by the body.
    Rest,
    /// Piecewise-linear keyframes (world frame); at rest outside their time range.
    Keyframes {
        /// At least two keyframes.
        keyframes: Vec<Keyframe>,
    },
    /// Straight-line passes (world frame); at rest outside their time range.
    Pass(PassScript),
    /// Tries to touch the robot's tool point (paper §VI) between `start_s` and `end_s`, and
    /// returns to rest otherwise, with bounded speed and acceleration (relative to the body).
    /// The target is clamped to the arm's reach.
    Pursuit {
        /// Scene time the reach starts, seconds.
        start_s: f64,
        /// Scene time the hand withdraws, seconds.
        end_s: f64,
        /// Hand speed bound, m/s.
        max_speed_m_s: f64,
        /// Hand acceleration bound, m/s².
        max_accel_m_s2: f64,
        /// Aim point relative to the tool point, world frame, metres.
        #[serde(default)]
        target_offset_m: [f64; 3],
    },
}

/// Which arm the script drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The human's left arm.
    Left,
    /// The human's right arm.
    Right,
}

/// Body dimensions of the human, metres; heights are above the floor.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// Torso capsule radius, m.
    pub torso_radius_m: f64,
    /// Torso axis bottom (hips) above the floor, m.
    pub hip_height_m: f64,
    /// Shoulder height above the floor, m.
    pub shoulder_height_m: f64,
    /// Lateral distance of each shoulder joint from the body axis, m.
    pub shoulder_half_width_m: f64,
    /// Head sphere radius, m.
    pub head_radius_m: f64,
    /// Head centre above the floor, m.
    pub head_height_m: f64,
    /// Shoulder to elbow, m.
    pub upper_arm_length_m: f64,
    /// Elbow to hand centre, m.
    pub forearm_length_m: f64,
    /// Arm capsule radius, m.
    pub arm_radius_m: f64,
    /// Hand sphere radius, m.
    pub hand_radius_m: f64,
    /// Leg capsule radius, m.
    pub leg_radius_m: f64,
}

impl Default for BodyConfig {
    fn default() -> Self {
        Self {
            torso_radius_m: 0.15,
            hip_height_m: 0.9,
            shoulder_height_m: 1.42,
            shoulder_half_width_m: 0.2,
            head_radius_m: 0.11,
            head_height_m: 1.63,
            upper_arm_length_m: 0.3,
            forearm_length_m: 0.3,
            arm_radius_m: 0.045,
            hand_radius_m: 0.05,
            leg_radius_m: 0.07,
        }
    }
}

/// `[human]`: a person who walks in, stands, moves one hand by a script and walks out.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Whether the human exists at all.
    pub enabled: bool,
    /// Floor height the person stands on, world z, metres.
    pub floor_z_m: f64,
    /// Where the person is before walking in and after walking out (world x, y), metres.
    pub start_xy_m: [f64; 2],
    /// Where the person stands while interacting (world x, y), metres.
    pub stand_xy_m: [f64; 2],
    /// The point the person faces (world x, y), metres.
    pub face_xy_m: [f64; 2],
    /// Walking speed, m/s.
    pub walk_speed_m_s: f64,
    /// Scene time the walk in starts, seconds.
    pub enter_time_s: f64,
    /// Scene time the walk out (back to `start_xy_m`) starts, seconds; must be after arrival.
    pub leave_time_s: f64,
    /// The scripted arm.
    pub active_arm: Side,
    /// The scripted hand motion.
    pub hand: HandScript,
    /// Body dimensions.
    pub body: BodyConfig,
}

impl Default for HumanConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            floor_z_m: LAB_FLOOR_Z_M,
            // Beside the arm's tool point of the lab start pose, ≈ (−0.60, 0, 0.40) m, within
            // reach of the right hand, clear of the table edge.
            start_xy_m: [-0.7, -3.0],
            stand_xy_m: [-0.7, -0.45],
            face_xy_m: [-0.6, 0.0],
            walk_speed_m_s: 1.0,
            enter_time_s: 1.0,
            leave_time_s: 14.0,
            active_arm: Side::Right,
            hand: HandScript::Pursuit {
                start_s: 5.0,
                end_s: 11.0,
                max_speed_m_s: 0.5,
                max_accel_m_s2: 1.0,
                target_offset_m: [0.0; 3],
            },
            body: BodyConfig::default(),
        }
    }
}

/// `[ball]`: a plain moving sphere on a scripted path; it exists only while its path is
/// active (between the first and last keyframe, or during the passes).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallConfig {
    /// Whether the ball exists.
    pub enabled: bool,
    /// Radius, metres.
    pub radius_m: f64,
    /// Its path.
    pub path: PathScript,
}

impl Default for BallConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            radius_m: 0.08,
            path: PathScript::Pass(PassScript {
                from_m: [-0.6, -1.0, 0.45],
                to_m: [-0.6, 1.0, 0.45],
                speed_m_s: 1.0,
                start_s: 2.0,
                count: 2,
            }),
        }
    }
}

pub(crate) fn check_finite3(key: &str, v: &[f64; 3]) -> Result<(), SimError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SimError::config(key, "must be finite"))
    }
}

pub(crate) fn check_positive(key: &str, v: f64) -> Result<(), SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::config(
            key,
            format!("must be finite and > 0, got {v}"),
        ))
    }
}
