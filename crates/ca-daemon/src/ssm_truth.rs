//! Speed and separation monitoring judged by the simulator's ground truth (issue 18): the
//! plant's closest arm–person pair ([`ca_sim::SsmTruth`]) and the arm's true motion, against
//! the protective separation distance of ISO/TS 15066 computed with the true speeds.
//!
//! Per control cycle, with d the true distance of the pair, v_r the arm's true speed toward
//! the person there and v_h the person's true speed toward the arm (≥ 0):
//! - `contact_approach_speed_max_m_s`: the largest v_r in any cycle with d < 0.02 m (0 if
//!   never);
//! - `collisions_arm_not_approaching`: rising edges of true arm–person contact (d ≤ 0) where
//!   the arm was not moving toward the person (v_r ≤ 5 mm/s): the person walked into the
//!   arm (a subset of the session's `collisions`, counted apart, not hidden);
//! - `ground_truth_ssm_violations`: cycles with d < S_p(v_h, v_r) while the arm is moving
//!   toward the person (v_r > 5 mm/s) and not already braking (v_r not lower than in the
//!   previous cycle). S_p uses the controller's T_r, C, Z_d (at the person's point) and Z_r,
//!   and T_s, S_s of a stop from the measured joint motion (finite differences) through the
//!   Jacobian at the arm's closest point.
//!
//! Evaluation only: the controller never sees any of it.

use ca_control::{ssm, DepthUncertainty, SafetyConfig, SsmTerms};
use ca_depth::Primitive;
use ca_kin::{Chain, LinkPoses};
use ca_sim::{SsmTruth, World};
use ca_traj::{joint_stop_bound, JointLimits, JointSample};

/// True distance below which the arm counts as touching the person, metres.
pub const CONTACT_DISTANCE_M: f64 = 0.02;
/// Arm speed toward the person below which it counts as not approaching, m/s.
pub const REST_SPEED_M_S: f64 = 0.005;

/// What the ground truth says of SSM over a session.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SsmTruthStats {
    /// Largest true arm speed toward the person while within [`CONTACT_DISTANCE_M`], m/s.
    pub contact_approach_speed_max_m_s: f64,
    /// Cycles that broke the protective separation (module docs).
    pub violations: u64,
    /// Contacts begun while the arm was not moving toward the person (module docs).
    pub collisions_arm_not_approaching: u64,
}

/// The per-cycle evaluator; `new` allocates, `update` does not.
#[derive(Debug, Clone)]
pub struct SsmGroundTruth {
    tracker: SsmTruth,
    limits: JointLimits,
    sensor: DepthUncertainty,
    reaction_time_s: f64,
    intrusion_m: f64,
    robot_uncertainty_m: f64,
    previous: Option<JointSample>,
    previous_toward_m_s: Option<f64>,
    in_contact: bool,
    stats: SsmTruthStats,
}

impl SsmGroundTruth {
    /// For an arm with `robot_primitives` collision primitives, the stage's `limits` and
    /// the session's SSM terms.
    pub fn new(
        robot_primitives: usize,
        limits: JointLimits,
        safety: &SafetyConfig,
        sensor: DepthUncertainty,
        frame_period_ns: u64,
        period_ns: u64,
    ) -> Self {
        Self {
            tracker: SsmTruth::new(robot_primitives),
            limits,
            sensor,
            reaction_time_s: ssm::reaction_time_s(
                frame_period_ns,
                period_ns,
                safety.extra_reaction_time_ms,
            ),
            intrusion_m: ssm::intrusion_distance_m(safety.detection_capability_mm),
            robot_uncertainty_m: safety.robot_uncertainty_m,
            previous: None,
            previous_toward_m_s: None,
            in_contact: false,
            stats: SsmTruthStats::default(),
        }
    }

    /// The statistics so far.
    pub fn stats(&self) -> SsmTruthStats {
        self.stats
    }

    /// One step `dt_s` after the previous: the arm at measured joints `q_rad` (`poses` its
    /// FK, `robot_in_world` its primitives) in `world`.
    pub fn update(
        &mut self,
        chain: &Chain,
        poses: &LinkPoses,
        q_rad: &[f64; 7],
        robot_in_world: &[Primitive],
        world: &World,
        dt_s: f64,
    ) {
        let joints = self.joint_motion(q_rad, dt_s);
        let Some(m) = self.tracker.update(robot_in_world, world, dt_s) else {
            self.previous_toward_m_s = None;
            self.in_contact = false;
            return;
        };
        let d = m.pair.distance_m;
        let v_r = m.robot_toward_m_s;
        let contact = d <= 0.0;
        if contact && !self.in_contact && v_r <= REST_SPEED_M_S {
            self.stats.collisions_arm_not_approaching += 1;
        }
        self.in_contact = contact;
        if d < CONTACT_DISTANCE_M {
            let s = &mut self.stats;
            s.contact_approach_speed_max_m_s = s.contact_approach_speed_max_m_s.max(v_r);
        }
        let braking = self.previous_toward_m_s.is_some_and(|prev| v_r < prev);
        self.previous_toward_m_s = Some(v_r);
        if v_r <= REST_SPEED_M_S || braking {
            return;
        }
        let stop = joint_stop_bound(&self.limits, &joints);
        let jacobian = chain
            .primitive_link(m.pair.robot_primitive)
            .map(|link| {
                let in_link = poses.world_from_link(link).inverse() * m.pair.robot_point;
                chain.point_jacobian(poses, link, &in_link)
            })
            .unwrap_or_default();
        let terms = SsmTerms {
            human_speed_m_s: m.human_toward_m_s.max(0.0),
            reaction_time_s: self.reaction_time_s,
            stop_time_s: stop.time_s,
            stop_distance_m: ssm::stop_distance_bound_m(&jacobian, &stop),
            intrusion_m: self.intrusion_m,
            sensor_uncertainty_m: self.sensor.at_point_m(&m.pair.human_point),
            robot_uncertainty_m: self.robot_uncertainty_m,
        };
        if d < terms.protective_separation_m(v_r) {
            self.stats.violations += 1;
        }
    }

    /// The measured joints' velocity and acceleration by finite differences.
    fn joint_motion(&mut self, q_rad: &[f64; 7], dt_s: f64) -> JointSample {
        let mut now = JointSample::at_rest(*q_rad);
        if let (Some(prev), true) = (self.previous, dt_s > 0.0) {
            for (j, q) in q_rad.iter().enumerate() {
                let v = (q - prev.position_rad[j]) / dt_s;
                now.velocity_rad_s[j] = v;
                now.acceleration_rad_s2[j] = (v - prev.velocity_rad_s[j]) / dt_s;
            }
        }
        self.previous = Some(now);
        now
    }
}

#[cfg(test)]
#[path = "ssm_truth_tests.rs"]
mod tests;
