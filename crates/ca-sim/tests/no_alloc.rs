//! Per-cycle and per-frame calls do not allocate: a counting global allocator (all threads,
//! so rayon's workers count too) proves it. One test in this binary, so nothing else
//! allocates meanwhile.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, Capsule, DepthFrame, Primitive};
use ca_sim::{
    ground_truth, BallConfig, DepthRenderer, HumanConfig, KinectConfig, KinectNoise, LwrLimits,
    SceneConfig, SimLwr, World,
};
use nalgebra::Point3;

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

#[test]
fn cycle_and_frame_calls_do_not_allocate() {
    let kinect = KinectConfig {
        edge_dropouts: true,
        ..KinectConfig::default()
    };
    let ball = BallConfig {
        enabled: true,
        ..BallConfig::default()
    };
    let mut world = World::new(&SceneConfig::default(), &HumanConfig::default(), &ball).unwrap();
    let camera = Camera::new(kinect.intrinsics()).unwrap();
    let mut renderer = DepthRenderer::new(&camera, &kinect.world_from_camera().unwrap());
    let mut noise = KinectNoise::new(&kinect).unwrap();
    let mut frame = DepthFrame::new(640, 480);
    let limits = LwrLimits {
        position_min_rad: [-2.9; 7],
        position_max_rad: [2.9; 7],
        max_velocity_rad_s: [1.9; 7],
    };
    let mut arm = SimLwr::new(&limits, [0.0; 7], 1).unwrap();
    let tool = Point3::new(-0.6, 0.0, 0.4);
    let robot = [Primitive::Capsule(Capsule {
        a: Point3::new(0.0, 0.0, 0.3),
        b: tool,
        radius_m: 0.07,
    })];
    // Warm-up: rayon's pool starts its threads on first use.
    renderer.render(&world, &robot, &mut frame).unwrap();
    noise.apply(&mut frame, 0).unwrap();

    let before = ca_testkit::allocations_all_threads();
    let mut collisions = 0;
    for k in 1..=3_000_u64 {
        let t_ns = k * 2_000_000; // 2 ms cycles up to 6 s: walk in, reach
        world.step(t_ns, &tool);
        let q = [k as f64 * 1e-5; 7];
        let _ = arm.command(&q, 2_000_000);
        collisions += usize::from(ground_truth(&robot, 0, &world).collision);
        if k % 500 == 0 {
            renderer.render(&world, &robot, &mut frame).unwrap();
            noise.apply(&mut frame, k).unwrap();
        }
    }
    // Going back in time (re-integration) does not allocate either.
    world.step(1_000_000_000, &tool);
    let after = ca_testkit::allocations_all_threads();
    assert_eq!(
        after - before,
        0,
        "allocations in the per-cycle/per-frame calls"
    );
    assert!(collisions < 3_000);
    // The counter does count.
    let probe = std::hint::black_box(vec![0_u8; 16]);
    assert!(ca_testkit::allocations_all_threads() > after);
    drop(probe);
}
