//! Per-cycle distances (issue 19): the candidate set's evaluation at a moved centre equals
//! the full distance kernel run at that centre, bit for bit, for every move within the
//! margin; with the extraction's margin cut (the bound too small) it does not.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use ca_depth::{
    Camera, CameraIntrinsics, CandidateSet, ControlSphere, Coverage, DepthFrame, DistanceKernel,
    PointDistance, RepulsionParams, REMOVED_M,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// Counts per thread: the other tests of this file may run alongside.
#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

/// The committed VGA fixture (a person beside the arm) and its nine control spheres.
fn fixture() -> (Camera, DepthFrame, Vec<ControlSphere>, RepulsionParams) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/depth_frames");
    let frame = DepthFrame::load_png_mm(&dir.join("lab_person_vga.png")).unwrap();
    let text = std::fs::read_to_string(dir.join("lab_person_vga_query.json")).unwrap();
    let q: serde_json::Value = serde_json::from_str(&text).unwrap();
    let intrinsics: CameraIntrinsics = serde_json::from_value(q["camera"].clone()).unwrap();
    let f = |v: &serde_json::Value| v.as_f64().unwrap() as f32;
    let spheres = q["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let c = p["center_in_camera_m"].as_array().unwrap();
            ControlSphere {
                center_in_camera_m: [f(&c[0]), f(&c[1]), f(&c[2])],
                radius_m: f(&p["radius_m"]),
            }
        })
        .collect();
    let params = RepulsionParams {
        rho_m: f(&q["rho_m"]),
        alpha: f(&q["alpha"]),
        v_max_m_s: f(&q["v_max_m_s"]),
    };
    (Camera::new(intrinsics).unwrap(), frame, spheres, params)
}

/// `s` moved by a random vector of length at most `max_m` (uniform in the ball).
fn moved(rng: &mut ChaCha8Rng, s: &ControlSphere, max_m: f64) -> ControlSphere {
    let dir = loop {
        let d: [f64; 3] = [
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n > 1e-3 && n <= 1.0 {
            break d.map(|x| x / n);
        }
    };
    // Most moves near the margin, where a missing pixel would show.
    let len = max_m * rng.gen_range(0.0f64..1.0).powf(0.2);
    let mut c = s.center_in_camera_m;
    for k in 0..3 {
        c[k] = (f64::from(c[k]) + dir[k] * len) as f32;
    }
    ControlSphere {
        center_in_camera_m: c,
        radius_m: s.radius_m,
    }
}

/// Runs `trials` random moves within `margin_m` of every sphere; returns (exact answers that
/// equal the kernel, exact answers that differ, moves beyond the margin refused).
#[allow(clippy::too_many_arguments)]
fn compare(
    camera: &Camera,
    frame: &DepthFrame,
    spheres: &[ControlSphere],
    params: RepulsionParams,
    margin_m: f64,
    cut: f64,
    trials: usize,
    seed: u64,
) -> (usize, usize, Vec<String>) {
    let n = spheres.len();
    let mut set = CandidateSet::new(camera, params, n, 200_000).unwrap();
    set.extract_with_cut(frame, 7, spheres, &vec![margin_m; n], cut)
        .unwrap();
    let mut kernel = DistanceKernel::new(camera, params, n).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut equal, mut differ, mut examples) = (0, 0, Vec::new());
    let mut want = vec![PointDistance::default(); n];
    for _ in 0..trials {
        // Keep the margin a hair inside, so a move is never refused for rounding.
        let now: Vec<ControlSphere> = spheres
            .iter()
            .map(|s| moved(&mut rng, s, margin_m * 0.999))
            .collect();
        kernel.compute(frame, &now, &mut want).unwrap();
        for (i, s) in now.iter().enumerate() {
            let mut got = PointDistance::default();
            assert_eq!(set.evaluate(i, s, &mut got), Coverage::Exact, "{s:?}");
            // The control loop's call: the same without the window counts.
            let mut lean = PointDistance::default();
            assert_eq!(set.evaluate_distance(i, s, &mut lean), Coverage::Exact);
            let counted = PointDistance {
                window_pixels: 0,
                blind_pixels: 0,
                ..got
            };
            assert_eq!(lean, counted, "point {i} at {s:?}");
            if got == want[i] {
                equal += 1;
            } else {
                differ += 1;
                if examples.len() < 3 {
                    examples.push(format!(
                        "point {i} at {s:?}: {got:?} vs kernel {:?}",
                        want[i]
                    ));
                }
            }
        }
    }
    (equal, differ, examples)
}

/// Random poses within the margin on the lab fixture: every answer is the kernel's.
#[test]
fn per_cycle_distances_equal_the_full_kernel_within_the_margin() {
    let (camera, frame, spheres, params) = fixture();
    let (equal, differ, examples) = compare(&camera, &frame, &spheres, params, 0.15, 1.0, 60, 19);
    assert_eq!(differ, 0, "{examples:#?}");
    assert_eq!(equal, 60 * spheres.len());
}

/// The same with the extraction's margin cut to half while the evaluation trusts the full
/// one: pixels the moved points reach are missing, and the answers differ from the kernel's.
/// (This is the test above with a bound that is too small; it must fail there.)
#[test]
fn a_cut_margin_gives_answers_that_differ_from_the_kernel() {
    let (camera, frame, spheres, params) = fixture();
    let (_, differ, _) = compare(&camera, &frame, &spheres, params, 0.15, 0.5, 60, 19);
    assert!(
        differ > 20,
        "only {differ} of {} differ",
        60 * spheres.len()
    );
}

/// Random frames with runs of invalid (0, NaN), removed (+∞) and valid pixels on a camera
/// whose width is no multiple of the lane blocks and height no multiple of the bands.
#[test]
fn per_cycle_distances_equal_the_kernel_on_odd_frames() {
    let camera = Camera::new(CameraIntrinsics {
        width: 101,
        height: 77,
        fx: 92.0,
        fy: 91.0,
        cx: 50.3,
        cy: 38.6,
    })
    .unwrap();
    let params = RepulsionParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for round in 0..12 {
        let mut frame = DepthFrame::new(101, 77);
        let depth = frame.depth_m_mut();
        let mut i = 0;
        while i < depth.len() {
            let run = rng.gen_range(1..60).min(depth.len() - i);
            let value = [0.0, f32::NAN, REMOVED_M, rng.gen_range(0.5..4.0)][rng.gen_range(0..4)];
            depth[i..i + run].fill(value);
            i += run;
        }
        let spheres: Vec<ControlSphere> = (0..4)
            .map(|_| {
                let p = camera.back_project(
                    rng.gen_range(-10.0..111.0),
                    rng.gen_range(-10.0..87.0),
                    rng.gen_range(0.6..3.0),
                );
                ControlSphere {
                    center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                    radius_m: rng.gen_range(0.0..0.15),
                }
            })
            .collect();
        let (_, differ, examples) = compare(&camera, &frame, &spheres, params, 0.1, 1.0, 10, round);
        assert_eq!(differ, 0, "round {round}: {examples:#?}");
    }
}

/// A move beyond the margin, a changed radius and a point that was not extracted are
/// refused, and leave the output untouched.
#[test]
fn moves_beyond_the_margin_are_refused() {
    let (camera, frame, spheres, params) = fixture();
    let mut set = CandidateSet::new(&camera, params, spheres.len(), 200_000).unwrap();
    set.extract(&frame, 1, &spheres, &vec![0.05; spheres.len()])
        .unwrap();
    let mut far = spheres[0];
    far.center_in_camera_m[0] += 0.06;
    let mut out = PointDistance::default();
    assert_eq!(set.evaluate(0, &far, &mut out), Coverage::OutsideMargin);
    let mut fat = spheres[0];
    fat.radius_m += 0.01;
    assert_eq!(set.evaluate(0, &fat, &mut out), Coverage::OutsideMargin);
    assert_eq!(
        set.evaluate(spheres.len(), &spheres[0], &mut out),
        Coverage::Incomplete
    );
    let mut behind = spheres[0];
    behind.center_in_camera_m[2] = f32::NAN;
    assert_eq!(set.evaluate(0, &behind, &mut out), Coverage::Invalid);
    assert_eq!(out, PointDistance::default());
    // Too few blocks: the points that do not fit are incomplete, not wrong.
    let mut small = CandidateSet::new(&camera, params, spheres.len(), 10).unwrap();
    small
        .extract(&frame, 1, &spheres, &vec![0.05; spheres.len()])
        .unwrap();
    let refused = (0..spheres.len())
        .filter(|&i| small.evaluate(i, &spheres[i], &mut out) == Coverage::Incomplete)
        .count();
    assert!(refused > 0);
}

/// A clone (how a driver makes its pool of packages) has the full block capacity: extracting
/// into it allocates nothing.
#[test]
fn a_cloned_set_extracts_without_allocating() {
    let (camera, frame, spheres, params) = fixture();
    let empty = CandidateSet::new(&camera, params, spheres.len(), 100_000).unwrap();
    let mut copy = empty.clone();
    let margins = vec![0.05; spheres.len()];
    let before = ca_testkit::allocations_this_thread();
    copy.extract(&frame, 1, &spheres, &margins).unwrap();
    assert_eq!(ca_testkit::allocations_this_thread() - before, 0);
    assert!(copy.blocks() > 1000, "{}", copy.blocks());
}

/// A set told to keep no window counts (as the control loop's is) answers
/// `evaluate_distance` bit for bit as a set that keeps them, also after a clone, and
/// refuses `evaluate`, whose counts it lacks.
#[test]
fn a_set_without_window_counts_answers_the_same_distances() {
    let (camera, frame, spheres, params) = fixture();
    let n = spheres.len();
    let margins = vec![0.05; n];
    let mut full = CandidateSet::new(&camera, params, n, 200_000).unwrap();
    full.extract(&frame, 3, &spheres, &margins).unwrap();
    let mut lean = CandidateSet::new(&camera, params, n, 200_000).unwrap();
    lean.set_window_counts(false);
    let mut copy = lean.clone();
    lean.extract(&frame, 3, &spheres, &margins).unwrap();
    copy.extract(&frame, 3, &spheres, &margins).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    for _ in 0..20 {
        for (i, s) in spheres.iter().enumerate() {
            let now = moved(&mut rng, s, 0.05 * 0.999);
            let mut want = PointDistance::default();
            assert_eq!(full.evaluate_distance(i, &now, &mut want), Coverage::Exact);
            for set in [&lean, &copy] {
                let mut got = PointDistance::default();
                assert_eq!(set.evaluate_distance(i, &now, &mut got), Coverage::Exact);
                assert_eq!(got, want, "point {i} at {now:?}");
            }
        }
    }
    let mut out = PointDistance::default();
    assert_eq!(full.evaluate(0, &spheres[0], &mut out), Coverage::Exact);
    for set in [&lean, &copy] {
        assert_eq!(set.evaluate(0, &spheres[0], &mut out), Coverage::Incomplete);
    }
}
