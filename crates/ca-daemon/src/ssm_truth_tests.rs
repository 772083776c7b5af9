#![allow(clippy::unwrap_used, clippy::expect_used)]

use super::*;
use ca_depth::Sphere;
use ca_sim::{BallConfig, HandScript, HumanConfig, SceneConfig};
use nalgebra::{Point3, Vector3};

const STEP_NS: u64 = 1_000_000;

fn chain() -> Chain {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    Chain::from_urdf_path(urdf.as_ref()).unwrap()
}

fn evaluator() -> SsmGroundTruth {
    let limits = JointLimits {
        max_velocity_rad_s: [2.0; 7],
        max_acceleration_rad_s2: [6.0; 7],
        max_jerk_rad_s3: [60.0; 7],
        position_min_rad: [-3.0; 7],
        position_max_rad: [3.0; 7],
    };
    let safety = SafetyConfig::default();
    SsmGroundTruth::new(
        1,
        limits,
        &safety,
        DepthUncertainty::default(),
        33_333_333,
        1_000_000,
    )
}

/// A person walking from 2 m away to stand at the world origin, hand at rest.
fn walker() -> World {
    let human = HumanConfig {
        enabled: true,
        start_xy_m: [0.0, -2.0],
        stand_xy_m: [0.0, 0.0],
        walk_speed_m_s: 1.2,
        enter_time_s: 0.0,
        leave_time_s: 100.0,
        hand: HandScript::Rest,
        ..HumanConfig::default()
    };
    World::new(&SceneConfig::default(), &human, &BallConfig::default()).unwrap()
}

fn sphere(center: Point3<f64>) -> [Primitive; 1] {
    [Primitive::Sphere(Sphere {
        center,
        radius_m: 0.05,
    })]
}

/// Runs `steps` ms with the arm sphere at `centre(k)`; returns the stats and the smallest
/// true distance (by `closest_pair_human`, the tracker's own function).
fn run(
    world: &mut World,
    t0_ns: u64,
    steps: u64,
    centre: impl Fn(u64) -> Point3<f64>,
) -> (SsmTruthStats, f64) {
    let chain = chain();
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&[0.0; 7], &mut poses);
    let mut truth = evaluator();
    let mut min_d = f64::INFINITY;
    for k in 0..steps {
        world.step(t0_ns + k * STEP_NS, &Point3::origin());
        let arm = sphere(centre(k));
        min_d = min_d.min(ca_sim::closest_pair_human(&arm, world).unwrap().distance_m);
        truth.update(&chain, &poses, &[0.0; 7], &arm, world, 1e-3);
    }
    (truth.stats(), min_d)
}

/// The person walks into a still arm: one contact, counted as not caused by the arm.
#[test]
fn a_person_walking_into_a_still_arm_is_counted_apart() {
    // Where the standing person's first primitive (the torso) is, found by standing them.
    let mut standing = walker();
    standing.step(10_000_000_000, &Point3::origin());
    let torso = ca_sim::closest_pair_human(&sphere(Point3::new(0.0, -1.0, 1.0)), &standing)
        .unwrap()
        .human_point;
    let still = torso + Vector3::new(0.0, 0.03, 0.0);
    let (stats, min_d) = run(&mut walker(), 0, 3000, |_| still);
    assert!(min_d < 0.0, "no contact: {min_d}");
    assert_eq!(stats.collisions_arm_not_approaching, 1, "{stats:?}");
}

/// The arm drives into a standing person at 0.3 m/s: a contact, but not one of those.
#[test]
fn an_arm_driving_into_a_person_is_not_counted_apart() {
    let mut world = walker();
    world.step(10_000_000_000, &Point3::origin());
    let start = Point3::new(0.0, -1.0, 1.0);
    let pair = ca_sim::closest_pair_human(&sphere(start), &world).unwrap();
    // The sphere's surface 0.1 m from the person, then 0.3 m/s straight at them.
    let from = start + pair.toward_human * (pair.distance_m - 0.1);
    let centre = move |k: u64| from + pair.toward_human * (0.3 * k as f64 * 1e-3);
    let (stats, min_d) = run(&mut world, 10_000_000_000, 1000, centre);
    assert!(min_d < 0.0, "no contact: {min_d}");
    assert_eq!(stats.collisions_arm_not_approaching, 0, "{stats:?}");
    assert!(stats.contact_approach_speed_max_m_s > 0.25, "{stats:?}");
}
