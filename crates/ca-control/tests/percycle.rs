//! Per-cycle distances through the library (issue 19): a frame perceived with the arm at
//! q₁, then re-evaluated by the control core's per-cycle stage at the measured q₂, gives
//! exactly what the full distance kernel gives on that frame (self-filtered at q₁, as it
//! stays per frame) with the control spheres at q₂, for every control point; a pose beyond
//! the margin is refused.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_control::per_cycle::{margin_m, PerCycle};
use ca_control::{Perception, PerceptionResult, Settings};
use ca_depth::{
    Camera, CameraIntrinsics, ControlSphere, DepthFrame, DistanceKernel, PointDistance,
    RepulsionParams,
};
use ca_kin::{Chain, LinkPoses};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The frame perceived at q₁ and the per-cycle stage holding its candidates.
struct Fixture {
    chain: Chain,
    q1: [f64; 7],
    camera: Camera,
    world_from_camera: Isometry3<f64>,
    settings: Settings,
    at_capture: Perception,
    frame_result: PerceptionResult,
    points: ca_kin::ControlPoints,
    per_cycle: PerCycle,
}

fn fixture() -> Fixture {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = Chain::from_urdf_path(urdf.as_ref()).unwrap();
    let q1 = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&q1, &mut poses);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    // A camera 1 m in front of the tool; a wall 20 cm behind it and a "hand" (a patch 8 cm
    // in front of the tool, towards the camera), some pixels without depth.
    let eye = tool + Vector3::x();
    let world_from_camera = Isometry3::face_towards(&eye, &tool, &-Vector3::z());
    let camera = Camera::new(CameraIntrinsics {
        width: 160,
        height: 120,
        fx: 140.0,
        fy: 140.0,
        cx: 79.5,
        cy: 59.5,
    })
    .unwrap();
    let mut frame = DepthFrame::new(160, 120);
    for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
        let (u, v) = (i % 160, i / 160);
        *d = if (70..100).contains(&u) && (40..75).contains(&v) {
            0.92
        } else if (u * 7 + v * 3) % 97 == 0 {
            0.0
        } else {
            1.2
        };
    }
    let mut settings = Settings::new(q1, 1_000_000, 33_333_333);
    settings.perception.velocity_rotation = false;
    let margin = margin_m(&settings);
    let mut at_capture = Perception::new(
        &settings.perception,
        chain.clone(),
        &camera,
        world_from_camera,
    )
    .unwrap();
    at_capture.enable_per_cycle(margin).unwrap();
    let mut frame_result = PerceptionResult::default();
    at_capture.process(&frame, 5, &q1, &mut frame_result);
    assert!(!frame_result.invalid);
    let mut package = at_capture.candidate_buffer().unwrap();
    at_capture.swap_candidates(&mut package);
    let points = ca_control::perception::control_points(&settings.perception, &chain).unwrap();
    let mut per_cycle = PerCycle::new(&settings, &chain, &points);
    per_cycle.accept(&mut package, &frame_result);
    Fixture {
        chain,
        q1,
        camera,
        world_from_camera,
        settings,
        at_capture,
        frame_result,
        points,
        per_cycle,
    }
}

#[test]
fn per_cycle_results_equal_a_full_perception_at_the_measured_pose() {
    let Fixture {
        chain,
        q1,
        camera,
        world_from_camera,
        settings,
        at_capture,
        frame_result,
        points,
        mut per_cycle,
    } = fixture();
    let mut poses = LinkPoses::new(&chain);
    let params = RepulsionParams {
        rho_m: settings.perception.rho_m as f32,
        alpha: settings.perception.alpha as f32,
        v_max_m_s: settings.perception.v_max_m_s as f32,
    };
    let mut kernel = DistanceKernel::new(&camera, params, points.len()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut exact, mut refused, mut in_range) = (0, 0, 0);
    for _ in 0..40 {
        // Joint moves of up to 0.08 rad: many poses inside the margin, some beyond it.
        let mut q2 = q1;
        for q in &mut q2 {
            *q += rng.gen_range(-0.08..0.08);
        }
        let mut latest = frame_result;
        let all = per_cycle.update(10, &q2, &mut latest);
        if !all {
            refused += 1;
            continue;
        }
        exact += 1;
        // The oracle: the full kernel on the q₁-filtered frame, spheres at q₂.
        chain.forward(&q2, &mut poses);
        let mut centers = vec![Point3::origin(); points.len()];
        points.positions_in_world(&poses, &mut centers);
        let camera_from_world = world_from_camera.inverse();
        let spheres: Vec<ControlSphere> = centers
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let p = camera_from_world * c;
                ControlSphere {
                    center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                    radius_m: points.radius_m(i) as f32,
                }
            })
            .collect();
        let mut want = vec![PointDistance::default(); spheres.len()];
        kernel
            .compute(at_capture.filtered_frame(), &spheres, &mut want)
            .unwrap();
        for (i, want) in want.iter().enumerate() {
            let got = &latest.points[i];
            assert_eq!(
                got.min_distance_m,
                want.min_distance_m.map(f64::from),
                "point {i}"
            );
            assert_eq!(got.pixels_in_range, want.pixels_in_range, "point {i}");
            if want.min_distance_m.is_none() {
                continue;
            }
            in_range += 1;
            let [x, y, z] = want.closest_point_in_camera_m.map(f64::from);
            let closest = world_from_camera * Point3::new(x, y, z);
            let [rx, ry, rz] = want.repulsive_in_camera_m_s.map(f64::from);
            let repulsive = world_from_camera.rotation * Vector3::new(rx, ry, rz);
            assert_eq!(got.closest_in_world, closest, "point {i}");
            assert_eq!(got.repulsive_in_world_m_s, repulsive, "point {i}");
        }
    }
    assert!(
        exact >= 10 && refused >= 1,
        "{exact} exact, {refused} refused"
    );
    assert!(in_range >= exact, "{in_range} points saw something");
}

/// A pose evaluated again (the point has not moved: its result is reused, not recomputed)
/// gives the same results as the first time, also when the caller's result was reset to
/// the frame's in between, and after another pose.
#[test]
fn an_unmoved_pose_gives_the_same_results_again() {
    let Fixture {
        q1,
        frame_result,
        mut per_cycle,
        ..
    } = fixture();
    let mut q2 = q1;
    q2[3] += 0.01;
    q2[5] -= 0.01;
    let mut first = frame_result;
    assert!(per_cycle.update(10, &q2, &mut first));
    assert_ne!(
        first.points, frame_result.points,
        "the move changes the results"
    );
    for q in [q2, q1, q2] {
        let mut again = frame_result;
        assert!(per_cycle.update(11, &q, &mut again));
        if q == q2 {
            assert_eq!(again.points, first.points);
        }
    }
    assert_eq!(per_cycle.updates(), 4);
}
