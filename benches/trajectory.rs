//! One `TrajectoryStage::update` per 1 kHz cycle, 7 joints (what the control loop does),
//! beside what the Ruckig bindings' per-call heap allocations cost on their own, measured in
//! the same run.
//!
//! The bindings allocate 14 small vectors per `update` (3 Rust `Vec<f64>` for the outputs,
//! 11 C++ `std::vector<double>` for the inputs; counted in `crates/ca-traj/tests/alloc.rs`).
//! They cannot be removed through the public bindings, so the "without" side is priced by
//! `alloc_pattern_14x7` — the same 14 allocate/free pairs of 7 doubles through the same
//! system malloc — and by `hold`, the stage's own per-cycle path without the backend.

#![allow(clippy::panic)] // bench setup with constant, valid inputs

use std::hint::black_box;

use ca_traj::{JointLimits, JointSample, Status, TrajectoryStage, DOF};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const PERIOD_NS: u64 = 1_000_000; // 1 kHz

/// LWR IV limits (SPEC §4: ±170°/±120°, datasheet velocities); acceleration/jerk: bench values.
fn limits() -> JointLimits {
    let deg = std::f64::consts::PI / 180.0;
    let vel_deg = [110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0];
    let pos_deg = [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0];
    JointLimits {
        max_velocity_rad_s: vel_deg.map(|v| v * deg),
        max_acceleration_rad_s2: [5.0; DOF],
        max_jerk_rad_s3: [50.0; DOF],
        position_min_rad: pos_deg.map(|p| -p * deg),
        position_max_rad: pos_deg.map(|p| p * deg),
    }
}

/// 256 velocity targets (rad/s): a seeded random amplitude and phase per joint on a 256-cycle
/// sine, so the target changes every cycle but the position stays bounded (no drift into the
/// position limits over millions of bench iterations).
fn targets() -> Vec<[f64; DOF]> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let l = limits();
    let amp: [f64; DOF] =
        std::array::from_fn(|j| l.max_velocity_rad_s[j] * rng.gen_range(0.1..0.5));
    let phase: [f64; DOF] = std::array::from_fn(|_| rng.gen_range(0.0..std::f64::consts::TAU));
    (0..256)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 256.0;
            std::array::from_fn(|j| amp[j] * (t + phase[j]).sin())
        })
        .collect()
}

fn stage() -> TrajectoryStage {
    match TrajectoryStage::new(limits(), PERIOD_NS, &JointSample::default()) {
        Ok(stage) => stage,
        Err(e) => panic!("bench setup: {e}"),
    }
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("trajectory_update_7dof_1khz");
    group.throughput(Throughput::Elements(1));
    let targets = targets();

    // A new target every cycle: Ruckig recalculates each cycle. The control loop's usual
    // case while evading, since the repulsive velocity changes every cycle.
    let mut s = stage();
    let mut out = JointSample::default();
    let mut k = 0usize;
    group.bench_function("update_new_target_each_cycle", |b| {
        b.iter(|| {
            k = (k + 1) % targets.len();
            black_box(s.update(black_box(&targets[k]), &mut out));
        })
    });

    // Constant target, already reached: Ruckig only samples its trajectory (zero velocity,
    // holding the pose as in the paper's experiment, so the joints stay put).
    let mut s = stage();
    let target = [0.0; DOF];
    while s.update(&target, &mut out) != Status::Reached {}
    group.bench_function("update_constant_target", |b| {
        b.iter(|| black_box(s.update(black_box(&target), &mut out)))
    });

    // Holding a completed stop: the stage without the backend.
    let mut s = stage();
    s.request_stop();
    while s.update(&target, &mut out) != Status::Stopped {}
    group.bench_function("hold_no_backend", |b| {
        b.iter(|| black_box(s.update(black_box(&target), &mut out)))
    });

    // The bindings' allocations alone: 14 allocate/free pairs of 7 f64.
    group.bench_function("alloc_pattern_14x7", |b| {
        b.iter(|| {
            for _ in 0..14 {
                black_box(vec![0.0f64; DOF]);
            }
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
