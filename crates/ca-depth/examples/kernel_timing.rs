//! Quick timing of the kernel on the bench fixture (for profiling; the real numbers come
//! from `cargo bench --bench distance`):
//! `cargo run --release -p ca-depth --example kernel_timing`
//! prints min / p10 / median of 1000 calls on 1 and 2 threads, each timed from a worker of
//! the pool. `KT_FRAME=other.png` times another 16-bit PNG with the same query; `KT_RUNS=n`
//! only runs n single-threaded calls (to sample with `perf record`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::time::Instant;

use ca_depth::{
    Camera, CameraIntrinsics, ControlSphere, DepthFrame, DistanceKernel, PointDistance,
    RepulsionParams,
};

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/depth_frames");
    // `KT_FRAME=path.png` times another 16-bit PNG frame (same camera and query).
    let frame_path = std::env::var("KT_FRAME")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|_| dir.join("lab_person_vga.png"));
    let frame = DepthFrame::load_png_mm(&frame_path).unwrap();
    let q: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("lab_person_vga_query.json")).unwrap(),
    )
    .unwrap();
    let cam = Camera::new(serde_json::from_value::<CameraIntrinsics>(q["camera"].clone()).unwrap())
        .unwrap();
    let spheres: Vec<ControlSphere> = q["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let c: Vec<f32> = serde_json::from_value(p["center_in_camera_m"].clone()).unwrap();
            ControlSphere {
                center_in_camera_m: [c[0], c[1], c[2]],
                radius_m: p["radius_m"].as_f64().unwrap() as f32,
            }
        })
        .collect();
    let mut kernel = DistanceKernel::new(&cam, RepulsionParams::default(), spheres.len()).unwrap();
    let mut out = vec![PointDistance::default(); spheres.len()];
    // `KT_RUNS=n` runs n single-threaded kernel calls only (for `perf stat`).
    if let Some(n) = std::env::var("KT_RUNS")
        .ok()
        .and_then(|s| s.parse::<u32>().ok())
    {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        for _ in 0..n {
            pool.install(|| kernel.compute(&frame, &spheres, &mut out))
                .unwrap();
        }
        return;
    }
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        // Timed inside the pool, so a call does not include the hand-over to the workers.
        let times = pool.install(|| {
            (0..1000)
                .map(|_| {
                    let t = Instant::now();
                    kernel.compute(&frame, &spheres, &mut out).unwrap();
                    t.elapsed().as_secs_f64() * 1e6
                })
                .collect::<Vec<_>>()
        });
        let mut times = times;
        times.sort_by(f64::total_cmp);
        println!(
            "{threads} thread(s): min {:.1} us, p10 {:.1} us, median {:.1} us",
            times[0], times[100], times[500]
        );
    }
    let t = Instant::now();
    let mut s = 0.0f32;
    for _ in 0..200 {
        let mut acc = [0.0f32; 8];
        for c in frame.depth_m().chunks_exact(8) {
            for l in 0..8 {
                acc[l] += c[l];
            }
        }
        s += std::hint::black_box(acc.iter().sum::<f32>());
    }
    println!(
        "floor {:.1} us ({s})",
        t.elapsed().as_secs_f64() * 1e6 / 200.0
    );
}
