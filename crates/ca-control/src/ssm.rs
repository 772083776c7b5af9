//! Speed and separation monitoring after ISO/TS 15066 §5.5.4 (issue 18), a layer of the
//! control law on top of the depth-space avoidance.
//!
//! Per control point with an obstacle within ρ, every control cycle, the protective
//! separation distance
//!
//! S_p = v_h·(T_r + T_s) + v_r·T_r + S_s + C + Z_d + Z_r
//!
//! is compared with the separation, the point's perceived distance (the kernel's minimum
//! distance from the sphere surface, read from the latest perception result where the
//! controller reads the repulsion). The terms:
//! - v_h: the person's speed toward the robot, `safety.human_speed_m_s` (ISO 13855: 1.6 m/s),
//!   or with `safety.human_speed = "measured"` the obstacle-velocity estimate's component
//!   toward the point, never below `safety.measured_speed_floor_m_s`;
//! - v_r: the point's speed toward its closest obstacle point (≥ 0), from the trajectory
//!   stage's commanded joint velocity through the point's position Jacobian;
//! - T_r: reaction time = one frame period (the age of a frame's content when the next one
//!   is captured) + one frame period of perception deadline (a result later than that is a
//!   perception-overrun fault) + one control period + `safety.extra_reaction_time_ms`;
//! - T_s, S_s: the jerk-limited stop begun now by the trajectory stage's own brake
//!   (`ca_traj::joint_stop_bound`, the closed-form profile of its safe stop, from the stage's
//!   state): T_s the slowest joint's stop time; S_s an upper bound of the point's travel,
//!   Σⱼ ‖J_{:,j}‖·|Δqⱼ|max (the triangle inequality on J·Δq with each joint's largest
//!   excursion while stopping; first order in the Jacobian, which changes little over a stop
//!   of a few centimetres);
//! - C = 8·(d − 14) mm (ISO 13855) from the detection capability d, `safety.
//!   detection_capability_mm` (default 40 mm → 0.208 m);
//! - Z_d: the depth sensor's uncertainty at the obstacle point's depth z in the camera
//!   frame, 3σ_z(z) + Δz(z) with the Kinect model of ca-sim (σ_z = a + c·(z − z0)², Δz =
//!   z²/(steps·f·b)), [`DepthUncertainty`];
//! - Z_r: robot position uncertainty, `safety.robot_uncertainty_m` (0.01 m).
//!
//! Mode `avoid` ([`Ssm::cap_approach`]): each point's velocity toward its obstacle is capped
//! at the largest v with S_p(v) ≤ separation, v_allowed = (separation − S_p(0)) / T_r (0
//! below S_p(0)): the least-norm correction q̇ −= J_nᵀ (J_n q̇ − v_allowed)/(J_n J_nᵀ) with
//! J_n = n̂ᵀ J_i, for three directions n̂ per point: toward its closest obstacle point,
//! against its repulsive direction (the in-range pixels' weighted mean), and, where the
//! occlusion rule put the closest point at the point's own depth (the obstacle is in front
//! and its true depth unknown), toward the camera: the measured point lies on the segment
//! between that closest point and the camera, so no approach along both bounds no approach to
//! it. Each direction bounds two material points of the sphere: its centre and its witness,
//! the point of its link's axis within one radius of the centre closest to the obstacle
//! point (`ssm_extent.rs`), so the link surface turning about a still centre (the shoulder
//! sphere on A1/A2) cannot approach either. Moving away is never limited, so the
//! repulsion's evasion keeps working where nothing else in range forbids it.
//! Mode `stop`: whenever some point's separation is below its S_p, a jerk-limited protective
//! stop of the whole arm (the same stop request faults make), resumed once every point has
//! been clear for `faults.resume_after_ms` (the rule of `FaultMonitor::must_hold`).
//!
//! What it cannot see it cannot bound: a point with nothing within ρ has no term here, and
//! S_p of a moving point can exceed ρ, so the SSM scenarios widen ρ.
//!
//! Per cycle: no allocation, no I/O, no panic.

use ca_kin::Matrix3x7;
use ca_traj::{joint_stop_bound, JointLimits, JointSample, JointStopBound};
use nalgebra::{Isometry3, Point3, RowSVector, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::perception::{PointResult, MAX_POINTS};
use crate::ssm_extent::SphereExtent;

/// What SSM does when the separation falls below S_p.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SafetyMode {
    /// Cap every point's approach speed (a constraint of the control law).
    #[default]
    Avoid,
    /// Protective stop of the whole arm.
    Stop,
}

/// Where v_h comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum HumanSpeedSource {
    /// `safety.human_speed_m_s` always.
    #[default]
    Constant,
    /// The obstacle-velocity estimate toward the point, at least the floor.
    Measured,
}

/// `[safety]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Speed and separation monitoring on.
    pub enabled: bool,
    /// `avoid` (cap the approach) or `stop` (protective stop).
    pub mode: SafetyMode,
    /// `constant` or `measured` v_h.
    pub human_speed: HumanSpeedSource,
    /// v_h for `constant`, m/s (ISO 13855: 1.6).
    pub human_speed_m_s: f64,
    /// Lowest v_h for `measured`, m/s.
    pub measured_speed_floor_m_s: f64,
    /// Added to the reaction time derived from the rates, ms.
    pub extra_reaction_time_ms: f64,
    /// Detection capability d of the sensor for C = 8·(d − 14) mm, mm (14..40).
    pub detection_capability_mm: f64,
    /// Robot position uncertainty Z_r, metres.
    pub robot_uncertainty_m: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            mode: SafetyMode::Avoid,
            human_speed: HumanSpeedSource::Constant,
            human_speed_m_s: 1.6,
            measured_speed_floor_m_s: 0.8,
            extra_reaction_time_ms: 0.0,
            detection_capability_mm: 40.0,
            robot_uncertainty_m: 0.01,
        }
    }
}

/// The depth sensor's uncertainty model for Z_d (the Kinect model of ca-sim's `kinect.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthUncertainty {
    /// Camera pose: obstacle points are taken to the camera frame for their depth.
    pub camera_from_world: Isometry3<f64>,
    /// Constant term a of σ_z = a + c·(z − z0)², metres.
    pub axial_sigma_const_m: f64,
    /// Quadratic coefficient c, 1/m.
    pub axial_sigma_quad_per_m: f64,
    /// Offset z0, metres.
    pub axial_sigma_offset_m: f64,
    /// S = disparity steps per pixel · f · b, metres: the quantisation step is Δz = z²/S.
    pub disparity_scale_m: f64,
}

impl Default for DepthUncertainty {
    /// The Kinect defaults of SPEC §6 (f = 575.8 px, b = 0.075 m, 8 steps), camera at the
    /// world origin.
    fn default() -> Self {
        Self {
            camera_from_world: Isometry3::identity(),
            axial_sigma_const_m: 0.0012,
            axial_sigma_quad_per_m: 0.0019,
            axial_sigma_offset_m: 0.4,
            disparity_scale_m: 8.0 * 575.8 * 0.075,
        }
    }
}

impl DepthUncertainty {
    /// Z_d at planar depth `z_m`: 3σ_z(z) + Δz(z), metres.
    pub fn at_depth_m(&self, z_m: f64) -> f64 {
        let z = z_m.max(0.0);
        let sigma = self.axial_sigma_const_m
            + self.axial_sigma_quad_per_m * (z - self.axial_sigma_offset_m).powi(2);
        3.0 * sigma + z * z / self.disparity_scale_m
    }

    /// Z_d of a world point, metres.
    pub fn at_point_m(&self, point_in_world: &Point3<f64>) -> f64 {
        self.at_depth_m((self.camera_from_world * point_in_world).z)
    }
}

/// The terms of S_p for one point in one cycle (all ≥ 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SsmTerms {
    /// v_h, m/s.
    pub human_speed_m_s: f64,
    /// T_r, s.
    pub reaction_time_s: f64,
    /// T_s, s.
    pub stop_time_s: f64,
    /// S_s, metres.
    pub stop_distance_m: f64,
    /// C, metres.
    pub intrusion_m: f64,
    /// Z_d, metres.
    pub sensor_uncertainty_m: f64,
    /// Z_r, metres.
    pub robot_uncertainty_m: f64,
}

impl SsmTerms {
    /// S_p for a robot speed `robot_speed_m_s` toward the person (negative counts as 0), m.
    pub fn protective_separation_m(&self, robot_speed_m_s: f64) -> f64 {
        self.human_speed_m_s * (self.reaction_time_s + self.stop_time_s)
            + robot_speed_m_s.max(0.0) * self.reaction_time_s
            + self.stop_distance_m
            + self.intrusion_m
            + self.sensor_uncertainty_m
            + self.robot_uncertainty_m
    }

    /// The largest approach speed v with S_p(v) ≤ `separation_m`, m/s (0 below S_p(0)).
    pub fn allowed_speed_m_s(&self, separation_m: f64) -> f64 {
        let v = (separation_m - self.protective_separation_m(0.0)) / self.reaction_time_s;
        if v > 0.0 {
            v
        } else {
            0.0
        }
    }
}

/// C = 8·(d − 14) mm of ISO 13855 for a detection capability of `d_mm`, metres.
pub fn intrusion_distance_m(detection_capability_mm: f64) -> f64 {
    (8.0 * (detection_capability_mm - 14.0) * 1e-3).max(0.0)
}

/// T_r from the rates: frame period + perception deadline (one frame period) + control
/// period + the configured extra, s.
pub fn reaction_time_s(frame_period_ns: u64, period_ns: u64, extra_ms: f64) -> f64 {
    (2 * frame_period_ns + period_ns) as f64 * 1e-9 + extra_ms * 1e-3
}

/// S_s: upper bound of a point's travel while every joint stops, Σⱼ ‖J_{:,j}‖·|Δqⱼ|, m.
pub fn stop_distance_bound_m(jacobian: &Matrix3x7<f64>, stop: &JointStopBound) -> f64 {
    (0..7)
        .map(|j| jacobian.column(j).norm() * stop.distance_rad[j])
        .sum()
}

/// SSM state of one cycle (`/ca/safety.state`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SafetyState {
    /// SSM off.
    #[default]
    Off,
    /// On, nothing limited.
    Monitoring,
    /// Mode avoid: some point's approach speed was capped this cycle.
    Reduced,
    /// Mode stop: protective stop (stopping, holding or waiting to resume).
    ProtectiveStop,
}

impl SafetyState {
    /// Code in `/ca/safety.state`: 0 off, 1 monitoring, 2 reduced, 3 protective stop.
    pub fn code(self) -> u8 {
        match self {
            SafetyState::Off => 0,
            SafetyState::Monitoring => 1,
            SafetyState::Reduced => 2,
            SafetyState::ProtectiveStop => 3,
        }
    }
}

/// One control point's SSM figures of one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointSafety {
    /// An obstacle is within ρ: the figures below are meaningful.
    pub active: bool,
    /// Separation (the perceived distance), metres.
    pub separation_m: f64,
    /// S_p at the point's current approach speed, metres.
    pub protective_separation_m: f64,
    /// Largest approach speed with S_p ≤ separation, m/s.
    pub allowed_speed_m_s: f64,
    /// The point's speed toward its obstacle (stage state), m/s (negative = moving away).
    pub approach_speed_m_s: f64,
    /// Unit vector from the point to its closest obstacle point, world frame.
    pub toward_obstacle: Vector3<f64>,
    /// Where the obstacle is in front of the point (the occlusion rule put its closest
    /// point at the point's own depth): unit vector from the point toward the camera,
    /// else zero (module docs).
    pub toward_camera: Vector3<f64>,
    /// Against the repulsive direction (the in-range pixels' weighted mean direction from
    /// the obstacle), unit, or zero.
    pub against_repulsion: Vector3<f64>,
}

/// Depth difference (camera frame) below which the closest point counts as put at the
/// point's own depth by the occlusion rule, metres.
const OCCLUDED_DEPTH_M: f64 = 1e-6;

/// What the control core records of SSM in one cycle (`/ca/safety`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyRecord {
    /// Control cycle time, ns.
    pub stamp_ns: u64,
    /// The state.
    pub state: SafetyState,
    /// Control points in `points`.
    pub count: usize,
    /// Per control point; entries past `count` are unused.
    pub points: [PointSafety; MAX_POINTS],
}

impl Default for SafetyRecord {
    fn default() -> Self {
        Self {
            stamp_ns: 0,
            state: SafetyState::Off,
            count: 0,
            points: [PointSafety::default(); MAX_POINTS],
        }
    }
}

/// The protective-stop latch: active while violated, then held `resume_after_ns`.
#[derive(Debug, Clone, Copy)]
struct StopLatch {
    active: bool,
    last_clear_ns: Option<u64>,
    resume_after_ns: Option<u64>,
    stops: u64,
}

impl StopLatch {
    fn set(&mut self, violated: bool, now_ns: u64) {
        if violated && !self.active {
            self.stops += 1;
        } else if !violated && self.active {
            self.last_clear_ns = Some(now_ns);
        }
        self.active = violated;
    }

    fn must_hold(&self, now_ns: u64) -> bool {
        self.active
            || match (self.last_clear_ns, self.resume_after_ns) {
                (None, _) => false,
                (Some(_), None) => true,
                (Some(t), Some(wait)) => now_ns < t.saturating_add(wait),
            }
    }
}

/// The monitor; one per controller, sized in `new`.
#[derive(Debug, Clone)]
pub struct Ssm {
    config: SafetyConfig,
    sensor: DepthUncertainty,
    reaction_time_s: f64,
    intrusion_m: f64,
    points: [PointSafety; MAX_POINTS],
    n: usize,
    latch: StopLatch,
    state: SafetyState,
    extent: SphereExtent,
    witness: [Matrix3x7<f64>; MAX_POINTS],
}

impl Ssm {
    /// `resume_after_ms` < 0: a protective stop never resumes (as for faults).
    pub fn new(
        config: &SafetyConfig,
        sensor: DepthUncertainty,
        frame_period_ns: u64,
        period_ns: u64,
        resume_after_ms: f64,
    ) -> Self {
        Self {
            config: config.clone(),
            sensor,
            reaction_time_s: reaction_time_s(
                frame_period_ns,
                period_ns,
                config.extra_reaction_time_ms,
            ),
            intrusion_m: intrusion_distance_m(config.detection_capability_mm),
            points: [PointSafety::default(); MAX_POINTS],
            n: 0,
            latch: StopLatch {
                active: false,
                last_clear_ns: None,
                resume_after_ns: (resume_after_ms >= 0.0).then_some((resume_after_ms * 1e6) as u64),
                stops: 0,
            },
            state: SafetyState::Off,
            extent: SphereExtent::default(),
            witness: [Matrix3x7::zeros(); MAX_POINTS],
        }
    }

    /// The link surface every control sphere stands for (`ssm_extent.rs`), at the measured
    /// joints; call before [`Ssm::evaluate`] each cycle. Without it only the centres count.
    pub fn update_extent(
        &mut self,
        chain: &ca_kin::Chain,
        poses: &ca_kin::LinkPoses,
        points: &ca_kin::ControlPoints,
    ) {
        if self.config.enabled {
            self.extent.update(chain, poses, points);
        }
    }

    /// The Jacobians whose velocity point `i`'s constraint bounds: its centre and its
    /// witness on the link axis (`ssm_extent.rs`).
    fn material(&self, i: usize, centre: &Matrix3x7<f64>) -> [Matrix3x7<f64>; 2] {
        [*centre, self.witness[i]]
    }

    /// Whether SSM is on.
    pub fn enabled(&self) -> bool {
        self.config.enabled
    }

    /// T_r, s.
    pub fn reaction_time_s(&self) -> f64 {
        self.reaction_time_s
    }

    /// The configuration.
    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// This cycle's per-point figures (the first `len` control points).
    pub fn points(&self) -> &[PointSafety] {
        &self.points[..self.n]
    }

    /// This cycle's state.
    pub fn state(&self) -> SafetyState {
        self.state
    }

    /// This cycle's record at `stamp_ns`.
    pub fn record(&self, stamp_ns: u64) -> SafetyRecord {
        SafetyRecord {
            stamp_ns,
            state: self.state,
            count: self.n,
            points: self.points,
        }
    }

    /// Protective stops begun so far.
    pub fn protective_stops(&self) -> u64 {
        self.latch.stops
    }

    /// The terms of S_p for a point with Jacobian `jacobian` whose obstacle point is
    /// `obstacle_in_world`, seen moving toward it at `measured_toward_m_s`, with the stop
    /// `stop`.
    pub fn terms(
        &self,
        jacobian: &Matrix3x7<f64>,
        obstacle_in_world: &Point3<f64>,
        measured_toward_m_s: f64,
        stop: &JointStopBound,
    ) -> SsmTerms {
        let c = &self.config;
        let human_speed_m_s = match c.human_speed {
            HumanSpeedSource::Constant => c.human_speed_m_s,
            HumanSpeedSource::Measured => measured_toward_m_s.max(c.measured_speed_floor_m_s),
        };
        SsmTerms {
            human_speed_m_s,
            reaction_time_s: self.reaction_time_s,
            stop_time_s: stop.time_s,
            stop_distance_m: stop_distance_bound_m(jacobian, stop),
            intrusion_m: self.intrusion_m,
            sensor_uncertainty_m: self.sensor.at_point_m(obstacle_in_world),
            robot_uncertainty_m: c.robot_uncertainty_m,
        }
    }

    /// Evaluates every point at `now_ns`: `obstacles` the latest perception result per
    /// point (`None` distances where nothing is within ρ or the result is unusable),
    /// `centers`/`jacobians` the points at the measured joints, `stage` the trajectory
    /// stage's state and `limits` its limits. Returns whether the arm must hold (mode stop).
    pub fn evaluate(
        &mut self,
        now_ns: u64,
        obstacles: &[PointResult],
        centers: &[Point3<f64>],
        jacobians: &[Matrix3x7<f64>],
        stage: &JointSample,
        limits: &JointLimits,
    ) -> bool {
        self.n = obstacles
            .len()
            .min(centers.len())
            .min(jacobians.len())
            .min(MAX_POINTS);
        if !self.config.enabled {
            self.state = SafetyState::Off;
            return false;
        }
        let stop = joint_stop_bound(limits, stage);
        let q_dot = SVector::<f64, 7>::from(stage.velocity_rad_s);
        let mut violated = false;
        for i in 0..self.n {
            let o = &obstacles[i];
            self.points[i] = PointSafety::default();
            let Some(separation_m) = o.min_distance_m.filter(|d| d.is_finite()) else {
                continue;
            };
            let to = o.closest_in_world - centers[i];
            let dir = if to.norm() > 1e-9 {
                to / to.norm()
            } else if o.repulsive_in_world_m_s.norm() > 1e-12 {
                -o.repulsive_in_world_m_s.normalize()
            } else {
                Vector3::zeros()
            };
            self.witness[i] =
                self.extent
                    .witness(i, &centers[i], &jacobians[i], &o.closest_in_world);
            let toward_camera = self.occluded_direction(&centers[i], &o.closest_in_world);
            let rep = o.repulsive_in_world_m_s;
            let against_repulsion = if rep.norm() > 1e-9 {
                -rep / rep.norm()
            } else {
                Vector3::zeros()
            };
            let approach = self
                .material(i, &jacobians[i])
                .iter()
                .map(|j| j * q_dot)
                .flat_map(|v| {
                    [
                        v.dot(&dir),
                        v.dot(&toward_camera),
                        v.dot(&against_repulsion),
                    ]
                })
                .fold(f64::NEG_INFINITY, f64::max);
            let toward = -o.obstacle_velocity_in_world_m_s.dot(&dir);
            let terms = self.terms(&jacobians[i], &o.closest_in_world, toward, &stop);
            let s_p = terms.protective_separation_m(approach);
            // NaN anywhere counts as violated (a stop in mode stop, no approach in avoid).
            violated |= separation_m
                .partial_cmp(&s_p)
                .is_none_or(|o| o == std::cmp::Ordering::Less);
            self.points[i] = PointSafety {
                active: true,
                separation_m,
                protective_separation_m: s_p,
                allowed_speed_m_s: terms.allowed_speed_m_s(separation_m),
                approach_speed_m_s: approach,
                toward_obstacle: dir,
                toward_camera,
                against_repulsion,
            };
        }
        let hold = if self.config.mode == SafetyMode::Stop {
            self.latch.set(violated, now_ns);
            self.latch.must_hold(now_ns)
        } else {
            false
        };
        self.state = if hold {
            SafetyState::ProtectiveStop
        } else {
            SafetyState::Monitoring
        };
        hold
    }

    /// Unit vector from `center` toward the camera when `closest` lies at the centre's own
    /// depth (the occlusion rule's worst case for an obstacle in front), else zero.
    fn occluded_direction(&self, center: &Point3<f64>, closest: &Point3<f64>) -> Vector3<f64> {
        let c = &self.sensor.camera_from_world;
        if ((c * center).z - (c * closest).z).abs() > OCCLUDED_DEPTH_M {
            return Vector3::zeros();
        }
        let camera_in_world = c.inverse() * Point3::origin();
        let to = camera_in_world - center;
        if to.norm() > 1e-9 {
            to / to.norm()
        } else {
            Vector3::zeros()
        }
    }

    /// The constraint rows n̂ᵀJ of point `p` (index `i`): each capped direction for each
    /// material point (centre and link-axis witness).
    fn rows(&self, i: usize, p: &PointSafety, centre: &Matrix3x7<f64>) -> [RowSVector<f64, 7>; 6] {
        let dirs = [&p.toward_obstacle, &p.toward_camera, &p.against_repulsion];
        let material = self.material(i, centre);
        std::array::from_fn(|k| dirs[k % 3].transpose() * material[k / 3])
    }

    /// Mode avoid: caps every active point's velocity toward its obstacle at its allowed
    /// speed, at the centre and at the witness (least-norm corrections, then one common
    /// scale factor for what three passes left over); escape is untouched. Marks the cycle reduced where a cap bit. No-op when
    /// off or in mode stop.
    pub fn cap_approach(&mut self, q_dot: [f64; 7], jacobians: &[Matrix3x7<f64>]) -> [f64; 7] {
        if !self.config.enabled || self.config.mode != SafetyMode::Avoid {
            return q_dot;
        }
        let n = self.n.min(jacobians.len());
        let mut v = SVector::<f64, 7>::from(q_dot);
        let mut reduced = false;
        for _pass in 0..3 {
            for (i, (p, centre)) in self.points[..n].iter().zip(jacobians).enumerate() {
                if !p.active {
                    continue;
                }
                for row in self.rows(i, p, centre) {
                    let along = (row * v)[(0, 0)];
                    let gain = row.norm_squared();
                    if along > p.allowed_speed_m_s + 1e-9 && gain > 1e-12 {
                        v -= row.transpose() * ((along - p.allowed_speed_m_s) / gain);
                        reduced = true;
                    }
                }
            }
        }
        let mut factor: f64 = 1.0;
        for (i, (p, centre)) in self.points[..n].iter().zip(jacobians).enumerate() {
            for row in self.rows(i, p, centre) {
                let along = (row * v)[(0, 0)];
                let limit = p.allowed_speed_m_s + 1e-9;
                if p.active && along > limit {
                    factor = factor.min(limit / along);
                }
            }
        }
        if factor < 1.0 {
            v *= factor.max(0.0);
            reduced = true;
        }
        if reduced {
            self.state = SafetyState::Reduced;
        }
        let mut out = [0.0; 7];
        for (o, x) in out.iter_mut().zip(v.iter()) {
            *o = if x.is_finite() { *x } else { 0.0 };
        }
        out
    }
}

#[cfg(test)]
#[path = "ssm_tests.rs"]
mod tests;
