//! Robot self-filter (SPEC §3): robot pixels removed, a hand in front of the arm kept.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, CameraIntrinsics, Capsule, DepthFrame, Primitive, SelfFilter, Sphere};
use nalgebra::Point3;

/// Ray-casts primitives in front of a wall at 3 m (first hit wins).
fn render(cam: &Camera, prims: &[Primitive]) -> DepthFrame {
    let k = *cam.intrinsics();
    let mut m = vec![3.0f32; (k.width * k.height) as usize];
    for v in 0..k.height {
        for u in 0..k.width {
            let (xf, yf) = ((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy);
            for p in prims {
                if let Some(z) = p.ray_hit_depth(xf, yf) {
                    let cell = &mut m[(v * k.width + u) as usize];
                    *cell = cell.min(z as f32);
                }
            }
        }
    }
    DepthFrame::from_m_f32(k.width, k.height, &m).unwrap()
}

#[test]
fn robot_pixels_are_removed_and_a_hand_in_front_is_kept() {
    let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let arm = [
        Primitive::Capsule(Capsule {
            a: Point3::new(-0.3, 0.3, 2.0),
            b: Point3::new(0.0, -0.1, 1.9),
            radius_m: 0.07,
        }),
        Primitive::Capsule(Capsule {
            a: Point3::new(0.0, -0.1, 1.9),
            b: Point3::new(0.35, 0.0, 1.8),
            radius_m: 0.06,
        }),
    ];
    // A hand 0.25 m in front of the forearm, overlapping it in the image.
    let hand = Primitive::Sphere(Sphere {
        center: Point3::new(0.2, -0.04, 1.55),
        radius_m: 0.05,
    });
    let mut scene: Vec<Primitive> = arm.to_vec();
    scene.push(hand);
    // The arm as measured: rendered 5 mm bigger than the model (calibration error).
    let measured: Vec<Primitive> = scene
        .iter()
        .enumerate()
        .map(|(i, p)| if i < 2 { p.inflated(0.005) } else { *p })
        .collect();
    let frame = render(&cam, &measured);
    let mut filter = SelfFilter::new(&cam, 0.02).unwrap();
    let mut filtered = DepthFrame::new(640, 480);
    let mut mask = vec![0u8; 640 * 480];
    let n = filter
        .apply(&frame, &arm, &mut filtered, &mut mask)
        .unwrap();
    assert!(n > 1000);
    let k = *cam.intrinsics();
    let (mut arm_px, mut hand_px) = (0, 0);
    for v in 0..480u32 {
        for u in 0..640u32 {
            let i = (v * 640 + u) as usize;
            let (xf, yf) = ((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy);
            let hand_z = hand.ray_hit_depth(xf, yf);
            let arm_z = measured[..2]
                .iter()
                .filter_map(|p| p.ray_hit_depth(xf, yf))
                .fold(f64::INFINITY, f64::min);
            if hand_z.is_some() {
                // The hand is always in front of the arm here: never removed.
                hand_px += 1;
                assert_eq!(mask[i], 0, "hand pixel ({u}, {v}) removed");
                assert_eq!(filtered.depth_m()[i], frame.depth_m()[i]);
            } else if arm_z.is_finite() {
                arm_px += 1;
                assert_eq!(mask[i], 1, "arm pixel ({u}, {v}) kept");
                assert_eq!(filtered.depth_m()[i], 0.0);
            } else if mask[i] == 0 {
                assert_eq!(filtered.depth_m()[i], 3.0);
            }
        }
    }
    assert!(hand_px > 100 && arm_px > 1000);
    // Only a thin border of wall pixels around the silhouette (the margin) is removed.
    assert!(
        n < arm_px + arm_px / 2,
        "{n} removed for {arm_px} arm pixels"
    );
    assert_eq!(n, mask.iter().filter(|&&m| m == 1).count());
}

#[test]
fn size_mismatch_is_an_error() {
    let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let mut filter = SelfFilter::new(&cam, 0.02).unwrap();
    let frame = DepthFrame::new(320, 240);
    let mut filtered = DepthFrame::new(640, 480);
    let mut mask = vec![0u8; 640 * 480];
    assert!(filter.apply(&frame, &[], &mut filtered, &mut mask).is_err());
    assert!(SelfFilter::new(&cam, f64::NAN).is_err());
}
