//! Distance kernel bench (SPEC §9): the depth-space kernel against the classical Cartesian
//! route and a memory floor, on the same VGA frame.
//!
//! Frame: the committed `fixtures/depth_frames/lab_person_vga.png` (lab scene, arm left in
//! the image, a person beside the table with a hand ≈ 0.1 m from the end effector; see
//! `crates/ca-depth/examples/make_fixture.rs`) after the robot self-filter, as perception
//! hands it to the kernel: `SelfFilter::apply` (margin 0.04 m, the daemon's default) with the
//! arm's four capsules at the fixture's pose, built exactly as `make_fixture.rs` builds them.
//! Query: `lab_person_vga_query.json`, nine control spheres along the whole arm, ρ = 0.4 m,
//! α = 6.
//!
//! - `distance/depth_space`: `DistanceKernel::compute` for all control points on that frame,
//!   called from a worker of a rayon pool (one per core), as the daemon's perception loop
//!   calls it (the loop runs inside its own pool); a call from a thread outside any pool
//!   would also time the hand-over to the pool's workers and back, each way a thread wake-up.
//! - `distance/cartesian_kdtree`: on the same frame, back-project every valid pixel to a
//!   point cloud, build a kiddo KD-tree (built every frame, as the classical route must), one
//!   nearest-neighbour query per control point. It does less than the kernel (no occlusion
//!   rule, no repulsion sum), so the ratio is conservative.
//! - `distance/memory_floor`: one pass reading and summing every pixel (8 accumulators so the
//!   compiler vectorises it).
//! - `distance/depth_space_unfiltered`: the kernel on the raw fixture, the arm's own pixels
//!   still in it: every control point then sees its own link within ρ (171k pixel–sphere
//!   pairs in range instead of 72k), an input perception never produces (SPEC §9: no
//!   repulsion from the robot's own image). Kept to show the cost of that work.
//! - `distance/self_filter`: the self-filter above, on the raw fixture; in the pool like the
//!   kernel.
//!
//! - `distance/per_cycle`: per-cycle distances (issue 19) on the same frame, one thread:
//!   `CandidateSet::evaluate_distance` for every control point at centres moved 5.2 cm from
//!   capture (the control thread's call each cycle); `per_cycle_with_counts` the same with
//!   the kernel's window and blind counts (`evaluate`); `per_cycle_at_capture` at the
//!   capture-time centres; `per_cycle_extract` the per-frame extraction (perception thread).
//!   Target: per_cycle ≤ 100 µs and ≤ 5× memory_floor.
//!
//! - `frame_set/one_camera`, `frame_set/two_cameras` (issue 17): perception of one frame
//!   per camera (`ca_control::Perception`: self-filter, support filter, kernel, velocity
//!   estimate) on frames the simulated Kinect renders of the lab scene at 6 s (the person's
//!   hand reaching for the tool), the arm at its start pose; camera 0 is the lab's, camera 1
//!   the one of `config/scenarios/touch-two-cameras.toml`. Two cameras run the clearing rule.
//!   Target: two_cameras/one_camera ≤ 2.5.
//! - `frame_set/per_cycle_one_camera`, `frame_set/per_cycle_two_cameras` (issues 19 + 17):
//!   on those frames, the control thread's per-cycle evaluation of every control point at
//!   centres moved 5.2 cm from capture: one camera's `CandidateSet::evaluate_distance`, and
//!   for two cameras `MultiCandidateSet::evaluate` (both cameras' candidates, clearing rule,
//!   both frames fresh), from the packages perception made of the frames;
//!   `per_cycle_two_cameras_turn` one control cycle's share at the default
//!   `perception.multi_camera_distance_rate_hz` (⌈n·rate/1000⌉ points in rotation; the
//!   slowest turn is printed).
//!   `one_camera_side`: camera 1's frame through a one-camera stage (no clearing), so
//!   one_camera + one_camera_side is the floor of two_cameras (two self-filters and kernels)
//!   and the rest is the clearing rule's front pass. `frame_set_1thread/*`: the same on a
//!   one-worker pool (see `bench_frame_set`); the per-cycle entries are in `frame_set` only,
//!   on stages of their own, so neither group's frame sets include the per-cycle candidate
//!   extraction (that is `distance/per_cycle_extract`).
//!
//! Run: `cargo bench --bench distance`; targets: cartesian/depth_space ≥ 20,
//! depth_space/memory_floor ≤ 5 (medians from `target/criterion/distance/*/new/estimates.json`).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::hint::black_box;
use std::path::Path;

use ca_depth::{
    Camera, CameraIntrinsics, CandidateSet, Capsule, ControlSphere, Coverage, DepthFrame,
    DistanceKernel, PointDistance, Primitive, RepulsionParams, SelfFilter, Sphere,
};
use ca_sim::KinectConfig;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

struct Fixture {
    camera: Camera,
    frame: DepthFrame,
    spheres: Vec<ControlSphere>,
    params: RepulsionParams,
}

fn load_fixture() -> Fixture {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/depth_frames");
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
    Fixture {
        camera: Camera::new(intrinsics).unwrap(),
        frame,
        spheres,
        params: RepulsionParams {
            rho_m: f(&q["rho_m"]),
            alpha: f(&q["alpha"]),
            v_max_m_s: f(&q["v_max_m_s"]),
        },
    }
}

/// The fixture's arm capsules (world pose of `make_fixture.rs`) in the camera frame.
fn fixture_arm_in_camera() -> Vec<Primitive> {
    // The fixture's camera: at (2, 0, 1.2) m looking at the robot base.
    let kinect = KinectConfig {
        position_m: [2.0, 0.0, 1.2],
        look_at_m: [0.0; 3],
        ..KinectConfig::default()
    };
    let camera_from_world = kinect.world_from_camera().unwrap().inverse();
    let capsule = |a: [f64; 3], b: [f64; 3], r: f64| {
        Primitive::Capsule(Capsule {
            a: Point3::from(a),
            b: Point3::from(b),
            radius_m: r,
        })
    };
    let (a2, elbow) = ([0.0, 0.0, 0.3105], [0.2, 0.1, 0.657]);
    let (wrist, flange) = ([0.55, 0.15, 0.5], [0.6, 0.15, 0.44]);
    [
        capsule([0.0, 0.0, 0.0], a2, 0.09),
        capsule(a2, elbow, 0.07),
        capsule(elbow, wrist, 0.07),
        capsule(wrist, flange, 0.05),
    ]
    .iter()
    .map(|p| p.transformed(&camera_from_world))
    .collect()
}

/// The classical route on `frame`: point cloud, KD-tree, nearest neighbour per control point.
fn cartesian(fx: &Fixture, frame: &DepthFrame, cloud: &mut Vec<[f32; 3]>, out: &mut [f32]) {
    let (xs, ys) = fx.camera.ray_factors();
    let w = fx.camera.width() as usize;
    cloud.clear();
    for (i, &d) in frame.depth_m().iter().enumerate() {
        if d > 0.0 {
            cloud.push([xs[i % w] * d, ys[i / w] * d, d]);
        }
    }
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(cloud);
    for (s, o) in fx.spheres.iter().zip(out.iter_mut()) {
        let nn = tree.nearest_one::<SquaredEuclidean>(&s.center_in_camera_m);
        *o = nn.distance.sqrt() - s.radius_m;
    }
}

/// The daemon's default per-cycle margin, metres (see `ca_control::per_cycle`).
const PER_CYCLE_MARGIN_M: f64 = 0.055;

fn memory_floor(depth: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let mut chunks = depth.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            acc[l] += c[l];
        }
    }
    acc.iter().sum::<f32>() + chunks.remainder().iter().sum::<f32>()
}

fn bench(c: &mut Criterion) {
    let fx = load_fixture();
    let pixels = fx.frame.depth_m().len() as u64;
    let arm = fixture_arm_in_camera();
    let mut filter = SelfFilter::new(&fx.camera, 0.04).unwrap();
    let mut filtered = DepthFrame::new(fx.camera.width(), fx.camera.height());
    let mut mask = vec![0u8; pixels as usize];
    let robot = filter
        .apply(&fx.frame, &arm, &mut filtered, &mut mask)
        .unwrap();
    let mut kernel = DistanceKernel::new(&fx.camera, fx.params, fx.spheres.len()).unwrap();
    let mut out = vec![PointDistance::default(); fx.spheres.len()];
    let mut raw_out = out.clone();
    kernel.compute(&filtered, &fx.spheres, &mut out).unwrap();
    kernel
        .compute(&fx.frame, &fx.spheres, &mut raw_out)
        .unwrap();

    // Context for the report: scanned area (upper bound: the balls' bounding boxes).
    let windows: usize = fx
        .spheres
        .iter()
        .filter_map(|s| {
            let c = s.center_in_camera_m.map(f64::from);
            let ball = Primitive::Sphere(Sphere {
                center: Point3::from(c),
                radius_m: f64::from(s.radius_m + fx.params.rho_m),
            });
            ball.image_window(&fx.camera, 0.05).map(|w| w.area())
        })
        .sum();
    let mut cloud = Vec::with_capacity(pixels as usize);
    let mut cart = vec![0.0f32; fx.spheres.len()];
    cartesian(&fx, &filtered, &mut cloud, &mut cart);
    eprintln!(
        "distance bench: {} control points, windows ≤ {windows} px ({:.2} frames), \
         self-filter: {robot} robot pixels of {pixels}, cloud {} points",
        fx.spheres.len(),
        windows as f64 / pixels as f64,
        cloud.len()
    );
    for ((o, raw), k) in out.iter().zip(&raw_out).zip(&cart) {
        eprintln!(
            "  depth-space min {:?} m, {} px in range (unfiltered: {:?} m, {} px); \
             cartesian nearest {k:.3} m",
            o.min_distance_m, o.pixels_in_range, raw.min_distance_m, raw.pixels_in_range
        );
    }

    // The perception loop's setting: parallel calls made from a worker of the pool.
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    let mut g = c.benchmark_group("distance");
    g.throughput(Throughput::Elements(pixels));
    g.bench_function("depth_space", |b| {
        pool.install(|| {
            b.iter(|| {
                kernel
                    .compute(black_box(&filtered), black_box(&fx.spheres), &mut out)
                    .unwrap();
                black_box(&out);
            })
        })
    });
    g.bench_function("cartesian_kdtree", |b| {
        b.iter(|| {
            cartesian(black_box(&fx), black_box(&filtered), &mut cloud, &mut cart);
            black_box(&cart);
        })
    });
    g.bench_function("memory_floor", |b| {
        b.iter(|| black_box(memory_floor(black_box(filtered.depth_m()))))
    });
    g.bench_function("depth_space_unfiltered", |b| {
        pool.install(|| {
            b.iter(|| {
                kernel
                    .compute(black_box(&fx.frame), black_box(&fx.spheres), &mut raw_out)
                    .unwrap();
                black_box(&raw_out);
            })
        })
    });
    // Per-cycle distances (issue 19): candidates extracted once from the same filtered frame
    // with the daemon's default margin (1.1 × 1 m/s × 1.5 frame periods), then every control
    // point evaluated on one thread at a centre moved 0.05 m (the arm's pose some cycles
    // after the capture), as the control thread does each cycle.
    let margin_m = PER_CYCLE_MARGIN_M;
    let mut set = CandidateSet::new(&fx.camera, fx.params, fx.spheres.len(), 1 << 18).unwrap();
    set.extract(&filtered, 1, &fx.spheres, &vec![margin_m; fx.spheres.len()])
        .unwrap();
    let now: Vec<ControlSphere> = fx
        .spheres
        .iter()
        .map(|s| {
            let mut m = *s;
            m.center_in_camera_m[0] += 0.03;
            m.center_in_camera_m[1] -= 0.03;
            m.center_in_camera_m[2] -= 0.03;
            m
        })
        .collect();
    let mut per_cycle = vec![PointDistance::default(); fx.spheres.len()];
    let mut moved_kernel = vec![PointDistance::default(); fx.spheres.len()];
    kernel.compute(&filtered, &now, &mut moved_kernel).unwrap();
    let in_range: u32 = moved_kernel.iter().map(|d| d.pixels_in_range).sum();
    eprintln!(
        "per-cycle: margin {margin_m} m, {} packed blocks ({} pixel slots) kept of {pixels}; \
         {in_range} pixel-sphere pairs in range at the moved centres",
        set.blocks(),
        set.blocks() * 8
    );
    // What the control thread calls each cycle: `evaluate_distance` (no window counts).
    g.bench_function("per_cycle", |b| {
        b.iter(|| {
            for (i, s) in now.iter().enumerate() {
                let c = set.evaluate_distance(i, black_box(s), &mut per_cycle[i]);
                assert_eq!(c, Coverage::Exact);
            }
            black_box(&per_cycle);
        })
    });
    // The same with the kernel's window and blind counts too (`evaluate`).
    g.bench_function("per_cycle_with_counts", |b| {
        b.iter(|| {
            for (i, s) in now.iter().enumerate() {
                let c = set.evaluate(i, black_box(s), &mut per_cycle[i]);
                assert_eq!(c, Coverage::Exact);
            }
            black_box(&per_cycle);
        })
    });
    // The same at the capture-time centres: only blocks with a pixel in range there are
    // evaluated (the others need a move first), so the gap to `per_cycle` is the cost of
    // the margin's extra pixels.
    g.bench_function("per_cycle_at_capture", |b| {
        b.iter(|| {
            for (i, s) in fx.spheres.iter().enumerate() {
                let c = set.evaluate_distance(i, black_box(s), &mut per_cycle[i]);
                assert_eq!(c, Coverage::Exact);
            }
            black_box(&per_cycle);
        })
    });
    g.bench_function("per_cycle_extract", |b| {
        b.iter(|| {
            set.extract(
                black_box(&filtered),
                1,
                &fx.spheres,
                &[margin_m; 16][..fx.spheres.len()],
            )
            .unwrap();
            black_box(set.blocks());
        })
    });
    let mut scratch = DepthFrame::new(fx.camera.width(), fx.camera.height());
    g.bench_function("self_filter", |b| {
        pool.install(|| {
            b.iter(|| {
                let n = filter
                    .apply(
                        black_box(&fx.frame),
                        black_box(&arm),
                        &mut scratch,
                        &mut mask,
                    )
                    .unwrap();
                black_box((n, &scratch, &mask));
            })
        })
    });
    g.finish();
}

/// One rendered (noise-free) frame of the lab scene at 6 s from a camera at `eye` looking at
/// `target`, with the arm at `q`; the camera and its pose.
fn lab_frame(
    eye: [f64; 3],
    target: [f64; 3],
    chain: &ca_kin::Chain,
    q: &[f64; 7],
) -> (Camera, nalgebra::Isometry3<f64>, DepthFrame) {
    let kinect = KinectConfig {
        position_m: eye,
        look_at_m: target,
        ..KinectConfig::default()
    };
    let camera = Camera::new(kinect.intrinsics()).unwrap();
    let pose = kinect.world_from_camera().unwrap();
    let mut poses = ca_kin::LinkPoses::new(chain);
    chain.forward(q, &mut poses);
    let mut robot = chain.primitive_buffer();
    let n = chain.collision_primitives(&poses, &nalgebra::Isometry3::identity(), &mut robot);
    robot.truncate(n);
    let tool = Point3::from(poses.world_from_tool().translation.vector);
    let mut world = ca_sim::World::new(
        &ca_sim::SceneConfig::default(),
        &ca_sim::HumanConfig::default(),
        &ca_sim::BallConfig::default(),
    )
    .unwrap();
    for k in 0..=600 {
        world.step(k * 10_000_000, &tool);
    }
    let mut frame = DepthFrame::new(camera.width(), camera.height());
    ca_sim::DepthRenderer::new(&camera, &pose)
        .render(&world, &robot, &mut frame)
        .unwrap();
    (camera, pose, frame)
}

fn bench_frame_set(c: &mut Criterion) {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/lwr4.urdf");
    let chain = ca_kin::Chain::from_urdf_path(&urdf).unwrap();
    let q = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
    let lab = lab_frame([-2.0, 0.0, 1.2], [-0.3, -0.15, 0.3], &chain, &q);
    let side = lab_frame([1.2, -1.6, 1.8], [-0.4, -0.2, 0.4], &chain, &q);
    let config = ca_control::settings::PerceptionConfig::default();
    let mut one = ca_control::Perception::new(&config, chain.clone(), &lab.0, lab.1).unwrap();
    let mut one_side =
        ca_control::Perception::new(&config, chain.clone(), &side.0, side.1).unwrap();
    let cameras = [(lab.0.clone(), lab.1), (side.0.clone(), side.1)];
    let mut two = ca_control::Perception::with_cameras(&config, chain.clone(), &cameras).unwrap();
    let mut result = ca_control::PerceptionResult::default();
    let mut t_ns = 1_000_000_000u64;
    // `frame_set`: a pool of one worker per core, as the daemon runs it. `frame_set_1thread`:
    // one worker, the work alone without its parallel phases' hand-overs (on a busy machine
    // each hand-over can wait for a preempted worker, and two cameras have twice as many).
    for (group, threads) in [("frame_set", 0), ("frame_set_1thread", 1)] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut g = c.benchmark_group(group);
        g.bench_function("one_camera", |b| {
            pool.install(|| {
                b.iter(|| {
                    t_ns += 33_000_000;
                    one.process(black_box(&lab.2), t_ns, &q, &mut result);
                    black_box(&result);
                })
            })
        });
        g.bench_function("one_camera_side", |b| {
            pool.install(|| {
                b.iter(|| {
                    t_ns += 33_000_000;
                    one_side.process(black_box(&side.2), t_ns, &q, &mut result);
                    black_box(&result);
                })
            })
        });
        g.bench_function("two_cameras", |b| {
            pool.install(|| {
                b.iter(|| {
                    t_ns += 33_000_000;
                    two.process_camera(0, black_box(&lab.2), t_ns, &q, &mut result);
                    let t1 = t_ns + 16_000_000;
                    two.process_camera(1, black_box(&side.2), t1, &q, &mut result);
                    black_box(&result);
                })
            })
        });
        if threads == 0 {
            // Stages of their own: per-cycle distances add the candidate extraction to every
            // frame, which the frame-set entries of both groups leave out.
            let mut one_pc =
                ca_control::Perception::new(&config, chain.clone(), &lab.0, lab.1).unwrap();
            let mut two_pc =
                ca_control::Perception::with_cameras(&config, chain.clone(), &cameras).unwrap();
            bench_per_cycle_cameras(&mut g, &mut one_pc, &mut two_pc, (&lab, &side), &q);
        }
        g.finish();
    }
}

/// The per-cycle entries of `frame_set` (see the crate doc): both stages process their
/// frames with per-cycle distances on, then every control point is evaluated from the
/// packages at centres moved by (3, −3, −3) cm in the world.
fn bench_per_cycle_cameras(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    one: &mut ca_control::Perception,
    two: &mut ca_control::Perception,
    (lab, side): (&CameraFrame, &CameraFrame),
    q: &[f64; 7],
) {
    let mut result = ca_control::PerceptionResult::default();
    one.enable_per_cycle(PER_CYCLE_MARGIN_M).unwrap();
    two.enable_per_cycle(PER_CYCLE_MARGIN_M).unwrap();
    let t_ns = 100_000_000_000u64;
    one.process(&lab.2, t_ns, q, &mut result);
    let mut one_package = one.candidate_buffer().unwrap();
    one.swap_candidates(&mut one_package);
    two.process_camera(0, &lab.2, t_ns, q, &mut result);
    two.process_camera(1, &side.2, t_ns + 16_000_000, q, &mut result);
    let mut two_package = two.candidate_buffer().unwrap();
    two.swap_candidates(&mut two_package);
    let now: Vec<ca_depth::WorldSphere> = two
        .spheres_in_world()
        .map(|(c, r)| ca_depth::WorldSphere {
            center_in_world_m: [c.x + 0.03, c.y - 0.03, c.z - 0.03],
            radius_m: r,
        })
        .collect();
    let camera_from_world = lab.1.inverse();
    let now_in_camera: Vec<ControlSphere> = now
        .iter()
        .map(|w| {
            let p = camera_from_world * Point3::from(w.center_in_world_m);
            ControlSphere {
                center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                radius_m: w.radius_m as f32,
            }
        })
        .collect();
    let set = &one_package.cameras[0].set;
    let mut out = vec![PointDistance::default(); now.len()];
    g.bench_function("per_cycle_one_camera", |b| {
        b.iter(|| {
            for (i, s) in now_in_camera.iter().enumerate() {
                let c = set.evaluate_distance(i, black_box(s), &mut out[i]);
                assert_eq!(c, Coverage::Exact);
            }
            black_box(&out);
        })
    });
    let multi = two_package.multi.as_deref().unwrap();
    let mut out = vec![ca_depth::MultiPointDistance::default(); now.len()];
    for (i, o) in out.iter_mut().enumerate() {
        multi.evaluate(&now, i, o);
    }
    eprintln!(
        "per-cycle two cameras: {} contributions in range at the moved centres (one camera: {})",
        out.iter().map(|o| o.pixels_in_range).sum::<u32>(),
        {
            let mut d = PointDistance::default();
            (0..now.len())
                .map(|i| {
                    set.evaluate_distance(i, &now_in_camera[i], &mut d);
                    d.pixels_in_range
                })
                .sum::<u32>()
        }
    );
    g.bench_function("per_cycle_two_cameras", |b| {
        b.iter(|| {
            for (i, o) in out.iter_mut().enumerate() {
                let c = multi.evaluate(black_box(&now), i, o);
                assert_eq!(c, Coverage::Exact);
            }
            black_box(&out);
        })
    });
    // One control cycle's turn at the default `perception.multi_camera_distance_rate_hz`
    // (at 1 kHz, ⌈n·rate/1000⌉ points in rotation), and the slowest turn of the rotation.
    let rate_hz = ca_control::PerceptionConfig::default().multi_camera_distance_rate_hz;
    let turn = ((now.len() as f64 * rate_hz / 1000.0).ceil() as usize).clamp(1, now.len());
    let turn_at = |first: usize, out: &mut [ca_depth::MultiPointDistance]| {
        for i in (first..first + turn).map(|j| j % now.len()) {
            let c = multi.evaluate(black_box(&now), i, &mut out[i]);
            assert_eq!(c, Coverage::Exact);
        }
    };
    let slowest_us = (0..now.len())
        .step_by(turn)
        .map(|first| {
            let mut t: Vec<f64> = (0..21)
                .map(|_| {
                    let start = std::time::Instant::now();
                    turn_at(first, &mut out);
                    start.elapsed().as_secs_f64() * 1e6
                })
                .collect();
            t.sort_by(f64::total_cmp);
            t[10]
        })
        .fold(0.0, f64::max);
    eprintln!("per-cycle two cameras: turn of {turn} points, slowest turn (median of 21) {slowest_us:.0} µs");
    let mut next = 0;
    g.bench_function("per_cycle_two_cameras_turn", |b| {
        b.iter(|| {
            turn_at(next, &mut out);
            next = (next + turn) % now.len();
            black_box(&out);
        })
    });
}

/// A camera, its pose and its frame (see `lab_frame`).
type CameraFrame = (Camera, nalgebra::Isometry3<f64>, DepthFrame);

criterion_group!(benches, bench, bench_frame_set);
criterion_main!(benches);
