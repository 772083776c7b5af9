//! Per-cycle distances with two cameras through the library (issues 19 + 17): frames of
//! both cameras perceived with the arm at q₁, then re-evaluated by the control core's
//! per-cycle stage at the measured q₂, give exactly what the multi-camera kernel gives on
//! the two filtered frames (with both frames clearing) with the control spheres at q₂, for
//! every control point; a pose beyond the margin is refused.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_control::per_cycle::{margin_m, PerCycle};
use ca_control::{Perception, PerceptionResult, Settings};
use ca_depth::{
    Camera, CameraInput, CameraIntrinsics, CameraRig, DepthFrame, MultiCameraKernel,
    MultiPointDistance, RepulsionParams, WorldSphere,
};
use ca_kin::{Chain, LinkPoses};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn camera() -> Camera {
    Camera::new(CameraIntrinsics {
        width: 160,
        height: 120,
        fx: 140.0,
        fy: 140.0,
        cx: 79.5,
        cy: 59.5,
    })
    .unwrap()
}

/// A frame of a wall `wall_m` from the camera with a patch at `hand_m` in its middle,
/// some pixels without depth.
fn frame(wall_m: f32, hand_m: f32) -> DepthFrame {
    let mut frame = DepthFrame::new(160, 120);
    for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
        let (u, v) = (i % 160, i / 160);
        *d = if (30..130).contains(&u) && (20..100).contains(&v) {
            hand_m
        } else if (u * 7 + v * 3) % 97 == 0 {
            0.0
        } else {
            wall_m
        };
    }
    frame
}

#[test]
fn two_camera_per_cycle_results_equal_the_multi_camera_kernel_at_the_measured_pose() {
    // Every point every update (the default takes the points in turn at 100 Hz each).
    check_at_rate(1000.0);
}

/// At the default `perception.multi_camera_distance_rate_hz` (100 Hz at 1 kHz: one point
/// per update, in rotation) each update evaluates exactly the point whose turn it is (equal
/// to the kernel at the measured pose) and leaves the others as they were.
#[test]
fn two_camera_points_take_turns_each_exact_at_its_own_pose() {
    check_at_rate(100.0);
}

fn check_at_rate(multi_rate_hz: f64) {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = Chain::from_urdf_path(urdf.as_ref()).unwrap();
    let q1 = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&q1, &mut poses);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    // Camera 0 1 m in front of the tool along x, camera 1 1 m beside it along y: camera 0's
    // "hand" (a patch 12 cm before the tool) hides the tool; camera 1 sees past it (its
    // walls beyond the arm clear assumed points around the arm's silhouette).
    let eye0 = tool + Vector3::x();
    let eye1 = tool + Vector3::y();
    let poses_wc = [
        Isometry3::face_towards(&eye0, &tool, &-Vector3::z()),
        Isometry3::face_towards(&eye1, &tool, &-Vector3::z()),
    ];
    let cams = [camera(), camera()];
    let frames = [frame(1.2, 0.88), frame(1.5, 1.4)];
    let mut settings = Settings::new(q1, 1_000_000, 33_333_333);
    settings.perception.velocity_rotation = false;
    settings.perception.multi_camera_distance_rate_hz = multi_rate_hz;
    let cameras = [
        (cams[0].clone(), poses_wc[0]),
        (cams[1].clone(), poses_wc[1]),
    ];
    let mut perception =
        Perception::with_cameras(&settings.perception, chain.clone(), &cameras).unwrap();
    perception.enable_per_cycle(margin_m(&settings)).unwrap();
    let mut result = PerceptionResult::default();
    perception.process_camera(0, &frames[0], 5, &q1, &mut result);
    perception.process_camera(1, &frames[1], 6, &q1, &mut result);
    assert!(!result.invalid);
    let mut package = perception.candidate_buffer().unwrap();
    perception.swap_candidates(&mut package);
    let points = ca_control::perception::control_points(&settings.perception, &chain).unwrap();
    let mut per_cycle = PerCycle::new(&settings, &chain, &points);
    per_cycle.accept(&mut package, &result);

    let params = RepulsionParams {
        rho_m: settings.perception.rho_m as f32,
        alpha: settings.perception.alpha as f32,
        v_max_m_s: settings.perception.v_max_m_s as f32,
    };
    let rig = CameraRig::new(&cams, &poses_wc);
    let free = settings.perception.free_space_margin_m;
    let self_margin = settings.perception.self_filter_margin_m;
    let mut kernel = MultiCameraKernel::new(rig, params, free, self_margin, points.len()).unwrap();
    let inputs = [0, 1].map(|k| CameraInput {
        frame: perception.camera_filtered_frame(k),
        clears: true,
    });
    // The same frames with nothing cleared: the clearing must change some answers.
    let uncleared = inputs.map(|i| CameraInput { clears: false, ..i });
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut exact, mut refused, mut in_range, mut cleared) = (0, 0, 0, 0);
    let all = multi_rate_hz >= 1000.0;
    for call in 0..30 {
        let turn = call % points.len();
        let mut q2 = q1;
        for q in &mut q2 {
            *q += rng.gen_range(-0.08..0.08);
        }
        let mut latest = result;
        if !per_cycle.update(10, &q2, &mut latest) {
            refused += 1;
            continue;
        }
        exact += 1;
        chain.forward(&q2, &mut poses);
        let mut centers = vec![Point3::origin(); points.len()];
        points.positions_in_world(&poses, &mut centers);
        let spheres: Vec<WorldSphere> = centers
            .iter()
            .enumerate()
            .map(|(i, c)| WorldSphere {
                center_in_world_m: c.coords.into(),
                radius_m: points.radius_m(i),
            })
            .collect();
        let mut want = vec![MultiPointDistance::default(); spheres.len()];
        let mut without = want.clone();
        kernel.compute(&uncleared, &spheres, &mut without).unwrap();
        kernel.compute(&inputs, &spheres, &mut want).unwrap();
        cleared += want.iter().zip(&without).filter(|(a, b)| a != b).count();
        for (i, want) in want.iter().enumerate() {
            let got = &latest.points[i];
            if !all && i != turn {
                assert_eq!(*got, result.points[i], "point {i} is not in turn {turn}");
                continue;
            }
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
            assert_eq!(
                got.closest_in_world,
                Point3::from(want.closest_point_in_world_m)
            );
            assert_eq!(
                got.repulsive_in_world_m_s,
                Vector3::from(want.repulsive_in_world_m_s)
            );
        }
    }
    assert!(
        exact >= 10 && refused >= 1,
        "{exact} exact, {refused} refused"
    );
    let seen = if all { exact } else { exact / 3 };
    assert!(in_range >= seen, "{in_range} points saw something");
    assert!(
        cleared >= exact,
        "the clearing changed only {cleared} answers"
    );
    assert_eq!(per_cycle.updates(), exact as u64);
}
