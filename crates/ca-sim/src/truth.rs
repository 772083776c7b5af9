//! The ground-truth monitor (SPEC §6): exact minimum distances between the robot's collision
//! primitives and every obstacle, for evaluation only — the controller never sees them.
//!
//! Sphere/capsule pairs use the closed-form segment–segment distance; half-spaces the
//! endpoint minimum of the (linear) signed distance; boxes a golden-section search of the
//! box's signed distance along the robot segment (a convex function, so the search finds the
//! global minimum, to ~1e-12 m). Pairs that provably cannot beat the best distance so far
//! (bounding balls, with a slack far above rounding) are skipped, which leaves every
//! minimum the same bit for bit. Allocation-free: callable every control cycle.

use ca_depth::Primitive;

use crate::human::HUMAN_PRIMITIVES;
use crate::shapes::SceneShape;
use crate::shapes::{distance_primitive_primitive, distance_primitive_shape, BoundingBall};
use crate::world::{ShapeRole, World};

/// The bounding balls of the person's primitives, made once per sample (no allocation).
pub(crate) struct HumanBalls([BoundingBall; HUMAN_PRIMITIVES]);

impl HumanBalls {
    /// The balls of `world`'s person.
    pub(crate) fn of(world: &World) -> Self {
        let mut balls = [BoundingBall::default(); HUMAN_PRIMITIVES];
        for (ball, h) in balls.iter_mut().zip(world.human_primitives()) {
            *ball = BoundingBall::of(h);
        }
        Self(balls)
    }

    /// The ball of the person's primitive `k`, which is `h`.
    pub(crate) fn get(&self, k: usize, h: &Primitive) -> BoundingBall {
        self.0
            .get(k)
            .copied()
            .unwrap_or_else(|| BoundingBall::of(h))
    }
}

/// Minimum robot–obstacle distances at one instant, metres; negative = penetration depth
/// (for primitive pairs the exact overlap; for boxes and half-spaces the signed distance of the
/// deepest point of the robot's core segment minus its radius). `None` = no such obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundTruthSample {
    /// To the human (all body primitives).
    pub human_m: Option<f64>,
    /// To the ball.
    pub ball_m: Option<f64>,
    /// To the shape named `table` (mounted primitives excluded).
    pub table_m: Option<f64>,
    /// To the shape named `floor` (mounted primitives excluded).
    pub floor_m: Option<f64>,
    /// To any other static solid (walls, props).
    pub other_static_m: Option<f64>,
    /// Minimum over the human and the ball.
    pub obstacle_m: Option<f64>,
    /// Any of the distances above is ≤ 0.
    pub collision: bool,
}

fn min_opt(acc: Option<f64>, d: f64) -> Option<f64> {
    Some(acc.map_or(d, |a| a.min(d)))
}

/// Ground truth between the robot (`robot_in_world`: collision primitives, world frame) and
/// the world. The first `mounted_primitives` primitives belong to links rigidly attached to
/// the table (LWR: links 0 and 1, whose clearance to the table never changes; ca-kin's
/// `Chain::primitive_link` tells which) and are left out of the table, floor and other
/// static distances so a robot standing on its table is not a collision. They still count
/// for the human and the ball.
pub fn ground_truth(
    robot_in_world: &[Primitive],
    mounted_primitives: usize,
    world: &World,
) -> GroundTruthSample {
    let mut s = GroundTruthSample::default();
    let human = HumanBalls::of(world);
    for robot in robot_in_world {
        let robot_ball = BoundingBall::of(robot);
        for (k, h) in world.human_primitives().iter().enumerate() {
            let bound = robot_ball.distance_lower_bound(&human.get(k, h));
            if s.human_m.is_some_and(|m| bound > m) {
                continue; // cannot be nearer (`BoundingBall`): the same minimum
            }
            s.human_m = min_opt(s.human_m, distance_primitive_primitive(robot, h));
        }
        if let Some(ball) = world.ball() {
            s.ball_m = min_opt(s.ball_m, distance_primitive_primitive(robot, ball));
        }
    }
    for robot in robot_in_world.iter().skip(mounted_primitives) {
        let robot_ball = BoundingBall::of(robot);
        for shape in world.static_shapes() {
            let slot = match shape.role {
                ShapeRole::Table => &mut s.table_m,
                ShapeRole::Floor => &mut s.floor_m,
                ShapeRole::Other => &mut s.other_static_m,
            };
            // The box distance is a 64-step search: skip boxes this primitive cannot be
            // nearer to than the best so far (`BoundingBall`; the same minimum).
            if let (SceneShape::Box(bx), Some(m)) = (&shape.shape, *slot) {
                if robot_ball.box_distance_lower_bound(bx) > m {
                    continue;
                }
            }
            *slot = min_opt(*slot, distance_primitive_shape(robot, &shape.shape));
        }
    }
    s.obstacle_m = match (s.human_m, s.ball_m) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    };
    s.collision = [s.human_m, s.ball_m, s.table_m, s.floor_m, s.other_static_m]
        .into_iter()
        .flatten()
        .any(|d| d <= 0.0);
    s
}
