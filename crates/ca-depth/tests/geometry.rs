//! Primitives: ray casting and the exact image window, checked by brute force.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, CameraIntrinsics, Capsule, Primitive, Sphere};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn vga() -> Camera {
    Camera::new(CameraIntrinsics::kinect_vga()).unwrap()
}

/// Distance from `p` to the half-line t·d, t ≥ 0 (independent of the window formula).
fn ray_point_distance(d: &Vector3<f64>, p: &Point3<f64>) -> f64 {
    let t = (p.coords.dot(d) / d.norm_squared()).max(0.0);
    (p.coords - d * t).norm()
}

fn pixel_ray(cam: &Camera, u: u32, v: u32) -> Vector3<f64> {
    let k = cam.intrinsics();
    Vector3::new(
        (f64::from(u) - k.cx) / k.fx,
        (f64::from(v) - k.cy) / k.fy,
        1.0,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The window of the ball of radius r + ρ must hold every pixel that can be within ρ of
    /// the sphere surface, whatever the pixel's depth: brute force over the whole image.
    #[test]
    fn window_covers_every_pixel_within_rho(
        u in -60.0..700.0f64, v in -60.0..540.0f64, z in 0.3..4.0f64,
        r in 0.0..0.15f64, rho in 0.05..0.6f64,
    ) {
        let cam = vga();
        let c = cam.back_project(u, v, z);
        let reach = r + rho;
        let ball = Primitive::Sphere(Sphere { center: c, radius_m: reach });
        let win = ball.image_window(&cam, 0.05);
        let mut inside = 0usize;
        for pv in 0..480 {
            for pu in 0..640 {
                let d = ray_point_distance(&pixel_ray(&cam, pu, pv), &c);
                if d - r < rho {
                    inside += 1;
                    let w = win.expect("a pixel is within rho but the window is empty");
                    prop_assert!(w.contains(pu, pv), "pixel ({pu}, {pv}) outside {w:?}");
                }
            }
        }
        // And the window is tight: its area is at most the inside count plus a border of
        // one pixel (or the whole image when the ball reaches the near plane).
        if let Some(w) = win {
            let interior = w.u_min > 0 && w.v_min > 0 && w.u_max < 639 && w.v_max < 479;
            if c.z - reach > 0.05 && interior {
                let slack = 2 * ((w.u_max - w.u_min + 1) + (w.v_max - w.v_min + 1)) as usize + 4;
                prop_assert!(w.area() <= inside * 4 / 3 + slack + 8, "{w:?} vs {inside} pixels");
            }
        }
    }

    /// The first hit of a ray lies on the surface, and no point before it is inside.
    #[test]
    fn ray_hit_is_the_first_surface_point(
        ax in -0.5..0.5f64, ay in -0.4..0.4f64, az in 0.8..3.0f64,
        bx in -0.5..0.5f64, by in -0.4..0.4f64, bz in 0.8..3.0f64,
        r in 0.02..0.2f64, xf in -0.6..0.6f64, yf in -0.45..0.45f64, capsule in any::<bool>(),
    ) {
        let prim = if capsule {
            Primitive::Capsule(Capsule { a: Point3::new(ax, ay, az), b: Point3::new(bx, by, bz), radius_m: r })
        } else {
            Primitive::Sphere(Sphere { center: Point3::new(ax, ay, az), radius_m: r })
        };
        let d = Vector3::new(xf, yf, 1.0);
        // Brute force: march along the ray in 0.5 mm steps of depth.
        let mut first = None;
        let mut t = 0.0;
        while t < 4.0 {
            if prim.distance_to_point(&Point3::from(d * t)) <= 0.0 {
                first = Some(t);
                break;
            }
            t += 5e-4;
        }
        match (prim.ray_hit_depth(xf, yf), first) {
            (Some(hit), Some(march)) => {
                prop_assert!((hit - march).abs() < 1e-3, "{hit} vs {march}");
                prop_assert!(prim.distance_to_point(&Point3::from(d * hit)).abs() < 1e-9);
            }
            (None, None) => {}
            // A grazing ray may be missed by one method only.
            (hit, march) => {
                let closest = (0..8000)
                    .map(|i| prim.distance_to_point(&Point3::from(d * (f64::from(i) * 5e-4))))
                    .fold(f64::INFINITY, f64::min);
                prop_assert!(closest.abs() < 1e-3, "{hit:?} vs {march:?}, closest {closest}");
            }
        }
    }

    /// Every pixel a capsule covers lies in its window.
    #[test]
    fn capsule_window_covers_its_pixels(
        ax in -2.0..2.0f64, ay in -1.5..1.5f64, az in 0.3..3.0f64,
        bx in -2.0..2.0f64, by in -1.5..1.5f64, bz in 0.3..3.0f64, r in 0.02..0.2f64,
    ) {
        let cam = vga();
        let prim = Primitive::Capsule(Capsule {
            a: Point3::new(ax, ay, az), b: Point3::new(bx, by, bz), radius_m: r,
        });
        let win = prim.image_window(&cam, 0.01);
        let k = *cam.intrinsics();
        for pv in (0..480).step_by(3) {
            for pu in (0..640).step_by(3) {
                let (xf, yf) = ((f64::from(pu) - k.cx) / k.fx, (f64::from(pv) - k.cy) / k.fy);
                if prim.ray_hit_depth(xf, yf).is_some() {
                    let w = win.expect("hit pixel but no window");
                    prop_assert!(w.contains(pu, pv));
                }
            }
        }
    }
}

#[test]
fn window_is_whole_image_at_the_camera_plane_and_none_behind() {
    let cam = vga();
    let near = Primitive::Sphere(Sphere {
        center: Point3::new(5.0, 0.0, 0.2),
        radius_m: 0.3,
    });
    let w = near.image_window(&cam, 0.05).unwrap();
    assert_eq!((w.u_min, w.u_max, w.v_min, w.v_max), (0, 639, 0, 479));
    let behind = Primitive::Sphere(Sphere {
        center: Point3::new(0.0, 0.0, -1.0),
        radius_m: 0.3,
    });
    assert_eq!(behind.image_window(&cam, 0.05), None);
    let off = Primitive::Sphere(Sphere {
        center: Point3::new(5.0, 0.0, 1.0),
        radius_m: 0.1,
    });
    assert_eq!(off.image_window(&cam, 0.05), None);
}

#[test]
fn transformed_and_inflated_keep_distances() {
    let cap = Primitive::Capsule(Capsule {
        a: Point3::new(0.0, 0.0, 0.0),
        b: Point3::new(0.0, 0.0, 0.4),
        radius_m: 0.07,
    });
    let iso = Isometry3::from_parts(
        Translation3::new(1.0, -2.0, 0.5),
        UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1),
    );
    let p = Point3::new(0.3, 0.1, 0.2);
    let moved = cap.transformed(&iso);
    assert!((moved.distance_to_point(&(iso * p)) - cap.distance_to_point(&p)).abs() < 1e-12);
    // Side of the capsule: 0.3 m from the axis → 0.23 m from the surface; 0.18 m inflated.
    let side = Point3::new(0.3, 0.0, 0.2);
    assert!((cap.distance_to_point(&side) - 0.23).abs() < 1e-12);
    assert!((cap.inflated(0.05).distance_to_point(&side) - 0.18).abs() < 1e-12);
    // Beyond the end cap: distance to the end sphere.
    assert!((cap.distance_to_point(&Point3::new(0.0, 0.0, 0.6)) - 0.13).abs() < 1e-12);
}

#[test]
fn projection_round_trip() {
    let cam = vga();
    let p = Point3::new(0.31, -0.12, 1.7);
    let (u, v, z) = cam.project(&p).unwrap();
    assert!((cam.back_project(u, v, z) - p).norm() < 1e-12);
    assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    assert!(Camera::new(CameraIntrinsics {
        fx: -1.0,
        ..CameraIntrinsics::kinect_vga()
    })
    .is_err());
}
