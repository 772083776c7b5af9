//! The per-frame calls allocate nothing once built: a counting global allocator over all
//! threads (the kernel runs on rayon's pool) proves it. One test per file, so no other test
//! allocates while it counts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{
    Camera, CameraIntrinsics, Capsule, ControlSphere, DepthFrame, DistanceKernel, PointDistance,
    Primitive, RepulsionParams, SelfFilter,
};
use nalgebra::Point3;

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

#[test]
fn kernel_and_self_filter_do_not_allocate_per_frame() {
    let camera = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let mut frame = DepthFrame::new(640, 480);
    for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
        // A slanted wall with a bump: every sphere has pixels in range.
        let (u, v) = ((i % 640) as f32, (i / 640) as f32);
        *d = 1.6 + 0.001 * u + 0.0005 * v
            - if (300.0..360.0).contains(&u) {
                0.3
            } else {
                0.0
            };
    }
    let spheres: Vec<ControlSphere> = (0..10)
        .map(|k| ControlSphere {
            center_in_camera_m: [-0.3 + 0.06 * k as f32, -0.1, 1.5],
            radius_m: 0.08,
        })
        .collect();
    let robot = vec![
        Primitive::Capsule(Capsule {
            a: Point3::new(-0.3, -0.1, 1.5),
            b: Point3::new(0.3, -0.1, 1.5),
            radius_m: 0.07,
        });
        8
    ];
    let mut kernel = DistanceKernel::new(&camera, RepulsionParams::default(), 16).unwrap();
    let mut filter = SelfFilter::new(&camera, 0.04).unwrap();
    let mut out = vec![PointDistance::default(); spheres.len()];
    let mut filtered = DepthFrame::new(640, 480);
    let mut mask = vec![0u8; 640 * 480];
    // Inside a pool, so the parallel calls push their jobs on the worker's own deque: a
    // call from a thread outside rayon's pool goes through rayon's injector queue, which
    // allocates one block per 63 such calls (rayon's internals, not ours; the daemon runs
    // perception inside its own pool for this reason).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    pool.broadcast(|_| ()); // every worker started: a thread's start-up allocates
    let during = pool.install(|| {
        // Warm-up: the first calls may size scratch memory.
        for _ in 0..3 {
            filter
                .apply(&frame, &robot, &mut filtered, &mut mask)
                .unwrap();
            kernel.compute(&filtered, &spheres, &mut out).unwrap();
        }
        let before = ca_testkit::allocations_all_threads();
        for _ in 0..200 {
            filter
                .apply(&frame, &robot, &mut filtered, &mut mask)
                .unwrap();
            kernel.compute(&filtered, &spheres, &mut out).unwrap();
        }
        ca_testkit::allocations_all_threads() - before
    });
    assert!(
        out.iter().any(|p| p.min_distance_m.is_some()),
        "nothing in range"
    );
    assert_eq!(during, 0, "{during} allocations in 200 frames");
}
