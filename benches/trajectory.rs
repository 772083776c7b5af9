//! One `TrajectoryStage::update` per 1 kHz cycle, 7 joints (what the control loop does),
//! beside the `ruckig` crate's own wrapper of the same core measured in the same run.
//!
//! The stage runs Ruckig through our bridge to `ruckig::Ruckig<7>` (no allocation per
//! update; `crates/ca-traj/tests/alloc.rs`). The baseline `upstream_wrapper_*` drives the
//! `ruckig` crate's `Ruckig<0>` wrapper (which copies eleven input `std::vector`s and three
//! output `Vec`s per call: the backend the stage had before) with the same targets and the
//! same settings (velocity interface, phase synchronisation), its output fed back as the next
//! input — Ruckig alone, without the stage's shaping and guard. `hold_no_backend` is the
//! stage's own per-cycle path without Ruckig.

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

/// The `ruckig` crate's `Ruckig<0>` wrapper set up as the stage's backend is.
struct Upstream {
    ruckig: ruckig::Ruckig,
    input: ruckig::InputParameter,
    output: ruckig::OutputParameter,
}

impl Upstream {
    fn new() -> Self {
        let l = limits();
        let mut input = ruckig::InputParameter::new(DOF);
        input.control_interface = ruckig::ControlInterface::Velocity;
        input.synchronization = ruckig::Synchronization::Phase;
        input.max_velocity = l.max_velocity_rad_s.to_vec();
        input.max_acceleration = l.max_acceleration_rad_s2.to_vec();
        input.max_jerk = l.max_jerk_rad_s3.to_vec();
        Self {
            ruckig: ruckig::Ruckig::new_direct(DOF, PERIOD_NS as f64 * 1e-9),
            input,
            output: ruckig::OutputParameter::new_direct(DOF),
        }
    }

    /// One cycle toward `target`; the new state becomes the next current state.
    fn update(&mut self, target: &[f64; DOF]) -> f64 {
        for (t, v) in self.input.target_velocity.iter_mut().zip(target) {
            *t = *v;
        }
        let _ = self.ruckig.update(&mut self.input, &mut self.output);
        // Element-wise into the existing vectors, as the old backend did (no allocation of ours).
        let out = &self.output;
        for (dst, src) in [
            (&mut self.input.current_position, &out.new_position),
            (&mut self.input.current_velocity, &out.new_velocity),
            (&mut self.input.current_acceleration, &out.new_acceleration),
        ] {
            for (d, v) in dst.iter_mut().zip(src) {
                *d = *v;
            }
        }
        self.output.new_position.first().copied().unwrap_or(0.0)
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

    // Baseline: the ruckig crate's wrapper alone, same targets, output fed back.
    let mut upstream = Upstream::new();
    let mut k = 0usize;
    group.bench_function("upstream_wrapper_new_target_each_cycle", |b| {
        b.iter(|| {
            k = (k + 1) % targets.len();
            black_box(upstream.update(black_box(&targets[k])));
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
