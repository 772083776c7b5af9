//! Distance kernel against a brute-force scalar `f64` reference over the whole image, and
//! analytic cases (SPEC §3).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{
    repulsive_magnitude, Camera, CameraIntrinsics, ControlSphere, DepthError, DepthFrame,
    DistanceKernel, PointDistance, RepulsionParams,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn small_camera() -> Camera {
    Camera::new(CameraIntrinsics {
        width: 128,
        height: 96,
        fx: 115.0,
        fy: 115.0,
        cx: 63.5,
        cy: 47.5,
    })
    .unwrap()
}

/// A camera whose width is no multiple of the kernel's lane blocks or culling segments and
/// whose height is no multiple of its bands of rows (every short-block path runs).
fn odd_camera() -> Camera {
    Camera::new(CameraIntrinsics {
        width: 101,
        height: 77,
        fx: 92.0,
        fy: 91.0,
        cx: 50.3,
        cy: 38.6,
    })
    .unwrap()
}

/// The reference: every pixel of the image, f64, straight from SPEC §3.
struct Reference {
    min_dist: Option<f64>,
    /// Pixels with dist < ρ − 1e-4 (surely in range) and < ρ + 1e-4 (possibly).
    count_sure: u32,
    count_possible: u32,
    dir: [f64; 3],
    sum_norm: f64,
}

fn reference(
    cam: &Camera,
    frame: &DepthFrame,
    s: &ControlSphere,
    p: &RepulsionParams,
) -> Reference {
    let k = cam.intrinsics();
    let c = s.center_in_camera_m.map(f64::from);
    let (r, rho, alpha) = (
        f64::from(s.radius_m),
        f64::from(p.rho_m),
        f64::from(p.alpha),
    );
    let mut out = Reference {
        min_dist: None,
        count_sure: 0,
        count_possible: 0,
        dir: [0.0; 3],
        sum_norm: 0.0,
    };
    let mut sum = [0.0f64; 3];
    for v in 0..k.height {
        for u in 0..k.width {
            let d = f64::from(frame.get(u, v).unwrap());
            if !(d > 0.0 && d.is_finite()) {
                continue;
            }
            let de = d.max(c[2]);
            let o = [
                (f64::from(u) - k.cx) / k.fx * de,
                (f64::from(v) - k.cy) / k.fy * de,
                de,
            ];
            let dv = [o[0] - c[0], o[1] - c[1], o[2] - c[2]];
            let n = (dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]).sqrt();
            let dist = n - r;
            if dist < rho + 1e-4 {
                out.count_possible += 1;
            }
            if dist < rho - 1e-4 {
                out.count_sure += 1;
            }
            if dist < rho {
                out.min_dist = Some(out.min_dist.map_or(dist, |m: f64| m.min(dist)));
                let w = 1.0 / (1.0 + ((dist.max(0.0) * 2.0 / rho - 1.0) * alpha).exp());
                if n > 0.0 {
                    for i in 0..3 {
                        sum[i] -= w * dv[i] / n;
                    }
                }
            }
        }
    }
    let sn = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]).sqrt();
    out.sum_norm = sn;
    if sn > 0.0 {
        out.dir = sum.map(|x| x / sn);
    }
    out
}

/// A frame whose every pixel lies at its ray's closest approach to `c` (planar depth), so
/// the projected ball is in range right up to its edge: a scan, or a culling pass, that
/// stops one pixel short loses pixels in range.
fn frame_hugging(cam: &Camera, c: [f64; 3]) -> DepthFrame {
    let k = cam.intrinsics();
    let mut m = vec![0.0f32; (k.width * k.height) as usize];
    for v in 0..k.height {
        for u in 0..k.width {
            let d = [
                (f64::from(u) - k.cx) / k.fx,
                (f64::from(v) - k.cy) / k.fy,
                1.0,
            ];
            let t = (c[0] * d[0] + c[1] * d[1] + c[2]) / (d[0] * d[0] + d[1] * d[1] + 1.0);
            m[(v * k.width + u) as usize] = t.max(0.01) as f32;
        }
    }
    DepthFrame::from_m_f32(k.width, k.height, &m).unwrap()
}

/// A random scene: a tilted plane, a few blobs, noise, and invalid pixels.
fn random_frame(cam: &Camera, rng: &mut ChaCha8Rng) -> DepthFrame {
    let k = cam.intrinsics();
    let base = rng.gen_range(0.8..3.0f64);
    let (gx, gy) = (rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5));
    let blobs: Vec<(f64, f64, f64, f64)> = (0..3)
        .map(|_| {
            (
                rng.gen_range(0.0..f64::from(k.width)),
                rng.gen_range(0.0..f64::from(k.height)),
                rng.gen_range(5.0..30.0),
                rng.gen_range(-0.6..0.3),
            )
        })
        .collect();
    let mut m = vec![0.0f32; (k.width * k.height) as usize];
    for v in 0..k.height {
        for u in 0..k.width {
            let (x, y) = ((f64::from(u) - k.cx) / k.fx, (f64::from(v) - k.cy) / k.fy);
            let mut d = base * (1.0 + gx * x + gy * y);
            for &(bu, bv, br, dz) in &blobs {
                let q = ((f64::from(u) - bu).powi(2) + (f64::from(v) - bv).powi(2)) / (br * br);
                if q < 1.0 {
                    d += dz * (1.0 - q);
                }
            }
            d += rng.gen_range(-0.005..0.005);
            if rng.gen_bool(0.05) {
                d = 0.0;
            }
            m[(v * k.width + u) as usize] = d as f32;
        }
    }
    DepthFrame::from_m_f32(k.width, k.height, &m).unwrap()
}

fn random_sphere(cam: &Camera, rng: &mut ChaCha8Rng) -> ControlSphere {
    let k = cam.intrinsics();
    // Anywhere in the view, including near the border and slightly outside it.
    let u = rng.gen_range(-10.0..f64::from(k.width) + 10.0);
    let v = rng.gen_range(-10.0..f64::from(k.height) + 10.0);
    let z = rng.gen_range(0.3..3.0);
    let p = cam.back_project(u, v, z);
    ControlSphere {
        center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
        radius_m: rng.gen_range(0.0..0.15),
    }
}

fn norm(a: [f32; 3]) -> f64 {
    a.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt()
}

fn check_against_reference(
    cam: &Camera,
    frame: &DepthFrame,
    s: &ControlSphere,
    p: &RepulsionParams,
    got: &PointDistance,
) {
    let want = reference(cam, frame, s, p);
    assert!(
        (want.count_sure..=want.count_possible).contains(&got.pixels_in_range),
        "count {} not in {}..={}",
        got.pixels_in_range,
        want.count_sure,
        want.count_possible
    );
    match (want.min_dist, got.min_distance_m) {
        (None, None) => assert_eq!(got.repulsive_in_camera_m_s, [0.0; 3]),
        (Some(w), Some(g)) => {
            assert!((w - f64::from(g)).abs() < 2e-4, "min dist {g} vs {w}");
            let mag = norm(got.repulsive_in_camera_m_s);
            let want_mag = paper_magnitude(w, p);
            assert!((mag - want_mag).abs() < 1e-3 * f64::from(p.v_max_m_s) + 1e-6);
            // The direction is only well defined when the weighted sum does not cancel.
            if want.sum_norm > 1e-2 && mag > 1e-6 {
                let g = got.repulsive_in_camera_m_s.map(|x| f64::from(x) / mag);
                let dot: f64 = (0..3).map(|i| g[i] * want.dir[i]).sum();
                assert!(dot > 1.0 - 1e-4, "direction off: dot = {dot}");
            }
        }
        (w, g) => {
            // Only possible for a pixel right on the ρ border.
            assert!(want.count_possible - want.count_sure <= 2, "{w:?} vs {g:?}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn kernel_equals_brute_force_reference_on_random_frames(seed in any::<u64>(), odd: bool) {
        let cam = if odd { odd_camera() } else { small_camera() };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let frame = random_frame(&cam, &mut rng);
        let params = RepulsionParams {
            rho_m: rng.gen_range(0.1..0.6),
            alpha: rng.gen_range(1.0..10.0),
            v_max_m_s: 0.5,
        };
        let spheres: Vec<ControlSphere> = (0..6).map(|_| random_sphere(&cam, &mut rng)).collect();
        let mut kernel = DistanceKernel::new(&cam, params, spheres.len()).unwrap();
        let mut out = vec![PointDistance::default(); spheres.len()];
        kernel.compute(&frame, &spheres, &mut out).unwrap();
        for (s, got) in spheres.iter().zip(&out) {
            check_against_reference(&cam, &frame, s, &params, got);
        }
    }

    /// Every pixel up to the edge of the ball's window counts, also when the kernel was
    /// last run on another frame with another sphere (its culling data is then stale
    /// outside the new sphere's window, and "everything is far" where it was computed).
    #[test]
    fn window_edges_count_and_stale_culling_data_is_never_read(seed in any::<u64>(), odd: bool) {
        let cam = if odd { odd_camera() } else { small_camera() };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let params = RepulsionParams {
            rho_m: rng.gen_range(0.05..0.5),
            ..RepulsionParams::default()
        };
        let s = random_sphere(&cam, &mut rng);
        let frame = frame_hugging(&cam, s.center_in_camera_m.map(f64::from));
        let k = cam.intrinsics();
        let far = DepthFrame::from_m_f32(k.width, k.height, &vec![20.0; (k.width * k.height) as usize]).unwrap();
        let mut kernel = DistanceKernel::new(&cam, params, 1).unwrap();
        let mut out = [PointDistance::default()];
        // First a frame of far pixels with a ball reaching the near limit (all culled).
        let near = sphere_on_pixel(&cam, 5, 5, 0.2, 0.05);
        kernel.compute(&far, &[near], &mut out).unwrap();
        kernel.compute(&frame, &[s], &mut out).unwrap();
        check_against_reference(&cam, &frame, &s, &params, &out[0]);
        let fresh = {
            let mut kernel = DistanceKernel::new(&cam, params, 1).unwrap();
            let mut fresh = [PointDistance::default()];
            kernel.compute(&frame, &[s], &mut fresh).unwrap();
            fresh
        };
        prop_assert_eq!(out, fresh);
    }

    #[test]
    fn kernel_never_returns_nan(seed in any::<u64>()) {
        let cam = small_camera();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut frame = random_frame(&cam, &mut rng);
        let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -1.0, f32::MAX, 1e-30];
        for d in frame.depth_m_mut() {
            if rng.gen_bool(0.3) {
                *d = specials[rng.gen_range(0..specials.len())];
            }
        }
        let params = RepulsionParams::default();
        let spheres: Vec<ControlSphere> = (0..6).map(|_| random_sphere(&cam, &mut rng)).collect();
        let mut kernel = DistanceKernel::new(&cam, params, spheres.len()).unwrap();
        let mut out = vec![PointDistance::default(); spheres.len()];
        kernel.compute(&frame, &spheres, &mut out).unwrap();
        for o in &out {
            prop_assert!(o.min_distance_m.is_none_or(f32::is_finite));
            prop_assert!(o.closest_point_in_camera_m.iter().all(|x| x.is_finite()));
            prop_assert!(o.repulsive_in_camera_m_s.iter().all(|x| x.is_finite()));
        }
    }
}

fn vga() -> Camera {
    Camera::new(CameraIntrinsics::kinect_vga()).unwrap()
}

fn run_one(cam: &Camera, frame: &DepthFrame, s: ControlSphere) -> PointDistance {
    let mut kernel = DistanceKernel::new(cam, RepulsionParams::default(), 1).unwrap();
    let mut out = [PointDistance::default()];
    kernel.compute(frame, &[s], &mut out).unwrap();
    out[0]
}

/// A sphere whose centre lies exactly on the ray of pixel (u, v).
fn sphere_on_pixel(cam: &Camera, u: u32, v: u32, z: f64, r: f32) -> ControlSphere {
    let (xs, ys) = cam.ray_factors();
    let z32 = z as f32;
    ControlSphere {
        center_in_camera_m: [xs[u as usize] * z32, ys[v as usize] * z32, z32],
        radius_m: r,
    }
}

#[test]
fn plane_behind_the_point_gives_the_perpendicular_distance() {
    let cam = vga();
    let frame = DepthFrame::from_m_f32(640, 480, &vec![2.0; 640 * 480]).unwrap();
    let s = sphere_on_pixel(&cam, 400, 300, 1.75, 0.1);
    let got = run_one(&cam, &frame, s);
    assert!((got.min_distance_m.unwrap() - 0.15).abs() < 1e-5);
    let c = got.closest_point_in_camera_m;
    assert!((c[2] - 2.0).abs() < 1e-6);
    // The repulsion of a fronto-parallel plane points along −z, within the asymmetry of the
    // clipped window (none here: the ball of 0.5 m is inside the image).
    let rep = got.repulsive_in_camera_m_s;
    assert!(rep[2] < 0.0 && rep[0].abs() < 1e-3 && rep[1].abs() < 1e-3);
}

#[test]
fn plane_in_front_of_the_point_is_taken_at_the_point_depth() {
    // Everything behind a plane at 1.0 m is hidden: the worst case is an obstacle at the
    // point's own depth on the ray through its centre, i.e. distance −r (full penetration).
    let cam = vga();
    let frame = DepthFrame::from_m_f32(640, 480, &vec![1.0; 640 * 480]).unwrap();
    let s = sphere_on_pixel(&cam, 200, 100, 1.6, 0.08);
    let got = run_one(&cam, &frame, s);
    assert!((got.min_distance_m.unwrap() + 0.08).abs() < 1e-5);
    assert!((got.closest_point_in_camera_m[2] - 1.6).abs() < 1e-6);
    // The kernel's repulsive speed at penetration: the paper's v(d) with d clamped to 0,
    // v_max/(1 + e^−α) (computed here from the formula, not by the library).
    let rep = got.repulsive_in_camera_m_s.map(f64::from);
    let speed = (rep[0] * rep[0] + rep[1] * rep[1] + rep[2] * rep[2]).sqrt();
    let want = paper_magnitude(-0.08, &RepulsionParams::default());
    assert!((want - 0.5 / (1.0 + (-6.0f64).exp())).abs() < 1e-15);
    assert!((speed - want).abs() < 1e-6, "{speed} vs {want}");
}

#[test]
fn occlusion_rule_on_a_single_pixel() {
    let cam = vga();
    let k = *cam.intrinsics();
    let s = ControlSphere {
        center_in_camera_m: [0.1, -0.05, 1.5],
        radius_m: 0.05,
    };
    let (u, v) = (360u32, 210u32);
    for d_o in [1.2f32, 1.7] {
        let mut frame = DepthFrame::new(640, 480);
        frame.depth_m_mut()[(v * 640 + u) as usize] = d_o;
        let got = run_one(&cam, &frame, s);
        let de = f64::from(d_o).max(1.5);
        let o = [
            (f64::from(u) - k.cx) / k.fx * de,
            (f64::from(v) - k.cy) / k.fy * de,
            de,
        ];
        let c = s.center_in_camera_m.map(f64::from);
        let want =
            ((o[0] - c[0]).powi(2) + (o[1] - c[1]).powi(2) + (o[2] - c[2]).powi(2)).sqrt() - 0.05;
        assert!(
            (f64::from(got.min_distance_m.unwrap()) - want).abs() < 1e-5,
            "d_O = {d_o}"
        );
        assert_eq!(got.pixels_in_range, 1);
        // A single pixel: the direction is exactly from the obstacle point to the centre.
        let rep = got.repulsive_in_camera_m_s.map(f64::from);
        let dn = ((c[0] - o[0]).powi(2) + (c[1] - o[1]).powi(2) + (c[2] - o[2]).powi(2)).sqrt();
        for i in 0..3 {
            let unit = rep[i] / norm(got.repulsive_in_camera_m_s);
            assert!((unit - (c[i] - o[i]) / dn).abs() < 1e-5);
        }
    }
}

#[test]
fn magnitude_depends_only_on_the_minimum() {
    let cam = vga();
    let s = sphere_on_pixel(&cam, 320, 240, 1.5, 0.1);
    let mut one = DepthFrame::new(640, 480);
    one.depth_m_mut()[240 * 640 + 320] = 1.75; // 0.15 m from the surface
    let mut many = one.clone();
    // Many more pixels, all farther than the closest one (a plane at 1.85 m around it).
    for v in 200..280 {
        for u in 280..360 {
            if (u, v) != (320, 240) {
                many.depth_m_mut()[v * 640 + u] = 1.85;
            }
        }
    }
    let a = run_one(&cam, &one, s);
    let b = run_one(&cam, &many, s);
    assert!(b.pixels_in_range > 1000 * a.pixels_in_range);
    assert_eq!(a.min_distance_m, b.min_distance_m);
    let (na, nb) = (
        norm(a.repulsive_in_camera_m_s),
        norm(b.repulsive_in_camera_m_s),
    );
    assert!((na - nb).abs() < 1e-6, "{na} vs {nb}");
    // Paper Fig. 1 at d = 0.15 m, ρ = 0.4 m, α = 6, v_max = 0.5 m/s.
    // The pixel is on the centre's ray, 0.25 m farther along it: D = 0.25·(x, y, 1).
    let (xf, yf) = ((320.0 - 314.5) / 575.8, (240.0 - 235.5) / 575.8);
    let d = 0.25 * (1.0f64 + xf * xf + yf * yf).sqrt() - 0.1;
    let want = 0.5 / (1.0 + ((d * 2.0 / 0.4 - 1.0) * 6.0).exp());
    assert!(
        (na - want).abs() < 1e-5,
        "{na} vs {want} at {:?}",
        a.min_distance_m
    );
}

#[test]
fn no_pixel_in_range_gives_none_and_zero() {
    let cam = vga();
    let frame = DepthFrame::from_m_f32(640, 480, &vec![3.5; 640 * 480]).unwrap();
    let got = run_one(&cam, &frame, sphere_on_pixel(&cam, 10, 10, 1.0, 0.1));
    // Nothing in range; the window is seen (no blind pixel).
    assert!(
        got.window_pixels > 10_000 && got.blind_pixels == 0,
        "{got:?}"
    );
    let seen = PointDistance {
        window_pixels: got.window_pixels,
        ..PointDistance::default()
    };
    assert_eq!(got, seen);
}

#[test]
fn whole_arm_query_on_vga_matches_reference() {
    let cam = vga();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let frame = random_frame(&cam, &mut rng);
    let params = RepulsionParams::default();
    // Including a point so close that its ball reaches the near limit (whole image).
    let mut spheres: Vec<ControlSphere> = (0..4).map(|_| random_sphere(&cam, &mut rng)).collect();
    spheres.push(sphere_on_pixel(&cam, 600, 20, 0.3, 0.1));
    let mut kernel = DistanceKernel::new(&cam, params, 8).unwrap();
    let mut out = vec![PointDistance::default(); spheres.len()];
    kernel.compute(&frame, &spheres, &mut out).unwrap();
    for (s, got) in spheres.iter().zip(&out) {
        check_against_reference(&cam, &frame, s, &params, got);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let cam = vga();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let frame = random_frame(&cam, &mut rng);
    let spheres: Vec<ControlSphere> = (0..8).map(|_| random_sphere(&cam, &mut rng)).collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut kernel = DistanceKernel::new(&cam, RepulsionParams::default(), 8).unwrap();
        let mut out = vec![PointDistance::default(); 8];
        pool.install(|| kernel.compute(&frame, &spheres, &mut out))
            .unwrap();
        out
    };
    assert_eq!(run(1), run(3));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let cam = vga();
    let mut kernel = DistanceKernel::new(&cam, RepulsionParams::default(), 2).unwrap();
    let frame = DepthFrame::new(640, 480);
    let mut out = [PointDistance::default(); 3];
    let behind = ControlSphere {
        center_in_camera_m: [0.0, 0.0, -0.5],
        radius_m: 0.1,
    };
    assert!(matches!(
        kernel.compute(&frame, &[behind], &mut out),
        Err(DepthError::PointBehindCamera { index: 0, .. })
    ));
    let nan = ControlSphere {
        center_in_camera_m: [f32::NAN, 0.0, 1.0],
        radius_m: 0.1,
    };
    assert!(matches!(
        kernel.compute(&frame, &[nan], &mut out),
        Err(DepthError::InvalidPoint { .. })
    ));
    let ok = ControlSphere {
        center_in_camera_m: [0.0, 0.0, 1.0],
        radius_m: 0.1,
    };
    assert!(matches!(
        kernel.compute(&frame, &[ok; 3], &mut out),
        Err(DepthError::PointCount { .. })
    ));
    assert!(matches!(
        kernel.compute(&DepthFrame::new(320, 240), &[ok], &mut out),
        Err(DepthError::FrameSize { .. })
    ));
    let bad = RepulsionParams {
        rho_m: 0.0,
        ..RepulsionParams::default()
    };
    assert!(DistanceKernel::new(&cam, bad, 1).is_err());
}

/// The paper's magnitude (Fig. 1), in f64 from its definition, as the oracle:
/// v(d) = v_max / (1 + exp((2·max(d, 0)/ρ − 1)·α)).
fn paper_magnitude(d: f64, p: &RepulsionParams) -> f64 {
    let (rho, alpha, v_max) = (
        f64::from(p.rho_m),
        f64::from(p.alpha),
        f64::from(p.v_max_m_s),
    );
    v_max / (1.0 + ((2.0 * d.max(0.0) / rho - 1.0) * alpha).exp())
}

/// The magnitude function against its definition and its published shape: v_max/2 at half
/// the surveillance distance, v_max/(1 + e^−α) on contact, v_max/(1 + e^α) at ρ.
#[test]
fn magnitude_follows_the_paper_curve() {
    let p = RepulsionParams::default(); // ρ 0.4 m, α 6, v_max 0.5 m/s
    let at = |d: f32| f64::from(repulsive_magnitude(d, &p));
    assert!((at(0.2) - 0.25).abs() < 1e-7);
    assert!((at(0.0) - 0.5 / (1.0 + (-6.0f64).exp())).abs() < 1e-7);
    assert!((at(0.4) - 0.5 / (1.0 + 6.0f64.exp())).abs() < 1e-7);
    for i in 0..=100 {
        let d = -0.1 + f64::from(i) * 0.006;
        assert!(
            (at(d as f32) - paper_magnitude(d, &p)).abs() < 1e-6,
            "d = {d}"
        );
    }
}
