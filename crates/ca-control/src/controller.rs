//! The control law of SPEC §5, one call per control cycle.
//!
//! 1. Task: hold the tool pose captured at start, ẋ_task = K·(pose error), saturated.
//! 2. ẋ_c = ẋ_task + [V_rep(EE); 0] — the end effector's repulsive velocity is added to the
//!    translational part; the orientation task is kept (paper §III, §V).
//! 3. q̇ = J⁺ ẋ_c + N·q̇_null with J⁺ the damped least-squares inverse, N = I − J⁺J, and
//!    q̇_null = table-avoidance gradient (elbow and wrist above the table, paper §V) plus
//!    posture keeping toward the start configuration.
//!
//! 3b. Body constraints with priority over the task (the paper's §VII whole-body extension):
//!    for every other control point i with repulsive velocity v_i (direction n̂_i) and for every
//!    control point below the table clearance (direction +z), the joint velocity is corrected
//!    by the least-norm change that gives the point at least that speed along n̂:
//!    q̇ += J_n⁺ (m − J_n q̇) when J_n q̇ < m, with J_n = n̂ᵀ J_p,i (1×7) and the damped
//!    J_n⁺ = J_nᵀ / (J_n J_nᵀ + λ²). The hand reaching for the tool then cannot pin the
//!    forearm, and the repulsion cannot push the wrist into the table.
//!
//! 3c. Once nothing has repelled any control point for 0.5 s, the velocity blends over 0.5 s
//!    into a joint-space return to the start configuration (whose FK is the held pose), so a
//!    long evasion cannot leave the arm stalled against a joint limit by the pose task.
//!
//!    The return is bounded by `control.max_task_speed_m_s` at every control point (its
//!    joint velocity scaled by one factor), so it is no faster than the task anywhere on the
//!    arm however far the evasion went.
//!
//! 3d. The Cartesian speed bound `control.max_point_speed_m_s` of every control point, on
//!    the sum of everything above and ahead of the trajectory stage's own smoothing
//!    (`speed_bound.rs`): where it bites, the whole joint velocity is scaled.
//!
//! 3e. Speed and separation monitoring (ISO/TS 15066, `ssm.rs`), when `safety.enabled`:
//!    mode avoid caps every control point's velocity toward its obstacle at the largest
//!    speed whose protective separation distance fits the perceived separation, at its
//!    centre and at its witness on the link axis (`ssm_extent.rs`) (least-norm
//!    corrections, applied after the body constraints and before the speed bound, which only
//!    scales down); mode stop requests the jerk-limited stop of step 6 while some point is
//!    within its S_p, and releases it once every point has been clear for
//!    `faults.resume_after_ms`.
//!
//! 4.–5. Position-limit shaping and jerk-limited execution in `ca_traj::TrajectoryStage`
//!    (where a joint's velocity or position bound bites, the whole target is scaled).
//!
//! `update` does no allocation, no I/O, takes no lock and never panics.

use anyhow::{Context, Result};
use ca_kin::{
    dls_inverse_6x7, null_space_projector, Chain, ControlPoints, DampingParams, LinkPoses,
    TableAvoidance,
};
use ca_traj::{JointLimits, JointSample, Status, TrajectoryStage};
use nalgebra::{Isometry3, Point3, SVector, Vector3, Vector6};

use crate::perception::{PointResult, MAX_POINTS};
use crate::settings::Settings;
use crate::speed_bound::{PointSpeedMeter, SpeedBound};
use crate::ssm::{SafetyState, Ssm};

/// Time every control point must have been clear before the joint-space return starts, s.
const HOME_DELAY_S: f64 = 0.5;
/// Length of the blend from the Cartesian task to the joint-space return, s.
const HOME_BLEND_S: f64 = 0.5;
/// The target's control points are held to this share of `control.max_point_speed_m_s`:
/// room for the trajectory stage's transitions, whose joints reach a new target together
/// but not along a straight line when the target turns mid-transition (up to 3 % above the
/// target in the scenario table's runs).
const TARGET_SHARE_OF_BOUND: f64 = 0.97;
/// The target is lowered by (bound / reachable speed)^this while the stage's reachable
/// speed is above the bound (`SpeedBound::stage_margin`): 8 brakes 8 % for a 1 % excess
/// (a share of 0.98 with 4 left the touch scenario 1.9 % above the bound, 0.97 with 8
/// leaves it 1.2 % above).
const STAGE_MARGIN_EXPONENT: i32 = 8;

/// Inputs of one control cycle.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput {
    /// Measured joint positions, rad.
    pub q_measured_rad: [f64; 7],
    /// Repulsive velocity of the end effector in the world frame, m/s (zero when clear).
    pub repulsive_ee_in_world_m_s: Vector3<f64>,
    /// Repulsive velocity of every control point (index 0 = the end effector, already in
    /// `repulsive_ee_in_world_m_s`), world frame, m/s.
    pub repulsive_in_world_m_s: [Vector3<f64>; MAX_POINTS],
    /// A fault is active or not yet cleared long enough: stop and hold.
    pub hold: bool,
    /// Session time of this cycle, ns (for the protective stop's resume time).
    pub now_ns: u64,
    /// The latest perception result of every control point (distances `None` when the
    /// result is unusable), for speed and separation monitoring.
    pub obstacles: [PointResult; MAX_POINTS],
}

/// Outputs of one control cycle.
#[derive(Debug, Clone, Copy, Default)]
pub struct ControlOutput {
    /// The joint-position command (with velocity and acceleration) for the backend.
    pub command: JointSample,
    /// Joint velocity asked of the trajectory stage this cycle, rad/s.
    pub desired_velocity_rad_s: [f64; 7],
    /// Tool point position in the world frame from the measured joints, metres.
    pub tool_in_world: Point3<f64>,
    /// Distance of the tool point from its held position, metres.
    pub tool_displacement_m: f64,
    /// Largest control-point speed between the previous and this measured joint state
    /// (forward kinematics, finite difference over the period), m/s.
    pub control_point_speed_m_s: f64,
    /// Speed and separation monitoring's state this cycle.
    pub safety_state: SafetyState,
}

/// Controller gains and state; build with [`Controller::new`].
#[derive(Debug)]
pub struct Controller {
    chain: Chain,
    poses: LinkPoses,
    table: TableAvoidance,
    points: ControlPoints,
    centers: [Point3<f64>; MAX_POINTS],
    body_repulsion_scale: f64,
    table_min_height_m: f64,
    table_gain_per_s: f64,
    traj: TrajectoryStage,
    period_s: f64,
    clear_s: f64,
    damping: DampingParams,
    held_tool: Isometry3<f64>,
    q_home_rad: [f64; 7],
    position_gain_per_s: f64,
    orientation_gain_per_s: f64,
    max_task_speed_m_s: f64,
    max_task_angular_speed_rad_s: f64,
    posture_gain_per_s: f64,
    speed: SpeedBound,
    meter: PointSpeedMeter,
    ssm: Ssm,
}

impl Controller {
    /// Builds the controller holding the tool pose of `config.start_q_rad`.
    pub fn new(config: &Settings, chain: Chain) -> Result<Self> {
        let (q0, period_ns) = (config.start_q_rad, config.period_ns);
        let mut poses = LinkPoses::new(&chain);
        chain.forward(&q0, &mut poses);
        let held_tool = *poses.world_from_tool();
        let limits = joint_limits(config, &chain)?;
        let start = JointSample {
            position_rad: q0,
            ..JointSample::default()
        };
        let traj = TrajectoryStage::new(limits, period_ns, &start)
            .context("cannot build the trajectory stage")?;
        let c = &config.control;
        let table = TableAvoidance::new(&chain, &c.table_avoidance)
            .context("key `control.table_avoidance`")?;
        let points = crate::perception::control_points(&config.perception, &chain)?;
        Ok(Self {
            chain,
            poses,
            table,
            points,
            centers: [Point3::origin(); MAX_POINTS],
            body_repulsion_scale: c.body_repulsion_scale,
            table_min_height_m: c.table_avoidance.table_height_m + c.point_min_height_m,
            table_gain_per_s: c.point_height_gain_per_s,
            traj,
            period_s: period_ns as f64 * 1e-9,
            clear_s: 0.0,
            damping: DampingParams {
                lambda_max: c.damping_lambda_max,
                epsilon: c.damping_epsilon,
            },
            held_tool,
            q_home_rad: q0,
            position_gain_per_s: c.position_gain_per_s,
            orientation_gain_per_s: c.orientation_gain_per_s,
            max_task_speed_m_s: c.max_task_speed_m_s,
            max_task_angular_speed_rad_s: c.max_task_angular_speed_rad_s,
            posture_gain_per_s: c.posture_gain_per_s,
            speed: SpeedBound::new(c.max_point_speed_m_s),
            meter: PointSpeedMeter::default(),
            ssm: Ssm::new(
                &config.safety,
                config.depth_uncertainty,
                config.frame_period_ns,
                period_ns,
                config.faults.resume_after_ms,
            ),
        })
    }

    /// One control cycle.
    pub fn update(&mut self, input: &ControlInput, out: &mut ControlOutput) -> Status {
        self.chain.forward(&input.q_measured_rad, &mut self.poses);
        let tool = *self.poses.world_from_tool();
        out.tool_in_world = Point3::from(tool.translation.vector);
        out.tool_displacement_m =
            (self.held_tool.translation.vector - tool.translation.vector).norm();
        let n = self.points.len().min(MAX_POINTS);
        self.points
            .positions_in_world(&self.poses, &mut self.centers[..n]);
        out.control_point_speed_m_s = self.meter.measure(&self.centers[..n], self.period_s);
        self.speed.update(&self.chain, &self.poses, &self.points);
        self.ssm
            .update_extent(&self.chain, &self.poses, &self.points);
        let ssm_hold = self.ssm.evaluate(
            input.now_ns,
            &input.obstacles[..n],
            &self.centers[..n],
            self.speed.jacobians(),
            self.traj.state(),
            self.traj.limits(),
        );
        let hold = input.hold || ssm_hold;

        let q_dot = if hold {
            [0.0; 7]
        } else {
            let q_dot = self.joint_velocity(
                &tool,
                &input.q_measured_rad,
                &input.repulsive_ee_in_world_m_s,
            );
            let q_dot =
                self.blend_home(q_dot, &input.q_measured_rad, &input.repulsive_in_world_m_s);
            let q_dot = self.body_constraints(q_dot, &input.repulsive_in_world_m_s);
            let q_dot = self.ssm.cap_approach(q_dot, self.speed.jacobians());
            self.bound_speed(q_dot)
        };
        out.desired_velocity_rad_s = q_dot;
        out.safety_state = self.ssm.state();
        if hold {
            self.traj.request_stop();
        } else if self.traj.is_stopped() {
            self.traj.release_stop();
        }
        self.traj.update(&q_dot, &mut out.command)
    }

    /// Speed and separation monitoring: this cycle's figures and its counts.
    pub fn ssm(&self) -> &Ssm {
        &self.ssm
    }

    /// Restarts the trajectory stage at rest at the measured joints, after the backend
    /// rejected a command and held its last accepted set-point (the stage's own state no
    /// longer matches the arm: every later command would be rejected too). A pending stop
    /// stays requested.
    pub fn resync(&mut self, q_measured_rad: &[f64; 7]) {
        self.traj.reset(&JointSample {
            position_rad: *q_measured_rad,
            ..JointSample::default()
        });
    }

    fn joint_velocity(
        &self,
        tool: &Isometry3<f64>,
        q: &[f64; 7],
        repulsive: &Vector3<f64>,
    ) -> [f64; 7] {
        let position_error = self.held_tool.translation.vector - tool.translation.vector;
        let v_task = saturate(
            position_error * self.position_gain_per_s,
            self.max_task_speed_m_s,
        );
        let rotation_error = (self.held_tool.rotation * tool.rotation.inverse()).scaled_axis();
        let w_task = saturate(
            rotation_error * self.orientation_gain_per_s,
            self.max_task_angular_speed_rad_s,
        );
        let v = v_task + repulsive;
        let x_dot = Vector6::new(v.x, v.y, v.z, w_task.x, w_task.y, w_task.z);

        let j = self.chain.tool_jacobian(&self.poses);
        let j_pinv = dls_inverse_6x7(&j, &self.damping);
        let n = null_space_projector(&j, &j_pinv);
        let table = SVector::<f64, 7>::from(self.table.gradient(&self.chain, &self.poses));
        let posture = (SVector::<f64, 7>::from(self.q_home_rad) - SVector::<f64, 7>::from(*q))
            * self.posture_gain_per_s;
        let q_dot = j_pinv * x_dot + n * (table + posture);
        let mut out = [0.0; 7];
        for (o, v) in out.iter_mut().zip(q_dot.iter()) {
            *o = if v.is_finite() { *v } else { 0.0 };
        }
        out
    }
}

impl Controller {
    /// The arm's kinematic chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The control points (index 0 = the tool point).
    pub fn control_points(&self) -> &ControlPoints {
        &self.points
    }

    /// Return to the held configuration in joint space once nothing repels (step 3c).
    ///
    /// A long evasion can leave the arm in a configuration from which the Cartesian pose task
    /// drives a joint into its limit and stalls there (a local minimum of the task). The held
    /// pose is FK of the start configuration, so once every control point has been clear for
    /// `home_delay_s`, the Cartesian velocity is blended over `home_blend_s` into
    /// q̇ = K_p·(q₀ − q), which reaches the same pose without crossing a limit.
    fn blend_home(
        &mut self,
        q_dot: [f64; 7],
        q: &[f64; 7],
        repulsive: &[Vector3<f64>; MAX_POINTS],
    ) -> [f64; 7] {
        let clear = repulsive.iter().all(|v| v.norm() <= 1e-6);
        self.clear_s = if clear {
            self.clear_s + self.period_s
        } else {
            0.0
        };
        let w = ((self.clear_s - HOME_DELAY_S) / HOME_BLEND_S).clamp(0.0, 1.0);
        if w <= 0.0 {
            return q_dot;
        }
        let mut home = [0.0; 7];
        for j in 0..7 {
            home[j] = self.position_gain_per_s * (self.q_home_rad[j] - q[j]);
        }
        self.speed.scale_to(&mut home, self.max_task_speed_m_s);
        let mut out = [0.0; 7];
        for j in 0..7 {
            out[j] = (1.0 - w) * q_dot[j] + w * home[j];
        }
        out
    }

    /// Step 3d: every control point within `control.max_point_speed_m_s` (see
    /// `speed_bound.rs`): the whole joint velocity scaled to the target bound, then lowered
    /// further while the trajectory stage's own state would carry a point past the bound.
    fn bound_speed(&self, mut q_dot: [f64; 7]) -> [f64; 7] {
        let bound = self.speed.max_point_speed_m_s();
        self.speed
            .scale_to(&mut q_dot, bound * TARGET_SHARE_OF_BOUND);
        let s = self.traj.state();
        let margin = self.speed.stage_margin(
            &s.velocity_rad_s,
            &s.acceleration_rad_s2,
            &self.traj.limits().max_jerk_rad_s3,
        );
        let factor = margin.powi(STAGE_MARGIN_EXPONENT);
        for v in q_dot.iter_mut() {
            *v *= factor;
        }
        q_dot
    }

    /// Step 3b: least-norm corrections for body repulsion and table clearance.
    fn body_constraints(
        &mut self,
        q_dot: [f64; 7],
        repulsive: &[Vector3<f64>; MAX_POINTS],
    ) -> [f64; 7] {
        let mut q_dot = SVector::<f64, 7>::from(q_dot);
        let n = self.points.len().min(MAX_POINTS);
        for (i, r) in repulsive.iter().enumerate().take(n) {
            let v = if i > 0 {
                r * self.body_repulsion_scale
            } else {
                Vector3::zeros()
            };
            let height_error = self.table_min_height_m - self.centers[i].z;
            let table = height_error > 0.0;
            if v.norm() <= 1e-9 && !table {
                continue;
            }
            let j = self.points.jacobian(&self.chain, &self.poses, i);
            if v.norm() > 1e-9 {
                q_dot = least_norm_correction(q_dot, &j, &v, self.damping.lambda_max);
            }
            if table {
                let up = Vector3::z() * (self.table_gain_per_s * height_error);
                q_dot = least_norm_correction(q_dot, &j, &up, self.damping.lambda_max);
            }
        }
        let mut out = [0.0; 7];
        for (o, v) in out.iter_mut().zip(q_dot.iter()) {
            *o = if v.is_finite() { *v } else { 0.0 };
        }
        out
    }
}

/// The least-norm change of `q_dot` that gives the point with position Jacobian `j` at least
/// the speed ‖v‖ along v̂ (no change when it already has it).
fn least_norm_correction(
    q_dot: SVector<f64, 7>,
    j: &ca_kin::Matrix3x7<f64>,
    v: &Vector3<f64>,
    lambda: f64,
) -> SVector<f64, 7> {
    let speed = v.norm();
    let n_hat = v / speed;
    let row = n_hat.transpose() * j; // 1×7
    let along = (row * q_dot)[(0, 0)];
    if along >= speed {
        return q_dot;
    }
    let gain = row.norm_squared() + lambda * lambda;
    if gain <= 0.0 || !gain.is_finite() {
        return q_dot;
    }
    q_dot + row.transpose() * ((speed - along) / gain)
}

/// Joint limits for the trajectory stage: velocity from the URDF (or config), acceleration
/// and jerk from config, positions from the URDF.
pub fn joint_limits(config: &Settings, chain: &Chain) -> Result<JointLimits> {
    let t = &config.trajectory;
    let max_velocity_rad_s = if t.max_velocity_rad_s.is_empty() {
        chain.max_velocity_rad_s()
    } else {
        let mut v = [0.0; 7];
        v.copy_from_slice(&t.max_velocity_rad_s);
        v
    };
    Ok(JointLimits {
        max_velocity_rad_s,
        max_acceleration_rad_s2: t.max_acceleration_rad_s2,
        max_jerk_rad_s3: t.max_jerk_rad_s3,
        position_min_rad: chain.position_min_rad(),
        position_max_rad: chain.position_max_rad(),
    })
}

fn saturate(v: Vector3<f64>, max_norm: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max_norm && n > 0.0 {
        v * (max_norm / n)
    } else {
        v
    }
}
