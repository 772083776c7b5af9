//! The multi-camera kernel (issue 17's clearing rule, with its amendment for assumed points
//! inside the robot) against a float64 brute-force reference of the rule, on ray-cast frames
//! of a person (and an arm link, self-filtered) seen by two cameras; with one camera (or the
//! other camera stale) it is the single-camera kernel.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{
    repulsive_magnitude, Camera, CameraInput, CameraRig, Capsule, ClearingContext, ClearingFrame,
    ControlSphere, DepthFrame, DistanceKernel, MultiCameraKernel, MultiPointDistance,
    PointDistance, Primitive, RepulsionParams, SelfFilter, WorldSphere,
};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::{camera, person, poses, render_scene};

const MARGIN_M: f64 = 0.05;
/// The self-filter's inflation of the robot, metres (the lab's default).
const SELF_FILTER_MARGIN_M: f64 = 0.04;

/// An upright arm link (capsule, radius 0.07 m) through (1.9, 0, 1) m, behind the torso as
/// camera 0 sees it, in plain view of camera 1.
fn link() -> Vec<Primitive> {
    vec![Primitive::Capsule(Capsule {
        a: Point3::new(1.9, 0.0, 0.55),
        b: Point3::new(1.9, 0.0, 1.3),
        radius_m: 0.07,
    })]
}

/// Ray-cast depth of the person, a wall at x = 3.2 m, a side wall at y = 1.6 m and the floor
/// z = 0 (beyond 6 m: invalid), then a sprinkle of dropped (0, NaN) and removed (+∞) pixels.
fn render(cam: &Camera, world_from_camera: &Isometry3<f64>, seed: u64) -> DepthFrame {
    render_scene(cam, world_from_camera, seed, &person())
}

/// [`render`] of the person and [`link`], then `SelfFilter` of the link at the lab's margin
/// (the link's pixels removed where the camera sees it, kept where the person is in front).
fn render_with_link(cam: &Camera, world_from_camera: &Isometry3<f64>, seed: u64) -> DepthFrame {
    let mut scene = person();
    scene.extend(link());
    let raw = render_scene(cam, world_from_camera, seed, &scene);
    let robot: Vec<Primitive> = link()
        .iter()
        .map(|p| p.transformed(&world_from_camera.inverse()))
        .collect();
    let mut filter = SelfFilter::new(cam, SELF_FILTER_MARGIN_M).unwrap();
    let mut filtered = DepthFrame::new(cam.width(), cam.height());
    let mut mask = vec![0u8; (cam.width() * cam.height()) as usize];
    filter
        .apply(&raw, &robot, &mut filtered, &mut mask)
        .unwrap();
    filtered
}

/// The rule straight from issue 17 and its amendment, f64, every pixel of every camera.
fn reference(
    cams: &[Camera],
    poses: &[Isometry3<f64>],
    frames: &[DepthFrame],
    clears: &[bool],
    s: &WorldSphere,
    params: &RepulsionParams,
) -> (Option<f64>, Vector3<f64>, u32) {
    let rule = Rule {
        clears,
        self_filter_margin_m: Some(SELF_FILTER_MARGIN_M),
    };
    reference_of(cams, poses, frames, &rule, s, params)
}

/// Which cameras may clear, and the amendment's margin (`None`: the rule without it).
struct Rule<'a> {
    clears: &'a [bool],
    self_filter_margin_m: Option<f64>,
}

fn reference_of(
    cams: &[Camera],
    poses: &[Isometry3<f64>],
    frames: &[DepthFrame],
    rule: &Rule<'_>,
    s: &WorldSphere,
    params: &RepulsionParams,
) -> (Option<f64>, Vector3<f64>, u32) {
    let clears = rule.clears;
    let (rho, r) = (f64::from(params.rho_m), s.radius_m);
    let centre = Point3::from(s.center_in_world_m);
    let mut best: Option<f64> = None;
    let mut sum = Vector3::zeros();
    let mut count = 0;
    for (k, cam) in cams.iter().enumerate() {
        let ki = *cam.intrinsics();
        let p = poses[k].inverse() * centre;
        if p.z <= 0.0 {
            continue;
        }
        for (i, &d) in frames[k].depth_m().iter().enumerate() {
            let d = f64::from(d);
            if !(d.is_finite() && d > 0.0) {
                continue;
            }
            let (u, v) = ((i as u32 % ki.width) as f64, (i as u32 / ki.width) as f64);
            let ray = Vector3::new((u - ki.cx) / ki.fx, (v - ki.cy) / ki.fy, 1.0);
            let o = Point3::from(ray * d);
            let point = if d >= p.z {
                o
            } else {
                let assumed = Point3::from(ray * p.z);
                let world = poses[k] * assumed;
                // The amendment: inside P's sphere inflated by the self-filter margin, a
                // pixel the other camera's self-filter removed clears O′ too.
                let own = rule
                    .self_filter_margin_m
                    .is_some_and(|m| (world - centre).norm() < r + m);
                let seen_free = (0..cams.len()).any(|j| {
                    j != k && clears[j] && free_in(&cams[j], &poses[j], &frames[j], &world, own)
                });
                if seen_free {
                    o
                } else {
                    assumed
                }
            };
            let dv = poses[k].rotation * (point - p);
            let dist = dv.norm() - r;
            if dist >= rho {
                continue;
            }
            count += 1;
            best = Some(best.map_or(dist, |b: f64| b.min(dist)));
            let mag = f64::from(repulsive_magnitude(dist as f32, params));
            sum -= dv / dv.norm() * mag;
        }
    }
    let rep = best.map_or(Vector3::zeros(), |b| {
        sum.normalize() * f64::from(repulsive_magnitude(b as f32, params))
    });
    (best, rep, count)
}

/// Whether `frame`'s pixel at `world` is free beyond the margin, or (`own`: `world` is inside
/// the control point's inflated sphere) removed by the self-filter.
fn free_in(
    cam: &Camera,
    pose: &Isometry3<f64>,
    frame: &DepthFrame,
    world: &Point3<f64>,
    own: bool,
) -> bool {
    let q = pose.inverse() * world;
    let Some((u, v, z)) = cam.project(&q) else {
        return false;
    };
    let (u, v) = (u.round(), v.round());
    if u < 0.0 || v < 0.0 || u >= f64::from(cam.width()) || v >= f64::from(cam.height()) {
        return false;
    }
    let d = f64::from(frame.get(u as u32, v as u32).unwrap());
    (d.is_finite() && d > z + MARGIN_M) || (own && d == f64::INFINITY)
}

/// Points near, behind (as camera 0 sees it) and inside the person, and random ones around it.
fn spheres() -> Vec<WorldSphere> {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut out: Vec<WorldSphere> = [
        [1.2, 0.0, 1.0], // in front of the torso
        [1.9, 0.0, 1.0], // behind it, hidden from camera 0
        [2.1, 0.1, 0.7], // farther behind
        // Off x = 1.5, camera 1's plane: there O′ (camera 0 depth x) projects onto camera
        // 1's column cx exactly, a rounding tie that f32 and f64 break differently.
        [1.52, 0.05, 0.9], // inside the torso
        [1.52, 0.45, 1.0], // beside it
        [1.05, 0.25, 1.1], // at the hand
        [1.5, -2.7, 1.0],  // behind camera 1: its pass takes the scalar fallback
    ]
    .iter()
    .map(|c| WorldSphere {
        center_in_world_m: *c,
        radius_m: 0.08,
    })
    .collect();
    for _ in 0..10 {
        out.push(WorldSphere {
            center_in_world_m: [
                rng.gen_range(0.9..2.4),
                rng.gen_range(-0.5..0.5),
                rng.gen_range(0.3..1.6),
            ],
            radius_m: rng.gen_range(0.0..0.12),
        });
    }
    out
}

fn rig_frames() -> (Vec<Camera>, [Isometry3<f64>; 2], Vec<DepthFrame>) {
    let cams = vec![camera(), camera()];
    let poses = poses();
    let frames = vec![
        render(&cams[0], &poses[0], 1),
        render(&cams[1], &poses[1], 2),
    ];
    (cams, poses, frames)
}

/// [`rig_frames`] with the arm link in the scene, self-filtered in both cameras.
fn rig_frames_with_link() -> (Vec<Camera>, [Isometry3<f64>; 2], Vec<DepthFrame>) {
    let cams = vec![camera(), camera()];
    let poses = poses();
    let frames = vec![
        render_with_link(&cams[0], &poses[0], 1),
        render_with_link(&cams[1], &poses[1], 2),
    ];
    (cams, poses, frames)
}

fn multi(
    cams: &[Camera],
    poses: &[Isometry3<f64>],
    frames: &[DepthFrame],
    clears: &[bool],
    spheres: &[WorldSphere],
) -> Vec<MultiPointDistance> {
    let rig = CameraRig::new(cams, poses);
    let params = RepulsionParams::default();
    let mut kernel =
        MultiCameraKernel::new(rig, params, MARGIN_M, SELF_FILTER_MARGIN_M, 32).unwrap();
    let inputs: Vec<CameraInput> = frames
        .iter()
        .zip(clears)
        .map(|(frame, &clears)| CameraInput { frame, clears })
        .collect();
    let mut out = vec![MultiPointDistance::default(); spheres.len()];
    kernel.compute(&inputs, spheres, &mut out).unwrap();
    out
}

fn assert_matches(got: &MultiPointDistance, want: &(Option<f64>, Vector3<f64>, u32), what: &str) {
    let (want_d, want_rep, want_n) = want;
    assert_eq!(got.min_distance_m.is_some(), want_d.is_some(), "{what}");
    if let (Some(g), Some(w)) = (got.min_distance_m, want_d) {
        assert!((f64::from(g) - w).abs() < 2e-3, "{what}: {g} vs {w}");
    }
    // f32 against f64 may flip the odd pixel on the border of ρ or of a clearing test.
    let slack = (f64::from(*want_n) * 0.01).max(3.0);
    assert!(
        (f64::from(got.pixels_in_range) - f64::from(*want_n)).abs() <= slack,
        "{what}: {} pixels vs {want_n}",
        got.pixels_in_range
    );
    let rep = Vector3::from(got.repulsive_in_world_m_s);
    assert!(
        (rep - want_rep).norm() < 5e-3,
        "{what}: {rep:?} vs {want_rep:?}"
    );
}

#[test]
fn two_cameras_match_a_float64_reference_of_the_clearing_rule() {
    let (cams, poses, frames) = rig_frames();
    let spheres = spheres();
    let got = multi(&cams, &poses, &frames, &[true, true], &spheres);
    let params = RepulsionParams::default();
    let mut cleared_something = 0;
    for (i, (s, g)) in spheres.iter().zip(&got).enumerate() {
        let want = reference(&cams, &poses, &frames, &[true, true], s, &params);
        assert_matches(g, &want, &format!("sphere {i} {s:?}"));
        let occluded = reference(&cams, &poses, &frames, &[false, false], s, &params);
        if want.0.zip(occluded.0).is_some_and(|(a, b)| a > b + 0.05) {
            cleared_something += 1;
        }
    }
    // The point hidden behind the torso: camera 1 clears the torso's shadow, the perceived
    // distance grows from the one-camera worst case (negative) towards the true one.
    let hidden = reference(&cams, &poses, &frames, &[true, true], &spheres[1], &params);
    let shadow = reference(
        &cams[..1],
        &poses[..1],
        &frames[..1],
        &[true],
        &spheres[1],
        &params,
    );
    let true_m = 1.9 - 1.5 - 0.18 - 0.08;
    assert!(shadow.0.unwrap() < 0.0, "one camera: {shadow:?}");
    // Not all of it: the shadow's O′ that fall on camera 1's dropped pixels stay.
    let (h, sh) = (hidden.0.unwrap(), shadow.0.unwrap());
    assert!(
        h > sh + 0.1 && h > 0.05 && h < true_m + 0.05,
        "{h} vs {sh}, true {true_m}"
    );
    assert!(cleared_something >= 2, "{cleared_something}");
}

#[test]
fn a_stale_camera_clears_nothing() {
    let (cams, poses, frames) = rig_frames();
    let spheres = spheres();
    let params = RepulsionParams::default();
    for clears in [[true, false], [false, true], [false, false]] {
        let got = multi(&cams, &poses, &frames, &clears, &spheres);
        for (i, (s, g)) in spheres.iter().zip(&got).enumerate() {
            let want = reference(&cams, &poses, &frames, &clears, s, &params);
            assert_matches(g, &want, &format!("{clears:?} sphere {i}"));
        }
    }
}

/// The amendment: the link point hidden behind the torso from camera 0 (spheres()[1], on
/// the link's axis), whose centre camera 1 sees as robot (removed by its self-filter). The
/// kernel equals the reference with the amendment on every sphere, and for that point the
/// amendment is what makes the difference: without it the reference reads about −r (the
/// pixel whose ray passes through the centre has O′ = P, which nothing clears), with it
/// the perceived distance is positive.
#[test]
fn an_assumed_point_inside_the_arm_is_cleared_by_a_camera_that_sees_the_arm() {
    let (cams, poses, frames) = rig_frames_with_link();
    let spheres = spheres();
    let got = multi(&cams, &poses, &frames, &[true, true], &spheres);
    let params = RepulsionParams::default();
    for (i, (s, g)) in spheres.iter().zip(&got).enumerate() {
        let want = reference(&cams, &poses, &frames, &[true, true], s, &params);
        assert_matches(g, &want, &format!("sphere {i} {s:?}"));
    }
    let hidden = &spheres[1];
    assert_eq!(hidden.center_in_world_m, [1.9, 0.0, 1.0]);
    let without = Rule {
        clears: &[true, true],
        self_filter_margin_m: None,
    };
    let unamended = reference_of(&cams, &poses, &frames, &without, hidden, &params);
    let amended = reference(&cams, &poses, &frames, &[true, true], hidden, &params);
    let (before, after) = (unamended.0.unwrap(), amended.0.unwrap());
    let r = hidden.radius_m;
    // −r to within the pixel grid: the nearest ray misses P by up to half a pixel's
    // diagonal at d_P (1.9 m / 140 px · √2/2 = 0.0096 m).
    assert!(
        (before + r).abs() < 0.015,
        "without the amendment: {before}"
    );
    // Within r + margin of P every O′ on camera 1's removed pixels is cleared; the link's
    // pixels beyond that still give O′ on the link, at least the margin from the surface.
    assert!(after > 0.02 && after < 0.3, "with the amendment: {after}");
    let kernel = f64::from(got[1].min_distance_m.unwrap());
    assert!(
        kernel > before + 0.05,
        "kernel {kernel} vs unamended {before}"
    );
}

/// One camera: the single-camera kernel's distances, counts and closest points bit for bit,
/// on the frames without and with the self-filtered link.
#[test]
fn one_camera_is_the_single_camera_kernel() {
    let (cams, poses, frames) = rig_frames();
    assert_one_camera_is_the_single_camera_kernel(&cams, &poses, &frames);
    let (cams, poses, frames) = rig_frames_with_link();
    assert_one_camera_is_the_single_camera_kernel(&cams, &poses, &frames);
}

fn assert_one_camera_is_the_single_camera_kernel(
    cams: &[Camera],
    poses: &[Isometry3<f64>],
    frames: &[DepthFrame],
) {
    let spheres = spheres();
    let got = multi(&cams[..1], &poses[..1], &frames[..1], &[true], &spheres);
    let mut kernel = DistanceKernel::new(&cams[0], RepulsionParams::default(), 32).unwrap();
    let camera_from_world = poses[0].inverse();
    let in_camera: Vec<ControlSphere> = spheres
        .iter()
        .map(|s| {
            let p = camera_from_world * Point3::from(s.center_in_world_m);
            ControlSphere {
                center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                radius_m: s.radius_m as f32,
            }
        })
        .collect();
    let mut want = vec![PointDistance::default(); spheres.len()];
    kernel.compute(&frames[0], &in_camera, &mut want).unwrap();
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(
            g.min_distance_m.map(f32::to_bits),
            w.min_distance_m.map(f32::to_bits)
        );
        assert_eq!(g.pixels_in_range, w.pixels_in_range);
        assert_eq!(g.window_pixels, w.window_pixels);
        assert_eq!(g.blind_pixels, w.blind_pixels);
        let closest = poses[0] * Point3::from(w.closest_point_in_camera_m.map(f64::from));
        if w.min_distance_m.is_some() {
            assert_eq!(g.closest_point_in_world_m, <[f64; 3]>::from(closest.coords));
        }
        let rep = poses[0].rotation * Vector3::from(w.repulsive_in_camera_m_s.map(f64::from));
        assert!((Vector3::from(g.repulsive_in_world_m_s) - rep).norm() < 1e-6);
    }
}

/// The per-pixel step a caller applies to any subset of pixels: `contribution` of every
/// valid pixel of camera 0 for the point hidden behind the torso against the rule in f64.
#[test]
fn the_per_pixel_contribution_is_the_rule() {
    let (cams, poses, frames) = rig_frames();
    let rig = CameraRig::new(&cams, &poses);
    let views: Vec<ClearingFrame> = frames
        .iter()
        .map(|f| ClearingFrame {
            depth_m: f.depth_m(),
            clears: true,
        })
        .collect();
    let ctx = ClearingContext {
        rig: &rig,
        frames: &views,
        free_space_margin_m: MARGIN_M,
        self_filter_margin_m: SELF_FILTER_MARGIN_M,
    };
    let p = poses[0].inverse() * Point3::new(1.9, 0.0, 1.0);
    let sphere = ControlSphere {
        center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
        radius_m: 0.08,
    };
    let k = *cams[0].intrinsics();
    let (mut cleared, mut mismatches, mut valid) = (0, 0, 0);
    for (i, &d) in frames[0].depth_m().iter().enumerate() {
        if !(d.is_finite() && d > 0.0) {
            continue;
        }
        valid += 1;
        let (u, v) = (i % k.width as usize, i / k.width as usize);
        let got = ctx.contribution(0, (u, v), d, &sphere);
        let ray = Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
        let o = Point3::from(ray * f64::from(d));
        let want = if f64::from(d) >= p.z {
            o
        } else {
            let assumed = Point3::from(ray * p.z);
            let world = poses[0] * assumed;
            let own = (world - Point3::new(1.9, 0.0, 1.0)).norm() < 0.08 + SELF_FILTER_MARGIN_M;
            if free_in(&cams[1], &poses[1], &frames[1], &world, own) {
                cleared += 1;
                o
            } else {
                assumed
            }
        };
        let got = Point3::new(f64::from(got[0]), f64::from(got[1]), f64::from(got[2]));
        if (got - want).norm() > 1e-4 {
            mismatches += 1;
        }
    }
    assert!(cleared > 100, "{cleared} cleared");
    assert!(mismatches * 1000 <= valid, "{mismatches} of {valid} differ");
}

/// The two-camera result is the same, bit for bit, on pools of 1, 2 and 3 threads (the front
/// pass is split into bands of rows run in parallel and merged in band order).
#[test]
fn two_cameras_do_not_depend_on_the_thread_count() {
    let (cams, poses, frames) = rig_frames();
    let spheres = spheres();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| multi(&cams, &poses, &frames, &[true, true], &spheres))
    };
    let one = on(1);
    assert!(one.iter().filter(|d| d.pixels_in_range > 0).count() >= 4);
    for threads in [2, 3] {
        assert_eq!(on(threads), one, "{threads} threads");
    }
}
