//! The SSM ground truth (issue 18): the closest arm–person pair against brute-force
//! sampling, and the pair's velocities against a motion given by hand.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ca_depth::{Capsule, Primitive};
use ca_sim::{
    closest_pair_human, BallConfig, HandScript, HumanConfig, SceneConfig, SsmTruth, World,
};
use nalgebra::{Point3, Vector3};

fn standing_person() -> World {
    let human = HumanConfig {
        hand: HandScript::Rest,
        ..HumanConfig::default()
    };
    let mut world = World::new(&SceneConfig::default(), &human, &BallConfig::default()).unwrap();
    world.step(5_000_000_000, &Point3::origin());
    world
}

fn segment(p: &Primitive) -> (Point3<f64>, Point3<f64>, f64) {
    match p {
        Primitive::Sphere(s) => (s.center, s.center, s.radius_m),
        Primitive::Capsule(c) => (c.a, c.b, c.radius_m),
    }
}

/// Surface distance by sampling both core segments (overestimates by < 1 mm here).
fn sampled(p: &Primitive, q: &Primitive) -> f64 {
    let ((p0, p1, rp), (q0, q1, rq)) = (segment(p), segment(q));
    let n = 400;
    let mut best = f64::INFINITY;
    for i in 0..=n {
        let a = p0 + (p1 - p0) * (i as f64 / n as f64);
        for j in 0..=n {
            let b = q0 + (q1 - q0) * (j as f64 / n as f64);
            best = best.min((a - b).norm());
        }
    }
    best - rp - rq
}

fn arm_at(offset: Vector3<f64>) -> [Primitive; 2] {
    let cap = |a: [f64; 3], b: [f64; 3]| {
        Primitive::Capsule(Capsule {
            a: Point3::from(a) + offset,
            b: Point3::from(b) + offset,
            radius_m: 0.07,
        })
    };
    [
        cap([0.0, 0.0, 0.3], [-0.3, 0.0, 0.6]),
        cap([-0.3, 0.0, 0.6], [-0.5, -0.1, 0.5]),
    ]
}

#[test]
fn closest_pair_matches_brute_force_and_lies_on_both_surfaces() {
    let world = standing_person();
    let arm = arm_at(Vector3::zeros());
    let pair = closest_pair_human(&arm, &world).unwrap();
    let brute = arm
        .iter()
        .flat_map(|r| world.human_primitives().iter().map(move |h| sampled(r, h)))
        .fold(f64::INFINITY, f64::min);
    assert!(
        pair.distance_m <= brute + 1e-12 && brute - pair.distance_m < 1e-3,
        "{pair:?} {brute}"
    );
    let gap = (pair.human_point - pair.robot_point).norm();
    assert!(
        (gap - pair.distance_m).abs() < 1e-9,
        "points {gap} vs {}",
        pair.distance_m
    );
    let (a, b, r) = segment(&arm[pair.robot_primitive]);
    let t = ((pair.robot_point - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
    assert!(((pair.robot_point - (a + (b - a) * t)).norm() - r).abs() < 1e-9);
    assert!((pair.toward_human.norm() - 1.0).abs() < 1e-12);
}

#[test]
fn velocities_along_the_pair_follow_the_motion() {
    let world = standing_person();
    let dt_s = 1e-3;
    let start = arm_at(Vector3::zeros());
    let pair = closest_pair_human(&start, &world).unwrap();
    // The arm translates at 0.5 m/s toward the person along the pair, plus 0.3 m/s across.
    let n = pair.toward_human;
    let across = n.cross(&Vector3::z()).normalize();
    let v = n * 0.5 + across * 0.3;
    let mut truth = SsmTruth::new(2);
    let first = truth.update(&start, &world, dt_s).unwrap();
    assert_eq!((first.robot_toward_m_s, first.human_toward_m_s), (0.0, 0.0));
    let moved = arm_at(v * dt_s);
    let m = truth.update(&moved, &world, dt_s).unwrap();
    assert!((m.robot_toward_m_s - 0.5).abs() < 1e-3, "{m:?}");
    assert!(m.human_toward_m_s.abs() < 1e-9, "the person stands: {m:?}");
    assert!((m.robot_velocity_m_s - v).norm() < 1e-9);
    // Moving away reads negative.
    let back = arm_at(v * dt_s - n * 0.001);
    let m = truth.update(&back, &world, dt_s).unwrap();
    assert!((m.robot_toward_m_s + 1.0).abs() < 1e-2, "{m:?}");
}
