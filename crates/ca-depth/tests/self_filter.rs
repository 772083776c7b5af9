//! Robot self-filter (SPEC §3): robot pixels removed, a hand in front of the arm kept.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{Camera, CameraIntrinsics, Capsule, DepthFrame, Primitive, SelfFilter, Sphere};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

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
                assert_eq!(filtered.depth_m()[i], ca_depth::REMOVED_M);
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

// ---------------------------------------------------------------------------------------
// Exact output: the (optimised) filter against a brute-force scalar reference, and the
// bytes of a deterministic synthetic frame pinned by hash (taken before the performance
// work on `SelfFilter::apply`, commit 8184816).

/// Brute force: every pixel of the image against every inflated primitive, then the label
/// rule of `SelfFilter` (valid and not in front of the inflated surface → robot, zeroed).
fn reference_filter(
    cam: &Camera,
    frame: &DepthFrame,
    prims: &[Primitive],
    margin_m: f64,
) -> (Vec<f32>, Vec<u8>, usize) {
    let k = *cam.intrinsics();
    let inflated: Vec<Primitive> = prims.iter().map(|p| p.inflated(margin_m)).collect();
    let mut filtered = frame.depth_m().to_vec();
    let mut mask = vec![0u8; filtered.len()];
    let mut count = 0;
    for v in 0..k.height {
        for u in 0..k.width {
            let i = (v * k.width + u) as usize;
            let (xf, yf) = ((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy);
            let robot = inflated
                .iter()
                .filter_map(|p| p.ray_hit_depth(xf, yf))
                .fold(f32::INFINITY, |m, z| m.min(z as f32));
            let d = filtered[i];
            if d > 0.0 && d >= robot {
                mask[i] = 1;
                filtered[i] = ca_depth::REMOVED_M;
                count += 1;
            }
        }
    }
    (filtered, mask, count)
}

/// A deterministic cluttered frame: a slanted wall with ripples, invalid stripes, and a box
/// of pixels close to the camera (a hand in front of everything).
fn synthetic_frame(cam: &Camera) -> DepthFrame {
    let k = *cam.intrinsics();
    let mut m = vec![0.0f32; (k.width * k.height) as usize];
    for v in 0..k.height {
        for u in 0..k.width {
            let (uf, vf) = (f64::from(u), f64::from(v));
            let mut d =
                1.4 + 0.0015 * uf + 0.001 * vf + 0.05 * (uf * 0.07).sin() * (vf * 0.05).cos();
            if (u * 7 + v * 3) % 97 == 0 || (200..204).contains(&u) {
                d = 0.0; // dropouts
            }
            if (300..360).contains(&u) && (150..220).contains(&v) {
                d = 0.9; // a hand in front of the arm
            }
            m[(v * k.width + u) as usize] = d as f32;
        }
    }
    DepthFrame::from_m_f32(k.width, k.height, &m).unwrap()
}

/// An arm-like chain of capsules crossing the image (one leaving it on the left), a sphere,
/// a capsule reaching the camera plane (whole-image window) and one behind the camera.
fn synthetic_robot() -> Vec<Primitive> {
    let cap = |a: [f64; 3], b: [f64; 3], r: f64| {
        Primitive::Capsule(Capsule {
            a: Point3::from(a),
            b: Point3::from(b),
            radius_m: r,
        })
    };
    vec![
        cap([-0.9, 0.35, 1.9], [-0.2, 0.3, 1.7], 0.09),
        cap([-0.2, 0.3, 1.7], [0.1, -0.2, 1.5], 0.07),
        cap([0.1, -0.2, 1.5], [0.4, -0.1, 1.3], 0.06),
        cap([0.4, -0.1, 1.3], [0.45, -0.05, 1.25], 0.05),
        Primitive::Sphere(Sphere {
            center: Point3::new(0.3, 0.25, 1.2),
            radius_m: 0.08,
        }),
        cap([0.5, 0.4, 0.03], [0.6, 0.5, 0.4], 0.02),
        cap([0.0, 0.0, -0.5], [0.1, 0.0, -0.2], 0.05),
    ]
}

fn fnv1a(bytes: impl Iterator<Item = u8>) -> u64 {
    bytes.fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn run_filter(
    cam: &Camera,
    frame: &DepthFrame,
    prims: &[Primitive],
    margin_m: f64,
) -> (DepthFrame, Vec<u8>, usize) {
    let k = *cam.intrinsics();
    let mut filter = SelfFilter::new(cam, margin_m).unwrap();
    // Stale outputs and a previous frame's robot must not leak into this one.
    let mut filtered =
        DepthFrame::from_m_f32(k.width, k.height, &vec![7.0; frame.depth_m().len()]).unwrap();
    let mut mask = vec![9u8; frame.depth_m().len()];
    filter
        .apply(frame, &synthetic_robot(), &mut filtered, &mut mask)
        .unwrap();
    let n = filter
        .apply(frame, prims, &mut filtered, &mut mask)
        .unwrap();
    (filtered, mask, n)
}

#[test]
fn synthetic_frame_output_equals_brute_force_and_pinned_hash() {
    let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let frame = synthetic_frame(&cam);
    let robot = synthetic_robot();
    // Without the whole-image capsule (index 5) too: the windowed path alone.
    for (prims, margin, pinned) in [
        (&robot[..], 0.04, 0x5881_6305_ab12_255d_u64),
        (
            &[robot[0], robot[1], robot[2], robot[3], robot[4], robot[6]][..],
            0.02,
            0x91cb_5798_381e_0240,
        ),
    ] {
        let (filtered, mask, n) = run_filter(&cam, &frame, prims, margin);
        let (ref_filtered, ref_mask, ref_n) = reference_filter(&cam, &frame, prims, margin);
        assert_eq!(n, ref_n);
        assert!(mask == ref_mask, "mask differs from brute force");
        let same = filtered
            .depth_m()
            .iter()
            .zip(&ref_filtered)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "filtered frame differs from brute force");
        let hash = fnv1a(
            mask.iter()
                .copied()
                .chain(filtered.depth_m().iter().flat_map(|d| d.to_le_bytes())),
        );
        eprintln!("{n} robot pixels, hash {hash:#018x}");
        assert_eq!(hash, pinned, "{n} robot pixels, hash {hash:#018x}");
    }
}

fn random_primitive(rng: &mut ChaCha8Rng) -> Primitive {
    let point = |rng: &mut ChaCha8Rng| {
        let z: f64 = rng.gen_range(-0.3..3.0);
        Point3::new(
            rng.gen_range(-0.9..0.9) * z.max(0.3),
            rng.gen_range(-0.7..0.7) * z.max(0.3),
            z,
        )
    };
    let a = point(rng);
    let radius_m = rng.gen_range(0.0..0.15);
    match rng.gen_range(0..4) {
        0 => Primitive::Sphere(Sphere {
            center: a,
            radius_m,
        }),
        1 => Primitive::Capsule(Capsule {
            a,
            b: a + Vector3::new(rng.gen_range(-0.05..0.05), 0.0, rng.gen_range(-0.3..0.3)),
            radius_m,
        }),
        _ => Primitive::Capsule(Capsule {
            a,
            b: point(rng),
            radius_m,
        }),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever the robot pose (primitives off the image, crossing the camera plane or
    /// behind it, degenerate capsules), the filter's mask, count and filtered frame are
    /// bit-identical to the brute-force reference over the whole image.
    #[test]
    fn filter_equals_brute_force_for_any_pose(seed in any::<u64>()) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cam = Camera::new(CameraIntrinsics {
            width: 128,
            height: 96,
            fx: 115.0,
            fy: 115.0,
            cx: 63.5,
            cy: 47.5,
        })
        .unwrap();
        let depth: Vec<f32> = (0..128 * 96)
            .map(|_| if rng.gen_bool(0.1) { 0.0 } else { rng.gen_range(0.2..3.5) })
            .collect();
        let frame = DepthFrame::from_m_f32(128, 96, &depth).unwrap();
        let prims: Vec<Primitive> = (0..rng.gen_range(0..9))
            .map(|_| random_primitive(&mut rng))
            .collect();
        let margin = rng.gen_range(0.0..0.06);
        let (filtered, mask, n) = run_filter(&cam, &frame, &prims, margin);
        let (ref_filtered, ref_mask, ref_n) = reference_filter(&cam, &frame, &prims, margin);
        prop_assert_eq!(n, ref_n);
        prop_assert!(mask == ref_mask, "mask differs");
        let same = filtered
            .depth_m()
            .iter()
            .zip(&ref_filtered)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        prop_assert!(same, "filtered frame differs");
    }
}

#[test]
fn output_does_not_depend_on_the_thread_count() {
    let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let frame = synthetic_frame(&cam);
    let robot = synthetic_robot();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run_filter(&cam, &frame, &robot, 0.04))
    };
    let (f1, m1, n1) = run(1);
    let (f3, m3, n3) = run(3);
    assert_eq!(n1, n3);
    assert!(m1 == m3, "mask depends on the thread count");
    assert!(f1 == f3, "filtered frame depends on the thread count");
}

// ---------------------------------------------------------------------------------------
// Issue 17: the margin follows the sensor's noise where it is narrower than the noise bound.

/// The Kinect model of SPEC §6 (the simulator's defaults).
fn kinect_noise() -> ca_depth::DepthNoise {
    ca_depth::DepthNoise {
        sigma_const_m: 0.0012,
        sigma_quad_per_m: 0.0019,
        sigma_offset_m: 0.4,
        disparity_scale_m: 8.0 * 575.8 * 0.075,
    }
}

/// A link at `depth_m` across the image centre, radius 0.07 m.
fn link_at(depth_m: f64) -> Primitive {
    Primitive::Capsule(Capsule {
        a: Point3::new(-0.3, 0.0, depth_m),
        b: Point3::new(0.3, 0.05, depth_m),
        radius_m: 0.07,
    })
}

/// The true link pulled toward the camera by 0–0.12 m in 5 mm steps (pixel by pixel), the
/// wall at 3 m behind it: readings in front of the surface by every amount around the
/// margin and the noise bound.
fn pulled_frame(cam: &Camera, link: &Primitive) -> DepthFrame {
    let mut frame = render(cam, std::slice::from_ref(link));
    for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
        if *d < 2.99 {
            *d -= (i % 25) as f32 * 0.005;
        }
    }
    frame
}

#[test]
fn noise_tolerance_removes_readings_within_the_sensor_bound_and_keeps_those_beyond() {
    let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
    let noise = kinect_noise();
    let margin_m = 0.04;
    // Far link (2.8 m, camera 1 of the two-camera scenes): bound Δz/2 + 6σ_z = 0.0113 +
    // 6·0.0121 = 0.084 m (by hand) > the margin.
    let link = link_at(2.8);
    let frame = pulled_frame(&cam, &link);
    let mut plain = SelfFilter::new(&cam, margin_m).unwrap();
    let mut tolerant = SelfFilter::new(&cam, margin_m).unwrap();
    tolerant.set_noise_tolerance(&noise, 6.0).unwrap();
    let mut out = DepthFrame::new(640, 480);
    let (mut mask_plain, mut mask_tol) = (vec![0u8; 640 * 480], vec![0u8; 640 * 480]);
    let n_plain = plain
        .apply(&frame, &[link], &mut out, &mut mask_plain)
        .unwrap();
    let n_tol = tolerant
        .apply(&frame, &[link], &mut out, &mut mask_tol)
        .unwrap();
    // Oracle, in f64 from a brute-force cast of the inflated link: robot iff the reading
    // is at least r − max(0, bound(r) − margin), r the inflated surface's depth.
    let k = *cam.intrinsics();
    let inflated = link.inflated(margin_m);
    let (mut checked, mut widened) = (0, 0);
    for v in 0..480u32 {
        for u in 0..640u32 {
            let i = (v * 640 + u) as usize;
            let (xf, yf) = ((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy);
            let Some(r) = inflated.ray_hit_depth(xf, yf) else {
                continue;
            };
            let s = f64::from(frame.depth_m()[i]);
            let threshold = r - (noise.bound_m(r, 6.0) - margin_m).max(0.0);
            if (s - threshold).abs() < 1e-4 || (s - r).abs() < 1e-4 {
                continue;
            }
            checked += 1;
            assert_eq!(mask_tol[i] == 1, s >= threshold, "({u}, {v}) s {s} r {r}");
            assert_eq!(mask_plain[i] == 1, s >= r, "({u}, {v}) plain");
            widened += usize::from(s >= threshold && s < r);
        }
    }
    assert!(checked > 5000, "{checked}");
    assert!(
        widened > 500,
        "{widened} pixels removed only with the tolerance"
    );
    assert!(n_tol > n_plain);
    // The pixel at the image centre, 5 mm from the link's axis (inflated surface ≈ 0.04 m
    // in front of the real one, bound there ≈ 0.077 m): a reading 0.02 m in front of the
    // real surface is robot for both filters, 0.06 m robot only with the tolerance, 0.10 m
    // an obstacle for both.
    let c = 240 * 640 + 320;
    let (xf, yf) = ((320.0 - k.cx) / k.fx, (240.0 - k.cy) / k.fy);
    let z_true = link.ray_hit_depth(xf, yf).unwrap();
    for (pull_m, robot_tolerant, robot_plain) in [
        (0.02, true, true),
        (0.06, true, false),
        (0.10, false, false),
    ] {
        let mut f = render(&cam, std::slice::from_ref(&link));
        f.depth_m_mut()[c] = (z_true - pull_m) as f32;
        plain.apply(&f, &[link], &mut out, &mut mask_plain).unwrap();
        tolerant
            .apply(&f, &[link], &mut out, &mut mask_tol)
            .unwrap();
        assert_eq!(
            mask_plain[c] == 1,
            robot_plain,
            "plain, {pull_m} m in front"
        );
        assert_eq!(
            mask_tol[c] == 1,
            robot_tolerant,
            "tolerant, {pull_m} m in front"
        );
    }

    // Near link (1.5 m, camera 0's range): bound 0.0033 + 6·0.0035 = 0.024 m < the margin:
    // the tolerant filter is the plain one, bit for bit.
    let near = link_at(1.5);
    let frame = pulled_frame(&cam, &near);
    let (mut out_plain, mut out_tol) = (DepthFrame::new(640, 480), DepthFrame::new(640, 480));
    let n_plain = plain
        .apply(&frame, &[near], &mut out_plain, &mut mask_plain)
        .unwrap();
    let n_tol = tolerant
        .apply(&frame, &[near], &mut out_tol, &mut mask_tol)
        .unwrap();
    assert!(n_plain > 1000);
    assert_eq!(n_plain, n_tol);
    assert_eq!(mask_plain, mask_tol);
    let bits = |f: &DepthFrame| f.depth_m().iter().map(|d| d.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&out_plain), bits(&out_tol));
    assert!(tolerant.set_noise_tolerance(&noise, -1.0).is_err());
}
