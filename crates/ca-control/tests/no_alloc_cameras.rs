//! Perception with two cameras (issue 17) allocates nothing per frame once built: the
//! self-filter of each camera, the multi-camera kernel with clearing, the join, the
//! per-cycle candidates of every camera (issue 19) swapped to the control loop's stage and
//! evaluated there every cycle. A counting
//! global allocator over all threads proves it. One test per file, so no other test
//! allocates while it counts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_control::per_cycle::PerCycle;
use ca_control::{Perception, PerceptionResult, Settings};
use ca_depth::{Camera, CameraIntrinsics, DepthFrame};
use ca_kin::{Chain, LinkPoses};
use nalgebra::{Isometry3, Point3, Vector3};

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

#[test]
fn two_camera_perception_does_not_allocate_per_frame() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = Chain::from_urdf_path(urdf.as_ref()).unwrap();
    let q0 = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
    let mut poses = LinkPoses::new(&chain);
    chain.forward(&q0, &mut poses);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    // Two cameras 1 m from the tool, in front of it and beside it.
    let camera = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let pose =
        |offset: Vector3<f64>| Isometry3::face_towards(&(tool + offset), &tool, &-Vector3::z());
    let cameras = [
        (camera.clone(), pose(Vector3::x())),
        (camera, pose(Vector3::y())),
    ];
    // Each sees a slab 0.1 m in front of the tool's depth in its middle columns (in front
    // of the control points: clearing tests run) and a wall 1.6 m behind it elsewhere (out
    // of every point's reach, as walls mostly are: the per-cycle candidates fit their
    // blocks).
    let mut frame = DepthFrame::new(640, 480);
    for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
        *d = if (280..360).contains(&(i % 640)) {
            0.9
        } else {
            2.6
        };
    }
    let settings = Settings::new(q0, 1_000_000, 33_000_000);
    let mut perception =
        Perception::with_cameras(&settings.perception, chain.clone(), &cameras).unwrap();
    assert_eq!(perception.camera_count(), 2);
    // Both cameras' filters following a noise model wide enough to widen them (issue 17).
    let noise = ca_depth::DepthNoise {
        sigma_const_m: 0.01,
        sigma_quad_per_m: 0.0019,
        sigma_offset_m: 0.4,
        disparity_scale_m: 345.5,
    };
    for k in 0..2 {
        perception
            .set_depth_noise(k, &noise, &settings.perception)
            .unwrap();
    }
    perception.enable_per_cycle(0.05).unwrap();
    let mut package = perception.candidate_buffer().unwrap();
    let points = ca_control::perception::control_points(&settings.perception, &chain).unwrap();
    let mut per_cycle = PerCycle::new(&settings, &chain, &points);
    // The measured pose a little off the capture pose, so every cycle evaluates.
    let mut q1 = q0;
    q1[3] += 0.01;
    let mut result = PerceptionResult::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let during = pool.install(|| {
        let mut frame_and_cycles = |k: u64| {
            let t = (k + 1) * 16_000_000;
            perception.process_camera((k % 2) as usize, &frame, t, &q0, &mut result);
            perception.swap_candidates(&mut package);
            per_cycle.accept(&mut package, &result);
            for c in 0..4 {
                let mut latest = result;
                let q = if c % 2 == 0 { q1 } else { q0 };
                per_cycle.update(t + c, &q, &mut latest);
            }
        };
        for k in 0..4u64 {
            frame_and_cycles(k);
        }
        let before = ca_testkit::allocations_all_threads();
        for k in 4..104u64 {
            frame_and_cycles(k);
        }
        ca_testkit::allocations_all_threads() - before
    });
    assert!(!result.invalid, "{result:?}");
    assert!(result.min_distance_m().is_some(), "nothing in range");
    assert_eq!(during, 0, "{during} allocations in 100 frames");
    assert!(
        per_cycle.updates() >= 400,
        "{} per-cycle updates",
        per_cycle.updates()
    );
}
