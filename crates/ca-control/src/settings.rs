//! The controller's settings: plain Rust structs (serde for embedding them in a host's
//! config file, `deny_unknown_fields`, every key defaulted; units in the names). The daemon's
//! TOML sections `[perception]`, `[control]` and `[trajectory]` deserialize straight into
//! them; [`Settings`] gathers what the control core needs beyond them.

use serde::{Deserialize, Serialize};

/// `[perception]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// Surveillance distance ρ from each control sphere surface, metres.
    pub rho_m: f64,
    /// Steepness α of the repulsive magnitude function (paper Fig. 1), dimensionless.
    pub alpha: f64,
    /// Maximum repulsive speed v_max, m/s.
    pub v_max_m_s: f64,
    /// Inflation of the robot's primitives for the self-filter, metres.
    pub self_filter_margin_m: f64,
    /// Remove pixels on or below the support plane (the table top, handled by the null-space
    /// table avoidance instead, paper §V).
    pub support_filter: bool,
    /// Height of the support plane's filter in the world frame (table top + noise margin), m.
    pub support_plane_z_m: f64,
    /// A frame with fewer valid pixels than this fraction is a blind sensor: NaN fault, 0..1.
    pub min_valid_fraction: f64,
    /// A control point whose window (the pixels whose rays pass within r + ρ of it) has a
    /// larger share than this of pixels without a depth reading cannot see its surroundings
    /// (anything nearer than the Kinect's minimum range reads 0 and hides what is behind
    /// it): blind-window fault, 0..1.
    pub max_invalid_window_fraction: f64,
    /// Rotate the repulsive direction away from the obstacle's velocity (paper §IV).
    pub velocity_rotation: bool,
    /// Robot speed v_robot_max at which the rotation is complete (s = ‖v_O‖ / this), m/s.
    pub robot_max_speed_m_s: f64,
    /// Time constant of the obstacle-velocity low-pass filter, seconds.
    pub velocity_filter_time_constant_s: f64,
    /// A closest-point jump larger than this resets the velocity estimate, metres.
    pub velocity_jump_gate_m: f64,
    /// Modelled perception latency in lockstep (result usable this long after capture), ms.
    pub lockstep_latency_ms: f64,
    /// Control points; empty = the default set of ca-kin (tool point first).
    pub control_points: Vec<ca_kin::ControlPointSpec>,
    /// Rate of the per-cycle distances (issue 19: every control point against the latest
    /// frame at the arm's current pose), Hz; at or above the control rate every cycle, 0 =
    /// off (distances per frame, at the capture-time pose).
    pub distance_rate_hz: f64,
    /// Several cameras: the rate, Hz, at which each control point's per-cycle distance is
    /// re-evaluated (at most `distance_rate_hz`); the points take turns, so each update
    /// evaluates ⌈n·rate/update rate⌉ of them and the control cycle's cost stays bounded
    /// (the several-camera evaluation of all points can take longer than a 1 ms cycle).
    /// At or above `distance_rate_hz`: every point every update; 0 = per-cycle distances
    /// off with several cameras.
    pub multi_camera_distance_rate_hz: f64,
    /// Several cameras (issue 17): another camera clears a pixel's assumed occluded point
    /// only where its measured depth is farther than that point by more than this, metres.
    pub free_space_margin_m: f64,
    /// Several cameras: a camera's latest frame older than this (behind the frame being
    /// processed) clears nothing, ms.
    pub clearing_max_age_ms: f64,
    /// The self-filter's and support filter's margins widen, per pixel, to the camera's
    /// noise bound Δz/2 + this many σ_z at that depth where they are narrower (issue 17;
    /// the daemon gives each simulated camera's noise model); 0 = the margins as set.
    pub noise_margin_sigmas: f64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            rho_m: 0.4,
            alpha: 6.0,
            v_max_m_s: 1.0,
            self_filter_margin_m: 0.04,
            support_filter: true,
            min_valid_fraction: 0.1,
            max_invalid_window_fraction: 0.5,
            support_plane_z_m: 0.03,
            velocity_rotation: true,
            robot_max_speed_m_s: 1.0,
            velocity_filter_time_constant_s: 0.1,
            velocity_jump_gate_m: 0.25,
            lockstep_latency_ms: 10.0,
            control_points: Vec::new(),
            distance_rate_hz: 1000.0,
            multi_camera_distance_rate_hz: 100.0,
            free_space_margin_m: 0.05,
            clearing_max_age_ms: 50.0,
            noise_margin_sigmas: 6.0,
        }
    }
}

/// `[control]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Proportional gain of the tool-position task, 1/s.
    pub position_gain_per_s: f64,
    /// Proportional gain of the tool-orientation task, 1/s.
    pub orientation_gain_per_s: f64,
    /// Saturation of the task's translational speed, m/s.
    pub max_task_speed_m_s: f64,
    /// Saturation of the task's angular speed, rad/s.
    pub max_task_angular_speed_rad_s: f64,
    /// Bound on the Cartesian speed of every control point, whatever produced the motion
    /// (controller.rs step 3d, speed_bound.rs), m/s.
    pub max_point_speed_m_s: f64,
    /// Largest damping λ of the damped least-squares inverse, dimensionless.
    pub damping_lambda_max: f64,
    /// Smallest singular value below which damping starts, dimensionless.
    pub damping_epsilon: f64,
    /// Null-space posture gain toward the start configuration, 1/s.
    pub posture_gain_per_s: f64,
    /// Scale of the repulsion of the other control points (not only the end effector), applied
    /// as constraints with priority over the task (controller.rs, step 3b); 0 = end effector
    /// only, as in the paper's experiment, 1.
    pub body_repulsion_scale: f64,
    /// Every control-point centre is kept at least this high above the table top, metres.
    pub point_min_height_m: f64,
    /// Gain of that height constraint: upward speed per metre below it, 1/s.
    pub point_height_gain_per_s: f64,
    /// Elbow/table avoidance in the null space (paper §V): `[control.table_avoidance]`.
    pub table_avoidance: ca_kin::TableAvoidanceParams,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            position_gain_per_s: 2.0,
            orientation_gain_per_s: 2.0,
            max_task_speed_m_s: 0.3,
            max_task_angular_speed_rad_s: 0.8,
            max_point_speed_m_s: 1.0,
            damping_lambda_max: 0.08,
            damping_epsilon: 0.05,
            posture_gain_per_s: 1.0,
            body_repulsion_scale: 0.25,
            point_min_height_m: 0.12,
            point_height_gain_per_s: 5.0,
            table_avoidance: ca_kin::TableAvoidanceParams::default(),
        }
    }
}

/// `[trajectory]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    /// Per-joint velocity limits in rad/s; empty = the URDF's.
    pub max_velocity_rad_s: Vec<f64>,
    /// Per-joint acceleration limits, rad/s².
    pub max_acceleration_rad_s2: [f64; 7],
    /// Per-joint jerk limits, rad/s³.
    pub max_jerk_rad_s3: [f64; 7],
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            max_velocity_rad_s: Vec::new(),
            max_acceleration_rad_s2: [6.0, 6.0, 7.0, 7.0, 10.0, 10.0, 10.0],
            max_jerk_rad_s3: [60.0, 60.0, 70.0, 70.0, 100.0, 100.0, 100.0],
        }
    }
}

/// The fault policy of the control core (SPEC §5 step 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultPolicy {
    /// A depth result older than this (since capture) stops the arm, ms.
    pub stale_frame_ms: f64,
    /// Resume after a fault once its cause has been clear this long, ms; negative = never.
    pub resume_after_ms: f64,
    /// Realtime: this many control cycles in a row starting late (more than half a period
    /// after their deadline) raise a late-cycles fault; 0 = never.
    pub max_late_cycles: u32,
}

impl Default for FaultPolicy {
    fn default() -> Self {
        Self {
            stale_frame_ms: 150.0,
            resume_after_ms: 300.0,
            max_late_cycles: 10,
        }
    }
}

/// Everything the controller is built from.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Start (and held) joint configuration, rad: the tool pose held is its FK.
    pub start_q_rad: [f64; 7],
    /// Control period, ns.
    pub period_ns: u64,
    /// Nominal period of the depth source, ns (perception overruns are measured against it).
    pub frame_period_ns: u64,
    /// Per-frame perception.
    pub perception: PerceptionConfig,
    /// The control law.
    pub control: ControlConfig,
    /// Limits of the jerk-limited trajectory stage.
    pub trajectory: TrajectoryConfig,
    /// When faults stop the arm and when it resumes.
    pub faults: FaultPolicy,
    /// The core records every this many cycles (>= 1).
    pub record_every_n_cycles: u32,
    /// Speed and separation monitoring (`ssm.rs`).
    pub safety: crate::ssm::SafetyConfig,
    /// The depth sensor's uncertainty for SSM's Z_d.
    pub depth_uncertainty: crate::ssm::DepthUncertainty,
}

impl Default for Settings {
    /// The lab's (SPEC §6): the arm's start pose of `config/lab.toml`, 1 kHz control, a
    /// 30 Hz depth camera.
    fn default() -> Self {
        Self::new([0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0], 1_000_000, 33_333_333)
    }
}

impl Settings {
    /// The defaults of every section for an arm starting (and holding) at `start_q_rad`,
    /// a control period of `period_ns` and a depth source of period `frame_period_ns`.
    pub fn new(start_q_rad: [f64; 7], period_ns: u64, frame_period_ns: u64) -> Self {
        Self {
            start_q_rad,
            period_ns,
            frame_period_ns,
            perception: PerceptionConfig::default(),
            control: ControlConfig::default(),
            trajectory: TrajectoryConfig::default(),
            faults: FaultPolicy::default(),
            record_every_n_cycles: 1,
            safety: crate::ssm::SafetyConfig::default(),
            depth_uncertainty: crate::ssm::DepthUncertainty::default(),
        }
    }
}
