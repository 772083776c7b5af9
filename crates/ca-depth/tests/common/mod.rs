//! The two-camera test scene shared by `multicam.rs` and `percycle_multi.rs`: the cameras,
//! their poses, a person, and a ray-cast renderer of primitives, walls and floor.
#![allow(dead_code, clippy::unwrap_used)]

use ca_depth::{Camera, CameraIntrinsics, Capsule, DepthFrame, Primitive, Sphere, REMOVED_M};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn camera() -> Camera {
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

/// Camera 0 looks along +x from (0, 0, 1); camera 1 looks along +y from (1.5, −2.5, 1), at
/// the person's side.
pub fn poses() -> [Isometry3<f64>; 2] {
    let eye0 = Point3::new(0.0, 0.0, 1.0);
    let eye1 = Point3::new(1.5, -2.5, 1.0);
    [
        Isometry3::face_towards(&eye0, &(eye0 + Vector3::x()), &-Vector3::z()),
        Isometry3::face_towards(&eye1, &(eye1 + Vector3::y()), &-Vector3::z()),
    ]
}

/// A person at x = 1.5 m (torso capsule, head, an arm reaching towards camera 0).
pub fn person() -> Vec<Primitive> {
    vec![
        Primitive::Capsule(Capsule {
            a: Point3::new(1.5, 0.0, 0.2),
            b: Point3::new(1.5, 0.0, 1.4),
            radius_m: 0.18,
        }),
        Primitive::Sphere(Sphere {
            center: Point3::new(1.5, 0.0, 1.65),
            radius_m: 0.11,
        }),
        Primitive::Capsule(Capsule {
            a: Point3::new(1.45, 0.2, 1.2),
            b: Point3::new(1.1, 0.25, 1.1),
            radius_m: 0.05,
        }),
    ]
}

/// Ray-cast depth of `scene`, a wall at x = 3.2 m, a side wall at y = 1.6 m and the floor
/// z = 0 (beyond 6 m: invalid), then a sprinkle of dropped (0, NaN) and removed (+∞) pixels.
pub fn render_scene(
    cam: &Camera,
    world_from_camera: &Isometry3<f64>,
    seed: u64,
    scene: &[Primitive],
) -> DepthFrame {
    let k = *cam.intrinsics();
    let prims: Vec<Primitive> = scene
        .iter()
        .map(|p| p.transformed(&world_from_camera.inverse()))
        .collect();
    let eye = world_from_camera.translation.vector;
    let planes = [
        (Vector3::x(), 3.2),
        (Vector3::y(), 1.6),
        (Vector3::z(), 0.0),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut frame = DepthFrame::new(k.width, k.height);
    for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
        let (u, v) = ((i as u32 % k.width) as f64, (i as u32 / k.width) as f64);
        let (xf, yf) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
        let ray = world_from_camera.rotation * Vector3::new(xf, yf, 1.0);
        let mut best = f64::INFINITY;
        for (n, c) in planes {
            let t = (c - n.dot(&eye)) / n.dot(&ray);
            if t > 0.0 {
                best = best.min(t);
            }
        }
        for p in &prims {
            if let Some(t) = p.ray_hit_depth(xf, yf) {
                best = best.min(t);
            }
        }
        *d = if best < 6.0 { best as f32 } else { 0.0 };
        match rng.gen_range(0..100) {
            0 => *d = 0.0,
            1 => *d = f32::NAN,
            2 => *d = REMOVED_M,
            _ => {}
        }
    }
    frame
}
