//! Per-cycle distances with several cameras (issues 19 and 17): the evaluation over each
//! camera's candidates at a moved centre equals the multi-camera kernel run at that centre
//! on the same latest frames and clearing flags, bit for bit, for moves within the margin;
//! with the extraction's margin cut it does not; no allocation per cycle.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{
    Camera, CameraInput, CameraRig, ClearingContext, ClearingFrame, ControlSphere, Coverage,
    DepthFrame, MultiCameraKernel, MultiCandidateSet, MultiPointDistance, RepulsionParams,
    WorldSphere,
};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::{camera, person, poses, render_scene};

// Counts per thread: the other tests of this file may run alongside.
#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

const FREE_SPACE_MARGIN_M: f64 = 0.05;
const SELF_FILTER_MARGIN_M: f64 = 0.04;
const MAX_BLOCKS: usize = 20_000;

/// The person of `tests/multicam.rs` ray-cast (see `common::render_scene`).
fn render(cam: &Camera, world_from_camera: &Isometry3<f64>, seed: u64) -> DepthFrame {
    render_scene(cam, world_from_camera, seed, &person())
}

/// Points near, behind (as camera 0 sees it) and inside the person, and random ones around
/// it (all in front of both cameras).
fn spheres() -> Vec<WorldSphere> {
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    let mut out: Vec<WorldSphere> = [
        [1.2, 0.0, 1.0],   // in front of the torso
        [1.9, 0.0, 1.0],   // behind it, hidden from camera 0
        [2.1, 0.1, 0.7],   // farther behind
        [1.5, 0.05, 0.9],  // inside the torso
        [1.5, 0.45, 1.0],  // beside it
        [1.05, 0.25, 1.1], // at the hand
    ]
    .iter()
    .map(|c| WorldSphere {
        center_in_world_m: *c,
        radius_m: 0.08,
    })
    .collect();
    for _ in 0..6 {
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

struct Scene {
    cams: Vec<Camera>,
    poses: [Isometry3<f64>; 2],
    frames: Vec<DepthFrame>,
    capture: Vec<WorldSphere>,
}

fn scene() -> Scene {
    let cams = vec![camera(), camera()];
    let poses = poses();
    let frames = vec![
        render(&cams[0], &poses[0], 1),
        render(&cams[1], &poses[1], 2),
    ];
    Scene {
        cams,
        poses,
        frames,
        capture: spheres(),
    }
}

fn params() -> RepulsionParams {
    RepulsionParams::default()
}

/// Both cameras extracted at the capture spheres (the cut `cut` of the margin kept), then
/// copied into a fresh set (so the copy is what answers).
fn candidates(s: &Scene, clears: &[bool], margin_m: f64, cut: f64) -> MultiCandidateSet {
    let rig = CameraRig::new(&s.cams, &s.poses);
    let n = s.capture.len();
    let mut master = MultiCandidateSet::new(
        rig.clone(),
        params(),
        FREE_SPACE_MARGIN_M,
        SELF_FILTER_MARGIN_M,
        n,
        MAX_BLOCKS,
    )
    .unwrap();
    for (k, frame) in s.frames.iter().enumerate() {
        master
            .extract_with_cut(k, frame, 10 + k as u64, &s.capture, &vec![margin_m; n], cut)
            .unwrap();
    }
    master.set_clears(clears);
    let mut copy = MultiCandidateSet::new(
        rig,
        params(),
        FREE_SPACE_MARGIN_M,
        SELF_FILTER_MARGIN_M,
        n,
        MAX_BLOCKS,
    )
    .unwrap();
    copy.copy_from(&mut master);
    copy
}

/// `w` moved by a random vector of length at most `max_m`, most moves near the bound.
fn moved(rng: &mut ChaCha8Rng, w: &WorldSphere, max_m: f64) -> WorldSphere {
    let dir = loop {
        let d = Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if d.norm() > 1e-3 && d.norm() <= 1.0 {
            break d.normalize();
        }
    };
    let len = max_m * rng.gen_range(0.0f64..1.0).powf(0.2);
    let c = Vector3::from(w.center_in_world_m) + dir * len;
    WorldSphere {
        center_in_world_m: c.into(),
        radius_m: w.radius_m,
    }
}

/// Whether two results are the same bit for bit (the window and blind counts left out: the
/// per-cycle evaluation does not count them).
fn same(a: &MultiPointDistance, b: &MultiPointDistance) -> bool {
    let bits3 = |v: [f64; 3]| v.map(f64::to_bits);
    a.min_distance_m.map(f32::to_bits) == b.min_distance_m.map(f32::to_bits)
        && bits3(a.closest_point_in_world_m) == bits3(b.closest_point_in_world_m)
        && bits3(a.repulsive_in_world_m_s) == bits3(b.repulsive_in_world_m_s)
        && a.pixels_in_range == b.pixels_in_range
        && a.closest_camera == b.closest_camera
}

/// `trials` random poses within `margin_m` (every sphere moved): (answers equal to the
/// kernel's, answers that differ, an example).
fn compare(
    s: &Scene,
    clears: &[bool],
    margin_m: f64,
    cut: f64,
    trials: usize,
) -> (usize, usize, String) {
    let set = candidates(s, clears, margin_m, cut);
    let rig = CameraRig::new(&s.cams, &s.poses);
    let n = s.capture.len();
    let mut kernel =
        MultiCameraKernel::new(rig, params(), FREE_SPACE_MARGIN_M, SELF_FILTER_MARGIN_M, n)
            .unwrap();
    let inputs: Vec<CameraInput> = s
        .frames
        .iter()
        .zip(clears)
        .map(|(frame, &clears)| CameraInput { frame, clears })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut want = vec![MultiPointDistance::default(); n];
    let (mut equal, mut differ, mut example) = (0, 0, String::new());
    for _ in 0..trials {
        let now: Vec<WorldSphere> = s
            .capture
            .iter()
            .map(|w| moved(&mut rng, w, margin_m * 0.999))
            .collect();
        kernel.compute(&inputs, &now, &mut want).unwrap();
        for i in 0..n {
            let mut got = MultiPointDistance::default();
            assert_eq!(
                set.evaluate(&now, i, &mut got),
                Coverage::Exact,
                "{:?}",
                now[i]
            );
            if same(&got, &want[i]) {
                equal += 1;
            } else {
                differ += 1;
                if example.is_empty() {
                    example = format!("point {i}: {got:?} vs kernel {:?}", want[i]);
                }
            }
        }
    }
    (equal, differ, example)
}

/// Random poses within the margin, both cameras clearing: every answer is the
/// multi-camera kernel's at the moved centre, bit for bit.
#[test]
fn per_cycle_two_camera_distances_equal_the_multi_camera_kernel() {
    let s = scene();
    let (equal, differ, example) = compare(&s, &[true, true], 0.08, 1.0, 25);
    assert_eq!(differ, 0, "{example}");
    assert_eq!(equal, 25 * s.capture.len());
}

/// With camera 1 stale (it clears nothing, so camera 0 takes the single-camera path) and
/// with camera 0 stale: the kernel's answers too.
#[test]
fn per_cycle_distances_equal_the_kernel_with_a_stale_camera() {
    let s = scene();
    for clears in [[true, false], [false, true]] {
        let (_, differ, example) = compare(&s, &clears, 0.08, 1.0, 8);
        assert_eq!(differ, 0, "clears {clears:?}: {example}");
    }
}

/// The extraction cut to 40 % of the margin while the evaluation trusts the full margin:
/// pixels the moved points reach are missing and answers differ (the test above with a
/// bound that is too small).
#[test]
fn a_cut_margin_gives_answers_that_differ_from_the_multi_camera_kernel() {
    let s = scene();
    let (_, differ, _) = compare(&s, &[true, true], 0.08, 0.4, 10);
    assert!(
        differ > 10,
        "only {differ} of {} differ",
        10 * s.capture.len()
    );
}

/// The test data exercises the clearing: over the moved poses, camera 0's pixels in front
/// of a point whose O or O′ is in reach include some whose O′ camera 1 clears and some it
/// does not, and the clearing changes some answers.
#[test]
fn the_test_data_has_cleared_and_uncleared_front_pixels() {
    let s = scene();
    let rig = CameraRig::new(&s.cams, &s.poses);
    let frames: Vec<ClearingFrame> = s
        .frames
        .iter()
        .map(|f| ClearingFrame {
            depth_m: f.depth_m(),
            clears: true,
        })
        .collect();
    let ctx = ClearingContext {
        rig: &rig,
        frames: &frames,
        free_space_margin_m: FREE_SPACE_MARGIN_M,
        self_filter_margin_m: SELF_FILTER_MARGIN_M,
    };
    let (rx, ry) = s.cams[0].ray_factors();
    let reach = f64::from(params().rho_m) + 0.08;
    let (mut cleared, mut kept) = (0, 0);
    let camera_from_world = s.poses[0].inverse();
    for w in &s.capture {
        let p = camera_from_world * Point3::from(w.center_in_world_m);
        for (i, &d) in s.frames[0].depth_m().iter().enumerate() {
            let (u, v) = (i % 160, i / 160);
            if !(d > 0.0 && f64::from(d) < p.z) {
                continue;
            }
            let assumed = Point3::new(f64::from(rx[u]) * p.z, f64::from(ry[v]) * p.z, p.z);
            if (assumed - p).norm() > reach {
                continue;
            }
            let a = [assumed.x as f32, assumed.y as f32, assumed.z as f32];
            let sphere = ControlSphere {
                center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                radius_m: w.radius_m as f32,
            };
            if ctx.is_cleared(0, a, &sphere) {
                cleared += 1;
            } else {
                kept += 1;
            }
        }
    }
    assert!(
        cleared > 20 && kept > 20,
        "cleared {cleared}, not cleared {kept}"
    );
    // And the flags matter to the answers.
    let on = candidates(&s, &[true, true], 0.08, 1.0);
    let off = candidates(&s, &[false, false], 0.08, 1.0);
    let changed = (0..s.capture.len())
        .filter(|&i| {
            let (mut a, mut b) = Default::default();
            on.evaluate(&s.capture, i, &mut a);
            off.evaluate(&s.capture, i, &mut b);
            !same(&a, &b)
        })
        .count();
    assert!(changed >= 2, "clearing changed {changed} answers");
}

/// A sphere behind a camera's plane (the kernel's scalar fallback), a move beyond the
/// margin and a changed radius are refused and leave the output as it was.
#[test]
fn uncovered_poses_are_refused() {
    let s = scene();
    let set = candidates(&s, &[true, true], 0.05, 1.0);
    let mut out = MultiPointDistance {
        pixels_in_range: 77,
        ..Default::default()
    };
    let mut now = s.capture.clone();
    now[0].center_in_world_m[0] += 0.06;
    assert_eq!(set.evaluate(&now, 0, &mut out), Coverage::OutsideMargin);
    let mut now = s.capture.clone();
    now[1].radius_m += 0.01;
    assert_eq!(set.evaluate(&now, 1, &mut out), Coverage::OutsideMargin);
    let mut now = s.capture.clone();
    now[2].center_in_world_m = [1.5, -2.7, 1.0]; // behind camera 1
    assert_eq!(set.evaluate(&now, 0, &mut out), Coverage::Invalid);
    assert_eq!(set.evaluate(&s.capture, 99, &mut out), Coverage::Incomplete);
    assert_eq!(out.pixels_in_range, 77);
}

/// Extraction, copy and evaluation allocate nothing (after the buffers are sized).
#[test]
fn per_cycle_two_camera_evaluation_does_not_allocate() {
    let s = scene();
    let rig = CameraRig::new(&s.cams, &s.poses);
    let n = s.capture.len();
    let margins = vec![0.08; n];
    let mut master = MultiCandidateSet::new(
        rig.clone(),
        params(),
        FREE_SPACE_MARGIN_M,
        SELF_FILTER_MARGIN_M,
        n,
        MAX_BLOCKS,
    )
    .unwrap();
    let mut package = master.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let moves: Vec<Vec<WorldSphere>> = (0..20)
        .map(|_| {
            s.capture
                .iter()
                .map(|w| moved(&mut rng, w, 0.079))
                .collect()
        })
        .collect();
    let mut out = MultiPointDistance::default();
    let before = ca_testkit::allocations_this_thread();
    let mut exact = 0;
    for (k, frame) in s.frames.iter().enumerate() {
        master
            .extract(k, frame, k as u64, &s.capture, &margins)
            .unwrap();
        master.set_clears(&[true, true]);
        package.copy_from(&mut master);
        for now in &moves {
            for i in 0..n {
                exact += usize::from(package.evaluate(now, i, &mut out) == Coverage::Exact);
            }
        }
    }
    let allocations = ca_testkit::allocations_this_thread() - before;
    assert_eq!(allocations, 0);
    assert_eq!(exact, 2 * 20 * n);
}

/// Camera 1's frame of a flat wall `depth_m` in front of it.
fn wall(depth_m: f32) -> DepthFrame {
    let mut frame = DepthFrame::new(160, 120);
    frame.depth_m_mut().fill(depth_m);
    frame
}

/// Packages in flight keep the frames they were copied with while the set takes new ones
/// (their frames are shared with the set, not copied, and a buffer a package still holds
/// is never written), each answering as the kernel on its own frames; once the ring of
/// packages has gone round no frame buffer is allocated.
#[test]
fn packages_keep_their_frames_while_the_set_takes_new_ones() {
    let s = scene();
    let rig = CameraRig::new(&s.cams, &s.poses);
    let n = s.capture.len();
    let margins = vec![0.08; n];
    let mut master = MultiCandidateSet::new(
        rig.clone(),
        params(),
        FREE_SPACE_MARGIN_M,
        SELF_FILTER_MARGIN_M,
        n,
        MAX_BLOCKS,
    )
    .unwrap();
    let mut kernel =
        MultiCameraKernel::new(rig, params(), FREE_SPACE_MARGIN_M, SELF_FILTER_MARGIN_M, n)
            .unwrap();
    let mut want = vec![MultiPointDistance::default(); n];
    let mut kernel_on = |frames: &[DepthFrame; 2], want: &mut Vec<MultiPointDistance>| {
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
        kernel.compute(&inputs, &s.capture, want).unwrap();
    };
    // Camera 1 alternates between the scene and walls in front of the person (which hide
    // it and clear none of camera 0's assumed points): different answers.
    let variants = [
        s.frames[1].clone(),
        wall(1.2),
        render(&s.cams[1], &s.poses[1], 7),
        wall(2.0),
    ];
    let mut other = vec![MultiPointDistance::default(); n];
    kernel_on(&[s.frames[0].clone(), variants[0].clone()], &mut want);
    kernel_on(&[s.frames[0].clone(), variants[1].clone()], &mut other);
    assert!(
        (0..n).any(|i| !same(&want[i], &other[i])),
        "the frames do not change the answers"
    );
    let mut ring: Vec<MultiCandidateSet> = (0..3).map(|_| master.clone()).collect();
    let mut held: Vec<Option<[DepthFrame; 2]>> = vec![None; 3];
    let mut latest = [s.frames[0].clone(), variants[0].clone()];
    let mut allocations = 0;
    for t in 0..16usize {
        let k = t % 2;
        let frame = if k == 0 {
            s.frames[0].clone()
        } else {
            variants[t / 2 % variants.len()].clone()
        };
        let before = ca_testkit::allocations_this_thread();
        master
            .extract(k, &frame, t as u64, &s.capture, &margins)
            .unwrap();
        master.set_clears(&[true, true]);
        ring[t % 3].copy_from(&mut master);
        if t >= 8 {
            allocations += ca_testkit::allocations_this_thread() - before;
        }
        latest[k] = frame;
        // (From the second frame on: before, camera 1 has no frame in the package.)
        held[t % 3] = (t >= 1).then(|| latest.clone());
        for (p, frames) in ring.iter().zip(&held) {
            let Some(frames) = frames else { continue };
            kernel_on(frames, &mut want);
            for (i, w) in want.iter().enumerate() {
                let mut got = MultiPointDistance::default();
                assert_eq!(p.evaluate(&s.capture, i, &mut got), Coverage::Exact);
                assert!(
                    same(&got, w),
                    "frame {t}, point {i}: {got:?} vs kernel {w:?}"
                );
            }
        }
    }
    assert_eq!(
        allocations, 0,
        "frame buffers allocated after the ring went round"
    );
}
