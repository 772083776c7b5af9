//! Ground truth for speed and separation monitoring (issue 18): the closest pair between
//! the arm's collision primitives and the person's, and the true velocities of both there.
//! For evaluation only, never for the controller.
//!
//! Velocities are finite differences of the same material points over one step: the point
//! at parameter s of a primitive's core segment now and in the previous step (for a sphere,
//! its centre). The surface points differ from these by the radius along the pair's
//! direction; their extra speed from rotation (ω·r, a few mm/s for the arm's 7 cm links at
//! typical ω) is left out. Allocation-free after `new`.

use ca_depth::Primitive;
use nalgebra::{Point3, Vector3};

use crate::shapes::{segment_of, segment_segment_closest, BoundingBall};
use crate::truth::HumanBalls;
use crate::world::World;

/// The closest pair between the arm and the person at one instant, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPair {
    /// Surface distance, metres (negative = overlap).
    pub distance_m: f64,
    /// Index of the robot primitive (in the slice given).
    pub robot_primitive: usize,
    /// Index of the human primitive (in [`World::human_primitives`]).
    pub human_primitive: usize,
    /// Closest point on the robot's surface, metres.
    pub robot_point: Point3<f64>,
    /// Closest point on the person's surface, metres.
    pub human_point: Point3<f64>,
    /// Unit vector from the robot point toward the person.
    pub toward_human: Vector3<f64>,
    robot_s: f64,
    human_t: f64,
}

/// The closest pair and the motion along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMotion {
    /// The pair now.
    pub pair: ClosestPair,
    /// The robot point's velocity, m/s.
    pub robot_velocity_m_s: Vector3<f64>,
    /// The robot's speed toward the person along the pair (negative = away), m/s.
    pub robot_toward_m_s: f64,
    /// The person's speed toward the robot along the pair (negative = away), m/s.
    pub human_toward_m_s: f64,
}

fn point_at(p: &Primitive, s: f64) -> Point3<f64> {
    let (a, b, _) = segment_of(p);
    a + (b - a) * s
}

/// The closest pair between `robot_in_world` and the world's person (`None` without one).
pub fn closest_pair_human(robot_in_world: &[Primitive], world: &World) -> Option<ClosestPair> {
    let mut best: Option<ClosestPair> = None;
    let balls = HumanBalls::of(world);
    for (i, robot) in robot_in_world.iter().enumerate() {
        let (p0, p1, rp) = segment_of(robot);
        let robot_ball = BoundingBall::of(robot);
        for (k, human) in world.human_primitives().iter().enumerate() {
            // A pair that cannot be nearer than the best so far is skipped below anyway.
            let bound = robot_ball.distance_lower_bound(&balls.get(k, human));
            if best.is_some_and(|b| bound >= b.distance_m) {
                continue;
            }
            let (q0, q1, rq) = segment_of(human);
            let (s, t, d_sq) = segment_segment_closest(&p0, &p1, &q0, &q1);
            let d = d_sq.sqrt() - rp - rq;
            if best.is_some_and(|b| b.distance_m <= d) || !d.is_finite() {
                continue;
            }
            let (core_r, core_h) = (p0 + (p1 - p0) * s, q0 + (q1 - q0) * t);
            let axis = core_h - core_r;
            let toward_human = if axis.norm() > 1e-12 {
                axis / axis.norm()
            } else {
                Vector3::z()
            };
            best = Some(ClosestPair {
                distance_m: d,
                robot_primitive: i,
                human_primitive: k,
                robot_point: core_r + toward_human * rp,
                human_point: core_h - toward_human * rq,
                toward_human,
                robot_s: s,
                human_t: t,
            });
        }
    }
    best
}

/// Tracks the closest pair from step to step for its velocities.
#[derive(Debug, Clone)]
pub struct SsmTruth {
    previous_robot: Vec<Primitive>,
    previous_human: Vec<Primitive>,
    have_previous: bool,
}

impl SsmTruth {
    /// Sized for `robot_primitives` robot primitives and the human model.
    pub fn new(robot_primitives: usize) -> Self {
        Self {
            previous_robot: Vec::with_capacity(robot_primitives),
            previous_human: Vec::with_capacity(crate::human::HUMAN_PRIMITIVES),
            have_previous: false,
        }
    }

    /// The pair now and its motion since the previous call `dt_s` ago (zero velocities on
    /// the first call or when the primitives changed in number). No allocation while the
    /// counts stay within those of `new`.
    pub fn update(
        &mut self,
        robot_in_world: &[Primitive],
        world: &World,
        dt_s: f64,
    ) -> Option<PairMotion> {
        let pair = closest_pair_human(robot_in_world, world);
        let human = world.human_primitives();
        let comparable = self.have_previous
            && dt_s > 0.0
            && self.previous_robot.len() == robot_in_world.len()
            && self.previous_human.len() == human.len();
        let motion = pair.map(|pair| {
            let (mut v_r, mut v_h) = (Vector3::zeros(), Vector3::zeros());
            if comparable {
                let (i, k) = (pair.robot_primitive, pair.human_primitive);
                v_r = (point_at(&robot_in_world[i], pair.robot_s)
                    - point_at(&self.previous_robot[i], pair.robot_s))
                    / dt_s;
                v_h = (point_at(&human[k], pair.human_t)
                    - point_at(&self.previous_human[k], pair.human_t))
                    / dt_s;
            }
            PairMotion {
                pair,
                robot_velocity_m_s: v_r,
                robot_toward_m_s: v_r.dot(&pair.toward_human),
                human_toward_m_s: -v_h.dot(&pair.toward_human),
            }
        });
        self.previous_robot.clear();
        self.previous_robot.extend_from_slice(robot_in_world);
        self.previous_human.clear();
        self.previous_human.extend_from_slice(human);
        self.have_previous = true;
        motion
    }
}
