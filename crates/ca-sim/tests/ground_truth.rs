//! The ground-truth monitor against brute-force sampling, and the human model's bounds.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ca_depth::{Capsule, Primitive, Sphere};
use ca_sim::{
    distance_primitive_primitive, distance_primitive_shape, ground_truth, BallConfig, HandScript,
    HumanConfig, OrientedBox, PassScript, PathScript, SceneConfig, SceneShape, World,
    HUMAN_PRIMITIVES,
};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn point() -> impl Strategy<Value = Point3<f64>> {
    (-0.5..0.5_f64, -0.5..0.5_f64, -0.5..0.5_f64).prop_map(|(x, y, z)| Point3::new(x, y, z))
}

fn primitive() -> impl Strategy<Value = Primitive> {
    prop_oneof![
        (point(), 0.01..0.15_f64)
            .prop_map(|(center, radius_m)| Primitive::Sphere(Sphere { center, radius_m })),
        (point(), point(), 0.01..0.15_f64)
            .prop_map(|(a, b, radius_m)| Primitive::Capsule(Capsule { a, b, radius_m })),
    ]
}

fn axis(p: &Primitive) -> (Point3<f64>, Point3<f64>, f64) {
    match p {
        Primitive::Sphere(s) => (s.center, s.center, s.radius_m),
        Primitive::Capsule(c) => (c.a, c.b, c.radius_m),
    }
}

/// Brute force: both core segments sampled at `n` points, minimum pairwise distance minus
/// the radii. Converges from above to the exact value.
fn sampled_primitive_distance(p: &Primitive, q: &Primitive, n: usize) -> f64 {
    let (p0, p1, rp) = axis(p);
    let (q0, q1, rq) = axis(q);
    let qs: Vec<Point3<f64>> = (0..=n)
        .map(|j| q0 + (q1 - q0) * (j as f64 / n as f64))
        .collect();
    let mut best = f64::INFINITY;
    for i in 0..=n {
        let a = p0 + (p1 - p0) * (i as f64 / n as f64);
        for b in &qs {
            best = best.min((a - b).norm_squared());
        }
    }
    best.sqrt() - rp - rq
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn primitive_distance_equals_brute_force_sampling(p in primitive(), q in primitive()) {
        let exact = distance_primitive_primitive(&p, &q);
        let sampled = sampled_primitive_distance(&p, &q, 600);
        // Sampling only overestimates; with 600 samples of ≤ 1.8 m segments the error is
        // below half a sample spacing (1.5 mm).
        prop_assert!(exact <= sampled + 1e-12, "exact {} sampled {}", exact, sampled);
        prop_assert!(sampled - exact < 1.5e-3, "exact {} sampled {}", exact, sampled);
    }

    #[test]
    fn box_distance_equals_brute_force_surface_sampling(
        p in primitive(),
        c in point(),
        roll in -1.0..1.0_f64, pitch in -1.0..1.0_f64, yaw in -1.0..1.0_f64,
        hx in 0.05..0.3_f64, hy in 0.05..0.3_f64, hz in 0.05..0.3_f64,
    ) {
        let bx = OrientedBox {
            frame_from_box: Isometry3::from_parts((c.coords * 3.0).into(), UnitQuaternion::from_euler_angles(roll, pitch, yaw)),
            half_extents_m: Vector3::new(hx, hy, hz),
        };
        let exact = distance_primitive_shape(&p, &SceneShape::Box(bx));
        let (a, b, r) = axis(&p);
        // Independent oracle for the separated case: sample the box surface (a grid on each
        // face) and the robot's core segment, take the minimum pairwise distance.
        let n = 40;
        let mut surface = Vec::new();
        for k in 0..3 {
            for sign in [-1.0, 1.0] {
                for i in 0..=n {
                    for j in 0..=n {
                        let mut local = Vector3::zeros();
                        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
                        local[k] = sign * bx.half_extents_m[k];
                        local[k1] = (2.0 * i as f64 / n as f64 - 1.0) * bx.half_extents_m[k1];
                        local[k2] = (2.0 * j as f64 / n as f64 - 1.0) * bx.half_extents_m[k2];
                        surface.push(bx.frame_from_box * Point3::from(local));
                    }
                }
            }
        }
        let m = 200;
        let mut best = f64::INFINITY;
        let mut core_inside = false;
        for i in 0..=m {
            let s = a + (b - a) * (i as f64 / m as f64);
            core_inside |= bx.signed_distance(&s) < 0.0;
            for q in &surface {
                best = best.min((s - q).norm_squared());
            }
        }
        if core_inside {
            prop_assert!(exact < 0.0);
        } else {
            let sampled = best.sqrt() - r;
            prop_assert!(exact <= sampled + 1e-9, "exact {} sampled {}", exact, sampled);
            prop_assert!(sampled - exact < 0.012, "exact {} sampled {}", exact, sampled);
        }
    }
}

#[test]
fn ground_truth_reports_each_obstacle_class_and_skips_mounted_links_for_the_table() {
    let ball = BallConfig {
        enabled: true,
        radius_m: 0.1,
        path: PathScript::Keyframes {
            keyframes: vec![
                ca_sim::Keyframe {
                    t_s: 0.0,
                    xyz_m: [0.5, 0.0, 0.5],
                },
                ca_sim::Keyframe {
                    t_s: 10.0,
                    xyz_m: [0.5, 0.0, 0.5],
                },
            ],
        },
    };
    let human = HumanConfig {
        hand: HandScript::Rest,
        ..HumanConfig::default()
    };
    let mut world = World::new(&SceneConfig::default(), &human, &ball).unwrap();
    world.step(5_000_000_000, &Point3::origin());
    let base = Primitive::Capsule(Capsule {
        a: Point3::new(0.0, 0.0, 0.08),
        b: Point3::new(0.0, 0.0, 0.11),
        radius_m: 0.07,
    });
    let forearm = Primitive::Capsule(Capsule {
        a: Point3::new(0.0, 0.0, 0.3),
        b: Point3::new(0.2, 0.0, 0.5),
        radius_m: 0.07,
    });
    let robot = [base, forearm];
    let truth = ground_truth(&robot, 1, &world);
    // Ball centre (0.5, 0, 0.5) to the forearm end (0.2, 0, 0.5): 0.3 − 0.07 − 0.1.
    assert!((truth.ball_m.unwrap() - 0.13).abs() < 1e-12);
    // The table top is z = 0; the forearm's lowest core point is at 0.3.
    assert!((truth.table_m.unwrap() - 0.23).abs() < 1e-9);
    assert!((truth.floor_m.unwrap() - 1.03).abs() < 1e-9);
    assert!(truth.human_m.unwrap() > 0.3 && truth.human_m.unwrap() < 1.5);
    assert!(!truth.collision);
    // Without skipping the base, it is 0.01 m above the table.
    assert!((ground_truth(&robot, 0, &world).table_m.unwrap() - 0.01).abs() < 1e-9);
    // A robot sphere inside the ball is a collision.
    let hit = [Primitive::Sphere(Sphere {
        center: Point3::new(0.5, 0.0, 0.45),
        radius_m: 0.05,
    })];
    let truth = ground_truth(&hit, 0, &world);
    assert!(truth.collision && truth.ball_m.unwrap() < 0.0);
}

#[test]
fn pursuit_hand_respects_its_speed_and_acceleration_bounds_and_reaches_the_tool() {
    let (v_max, a_max) = (0.7, 1.5);
    let human = HumanConfig {
        hand: HandScript::Pursuit {
            start_s: 5.0,
            end_s: 11.0,
            max_speed_m_s: v_max,
            max_accel_m_s2: a_max,
            target_offset_m: [0.0; 3],
        },
        ..HumanConfig::default()
    };
    let mut world = World::new(&SceneConfig::default(), &human, &BallConfig::default()).unwrap();
    let tool = Point3::new(-0.6, 0.0, 0.4);
    let dt_ns = 1_000_000_u64;
    let mut prev: Option<(Point3<f64>, Vector3<f64>)> = None;
    let mut closest = f64::INFINITY;
    // The body stands still from arrival (3.55 s) to leave (14 s): world motion = hand motion.
    for k in 3_700..13_900_u64 {
        world.step(k * dt_ns, &tool);
        let hand = world.hand_in_world().unwrap();
        closest = closest.min((hand - tool).norm());
        if let Some((p, v_prev)) = prev {
            let v = (hand - p) / 1e-3;
            assert!(v.norm() <= v_max + 1e-9, "speed {} at {k} ms", v.norm());
            assert!(
                (v - v_prev).norm() / 1e-3 <= a_max + 1e-6,
                "accel at {k} ms"
            );
            prev = Some((hand, v));
        } else {
            prev = Some((hand, Vector3::zeros()));
        }
        // Arm links follow the hand: the upper arm keeps its length.
        if let Primitive::Capsule(c) = world.human_primitives()[5] {
            assert!(((c.b - c.a).norm() - 0.3).abs() < 1e-9);
        }
    }
    assert_eq!(world.human_primitives().len(), HUMAN_PRIMITIVES);
    assert!(closest < 0.01, "hand came within {closest} m of the tool");
    // After withdrawing and walking out the human is far from the robot again.
    world.step(20_000_000_000, &tool);
    let robot = [Primitive::Sphere(Sphere {
        center: tool,
        radius_m: 0.05,
    })];
    assert!(ground_truth(&robot, 0, &world).human_m.unwrap() > 2.0);
    // Going back in time reproduces the same state.
    world.step(8_000_000_000, &tool);
    let again = world.hand_in_world().unwrap();
    let mut fresh = World::new(&SceneConfig::default(), &human, &BallConfig::default()).unwrap();
    fresh.step(8_000_000_000, &tool);
    assert_eq!(again, fresh.hand_in_world().unwrap());
}

#[test]
fn scripted_hand_and_ball_follow_their_paths_and_exist_only_while_active() {
    let keys = vec![
        ca_sim::Keyframe {
            t_s: 5.0,
            xyz_m: [-0.5, -0.3, 0.3],
        },
        ca_sim::Keyframe {
            t_s: 6.0,
            xyz_m: [-0.5, -0.1, 0.5],
        },
    ];
    let human = HumanConfig {
        hand: HandScript::Keyframes { keyframes: keys },
        ..HumanConfig::default()
    };
    let ball = BallConfig {
        enabled: true,
        radius_m: 0.1,
        path: PathScript::Pass(PassScript {
            from_m: [-0.6, -1.0, 0.45],
            to_m: [-0.6, 1.0, 0.45],
            speed_m_s: 2.0,
            start_s: 5.0,
            count: 1,
        }),
    };
    let mut world = World::new(&SceneConfig::default(), &human, &ball).unwrap();
    let any = Point3::origin();
    world.step(4_900_000_000, &any);
    assert!(world.ball().is_none());
    let rest = world.hand_in_world().unwrap();
    world.step(5_500_000_000, &any);
    let hand = world.hand_in_world().unwrap();
    assert!((hand - Point3::new(-0.5, -0.2, 0.4)).norm() < 1e-12);
    // The forearm ends at the hand, the hand sphere is centred on it.
    match (world.human_primitives()[6], world.human_primitives()[7]) {
        (Primitive::Capsule(forearm), Primitive::Sphere(s)) => {
            assert_eq!(forearm.b, hand);
            assert_eq!(s.center, hand);
        }
        other => panic!("unexpected primitives {other:?}"),
    }
    // Ball at 0.5 s into a 2 m/s pass: 1 m along it.
    match world.ball() {
        Some(Primitive::Sphere(s)) => {
            assert!((s.center - Point3::new(-0.6, 0.0, 0.45)).norm() < 1e-12)
        }
        other => panic!("ball missing: {other:?}"),
    }
    world.step(6_100_000_000, &any);
    assert!(world.ball().is_none());
    // After the keyframes the hand is back at rest (same body position as before).
    assert!((world.hand_in_world().unwrap() - rest).norm() < 1e-9);
}

#[test]
fn lab_start_pose_is_collision_free_until_the_hand_arrives() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = ca_kin::Chain::from_urdf_path(std::path::Path::new(urdf)).unwrap();
    let mut poses = ca_kin::LinkPoses::new(&chain);
    chain.forward(&[0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0], &mut poses);
    let mut robot = chain.primitive_buffer();
    chain.collision_primitives(&poses, &Isometry3::identity(), &mut robot);
    let mounted = chain.mounted_primitives();
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    let mut world = World::new(
        &SceneConfig::default(),
        &HumanConfig::default(),
        &BallConfig::default(),
    )
    .unwrap();
    world.step(0, &tool);
    let start = ground_truth(&robot, mounted, &world);
    assert!(!start.collision, "{start:?}");
    assert!(start.table_m.unwrap() > 0.05 && start.human_m.unwrap() > 2.0);
    // The default script's hand (radius 5 cm) reaches the held tool: contact.
    world.step(9_000_000_000, &tool);
    let reach = ground_truth(&robot, mounted, &world);
    assert!(reach.collision && reach.human_m.unwrap() < 0.0, "{reach:?}");
}

/// Robot primitives within ±0.5 m of the tool's rest point, where the default person's
/// hand reaches (so the person, the table and the floor are all near some of them).
fn arm_near_tool() -> impl Strategy<Value = Vec<Primitive>> {
    prop::collection::vec(primitive(), 1..9).prop_map(|ps| {
        let tool = Vector3::new(-0.6, 0.0, 0.4);
        ps.into_iter()
            .map(|p| match p {
                Primitive::Sphere(s) => Primitive::Sphere(Sphere {
                    center: s.center + tool,
                    ..s
                }),
                Primitive::Capsule(c) => Primitive::Capsule(Capsule {
                    a: c.a + tool,
                    b: c.b + tool,
                    ..c
                }),
            })
            .collect()
    })
}

fn min_of(ds: impl Iterator<Item = f64>) -> Option<f64> {
    ds.reduce(f64::min)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The monitor skips pairs by bounding balls; every minimum must still be exactly the
    /// one of all pairs (person, table, floor, wall), and the SSM closest pair the nearest.
    #[test]
    fn ground_truth_skipping_pairs_gives_the_minimum_of_all_pairs(
        robot in arm_near_tool(),
        t_ms in 0u64..12_000,
        mounted in 0usize..2,
    ) {
        let mut world = World::new(
            &SceneConfig::default(),
            &HumanConfig::default(),
            &BallConfig::default(),
        )
        .unwrap();
        world.step(t_ms * 1_000_000, &Point3::new(-0.6, 0.0, 0.4));
        let truth = ground_truth(&robot, mounted, &world);
        let human = min_of(robot.iter().flat_map(|r| {
            world.human_primitives().iter().map(move |h| distance_primitive_primitive(r, h))
        }));
        prop_assert_eq!(truth.human_m.map(f64::to_bits), human.map(f64::to_bits));
        for (role, got) in [
            (ca_sim::ShapeRole::Table, truth.table_m),
            (ca_sim::ShapeRole::Floor, truth.floor_m),
            (ca_sim::ShapeRole::Other, truth.other_static_m),
        ] {
            let all = min_of(robot.iter().skip(mounted).flat_map(|r| {
                world
                    .static_shapes()
                    .iter()
                    .filter(move |s| s.role == role)
                    .map(move |s| distance_primitive_shape(r, &s.shape))
            }));
            prop_assert_eq!(got.map(f64::to_bits), all.map(f64::to_bits), "{:?}", role);
        }
        if let (Some(pair), Some(human)) = (ca_sim::closest_pair_human(&robot, &world), human) {
            prop_assert!((pair.distance_m - human).abs() < 1e-12, "{} vs {}", pair.distance_m, human);
        }
    }
}
