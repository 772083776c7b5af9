//! The multi-camera kernel (issue 17) allocates nothing per call once built, with clearing
//! on (the vectorised pass behind P plus the front pass) and with a sphere behind one camera
//! (the scalar fallback): a counting global allocator over all threads proves it. One test
//! per file, so no other test allocates while it counts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{
    Camera, CameraInput, CameraIntrinsics, CameraRig, DepthFrame, MultiCameraKernel,
    MultiPointDistance, RepulsionParams, WorldSphere,
};
use nalgebra::{Isometry3, Point3, Vector3};

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

#[test]
fn multi_camera_kernel_does_not_allocate_per_call() {
    let camera = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    // Two cameras facing each other across a slab at x = 1.5 m, seen from both sides.
    let eye0 = Point3::new(0.0, 0.0, 1.0);
    let eye1 = Point3::new(3.0, 0.2, 1.0);
    let poses = [
        Isometry3::face_towards(&eye0, &(eye0 + Vector3::x()), &-Vector3::z()),
        Isometry3::face_towards(&eye1, &(eye1 - Vector3::x()), &-Vector3::z()),
    ];
    let mut frames = [DepthFrame::new(640, 480), DepthFrame::new(640, 480)];
    for (f, d) in frames.iter_mut().zip([1.5f32, 1.4]) {
        for (i, px) in f.depth_m_mut().iter_mut().enumerate() {
            // The slab in the middle columns, a far wall elsewhere.
            let u = i % 640;
            *px = if (220..420).contains(&u) { d } else { 3.5 };
        }
    }
    let rig = CameraRig::new(&[camera.clone(), camera], &poses);
    let mut kernel =
        MultiCameraKernel::new(rig, RepulsionParams::default(), 0.05, 0.04, 16).unwrap();
    let mut spheres: Vec<WorldSphere> = (0..9)
        .map(|k| WorldSphere {
            center_in_world_m: [1.75, -0.3 + 0.07 * k as f64, 1.0],
            radius_m: 0.08,
        })
        .collect();
    let inputs = [
        CameraInput {
            frame: &frames[0],
            clears: true,
        },
        CameraInput {
            frame: &frames[1],
            clears: true,
        },
    ];
    let mut out = vec![MultiPointDistance::default(); 10];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut run = |spheres: &[WorldSphere]| {
        pool.install(|| {
            for _ in 0..3 {
                kernel.compute(&inputs, spheres, &mut out).unwrap();
            }
            let before = ca_testkit::allocations_all_threads();
            for k in 0..100 {
                kernel
                    .compute_camera(k % 2, &inputs, spheres, &mut out)
                    .unwrap();
            }
            ca_testkit::allocations_all_threads() - before
        })
    };
    let during = run(&spheres);
    assert_eq!(during, 0, "{during} allocations in 100 calls");
    // A sphere behind camera 1 (x > 3 m): its pass takes the scalar fallback.
    spheres.push(WorldSphere {
        center_in_world_m: [3.3, 0.0, 1.0],
        radius_m: 0.05,
    });
    let during = run(&spheres);
    assert_eq!(during, 0, "{during} allocations in 100 fallback calls");
    assert!(
        out.iter().any(|p| p.min_distance_m.is_some()),
        "nothing in range"
    );
}
