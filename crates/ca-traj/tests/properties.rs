//! Property tests of the trajectory stage over random limits, start states and targets.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop
)]

mod common;

use ca_traj::{stop_time_bound_s, JointLimits, JointSample, Status, TrajectoryStage, DOF};
use common::{check_step, DT_S, PERIOD_NS};
use proptest::prelude::*;

/// Random limits: velocity 0.3–2 rad/s, acceleration 2–10 rad/s², jerk 20–300 rad/s³,
/// position range `half_range` around 0 (each side drawn independently).
fn limits_strategy(half_range: std::ops::Range<f64>) -> impl Strategy<Value = JointLimits> {
    (
        prop::array::uniform7(0.3f64..2.0),
        prop::array::uniform7(2.0f64..10.0),
        prop::array::uniform7(20.0f64..300.0),
        prop::array::uniform7(half_range.clone()),
        prop::array::uniform7(half_range),
    )
        .prop_map(|(v, a, j, lo, hi)| JointLimits {
            max_velocity_rad_s: v,
            max_acceleration_rad_s2: a,
            max_jerk_rad_s3: j,
            position_min_rad: lo.map(|x| -x),
            position_max_rad: hi,
        })
}

/// A feasible start state from unit random numbers: |v| ≤ vmax and the velocity the joint
/// reaches when its acceleration is zeroed, v₀ = v + a|a|/(2J), within ±vmax; the position is
/// far enough from both limits that a stop fits: at most vmax·A/J while zeroing the
/// acceleration plus vmax²/(2A) + vmax·A/(2J) from cruise. A joint without that room starts
/// at rest.
fn start_state(limits: &JointLimits, u: &[[f64; 3]; DOF]) -> JointSample {
    let mut s = JointSample::default();
    for i in 0..DOF {
        let (vmax, amax, j) = (
            limits.max_velocity_rad_s[i],
            limits.max_acceleration_rad_s2[i],
            limits.max_jerk_rad_s3[i],
        );
        // |a| ≤ √(2·J·vmax), else zeroing a alone would overshoot vmax (infeasible start).
        let a = u[i][2] * amax.min((2.0 * j * vmax).sqrt());
        let v0_room = (vmax - a * a / (2.0 * j)).max(0.0);
        let stop_m = vmax * amax / j + vmax * vmax / (2.0 * amax) + vmax * amax / (2.0 * j);
        let room = (-limits.position_min_rad[i]).min(limits.position_max_rad[i]) - stop_m;
        if room > 0.0 {
            s.position_rad[i] = u[i][0] * room;
            s.velocity_rad_s[i] = (u[i][1] * v0_room - a * a.abs() / (2.0 * j)).clamp(-vmax, vmax);
            s.acceleration_rad_s2[i] = a;
        } else {
            s.position_rad[i] =
                u[i][0] * (-limits.position_min_rad[i]).min(limits.position_max_rad[i]);
        }
    }
    s
}

/// Runs `segments` of (target as a multiple of each joint's vmax, cycles) and checks every
/// cycle against the limits.
fn run_and_check(
    limits: &JointLimits,
    start: &JointSample,
    segments: &[([f64; DOF], usize)],
) -> Result<(), TestCaseError> {
    let mut stage = TrajectoryStage::new(*limits, PERIOD_NS, start).unwrap();
    let mut prev = *start;
    let mut out = JointSample::default();
    for (scale, cycles) in segments {
        let target: [f64; DOF] = std::array::from_fn(|i| scale[i] * limits.max_velocity_rad_s[i]);
        for k in 0..*cycles {
            stage.update(&target, &mut out);
            if let Err(msg) = check_step(limits, &prev, &out) {
                return Err(TestCaseError::fail(format!(
                    "cycle {k} of target {target:?}: {msg}"
                )));
            }
            prev = out;
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn velocity_acceleration_and_jerk_never_exceed_their_limits(
        limits in limits_strategy(2.5..3.0),
        u in prop::array::uniform7(prop::array::uniform3(-1.0f64..1.0)),
        segments in prop::collection::vec((prop::array::uniform7(-1.5f64..1.5), 1usize..400), 1..8),
    ) {
        let start = start_state(&limits, &u);
        run_and_check(&limits, &start, &segments)?;
    }

    #[test]
    fn position_never_crosses_a_limit_even_at_full_speed_into_it(
        limits in limits_strategy(1.2..1.6),
        u in prop::array::uniform7(prop::array::uniform3(-1.0f64..1.0)),
        signs in prop::array::uniform7(prop::bool::ANY),
    ) {
        // Straight at one limit at (beyond) full speed, then straight at the other, each long
        // enough to cross the whole range at the slowest joint's speed.
        let start = start_state(&limits, &u);
        let toward: [f64; DOF] = signs.map(|s| if s { 2.0 } else { -2.0 });
        let back = toward.map(|x| -x);
        let cycles = (3.2 / 0.3 / DT_S) as usize + 2000;
        run_and_check(&limits, &start, &[(toward, cycles)])?;
        // Independent check that the limits were actually met: full run, then at rest with a
        // joint at its far limit (within 1 mrad), for each direction. The stage scales the
        // whole target where a bound bites (the direction is kept), so the first joint to
        // reach its limit stops them all.
        let mut stage = TrajectoryStage::new(limits, PERIOD_NS, &start).unwrap();
        let mut out = JointSample::default();
        for scale in [toward, back] {
            let target: [f64; DOF] = std::array::from_fn(|i| scale[i] * limits.max_velocity_rad_s[i]);
            let mut prev = *stage.state();
            for k in 0..cycles {
                stage.update(&target, &mut out);
                check_step(&limits, &prev, &out).map_err(|m| TestCaseError::fail(format!("cycle {k}: {m}")))?;
                prev = out;
            }
            let mut gap = f64::INFINITY;
            for i in 0..DOF {
                let limit = if scale[i] > 0.0 { limits.position_max_rad[i] } else { limits.position_min_rad[i] };
                gap = gap.min((out.position_rad[i] - limit).abs());
                prop_assert!(out.velocity_rad_s[i].abs() < 1e-6, "joint {i} still moving: {:?} at {:?}", out, limits);
            }
            prop_assert!(gap < 1e-3, "no joint at its limit: {:?}", out.position_rad);
            prop_assert!(stage.is_limited());
        }
    }

    #[test]
    fn constant_target_is_reached_in_the_time_ruckig_predicts(
        limits in limits_strategy(50.0..60.0),
        scale in prop::array::uniform7(-1.0f64..1.0),
    ) {
        let target: [f64; DOF] = std::array::from_fn(|i| scale[i] * limits.max_velocity_rad_s[i]);
        let start = JointSample::at_rest([0.0; DOF]);
        let mut stage = TrajectoryStage::new(limits, PERIOD_NS, &start).unwrap();
        let mut out = JointSample::default();
        let first = stage.update(&target, &mut out);
        // Ruckig's prediction, made at the first cycle (one period already elapsed).
        let predicted_s = stage.time_to_target_s() + DT_S;
        // Independent oracle: time-optimal velocity change from rest, per joint,
        // Δv/A + A/J if Δv ≥ A²/J, else 2√(Δv/J).
        let analytic_s = (0..DOF).map(|i| {
            let (dv, a, j) = (target[i].abs(), limits.max_acceleration_rad_s2[i], limits.max_jerk_rad_s3[i]);
            if dv >= a * a / j { dv / a + a / j } else { 2.0 * (dv / j).sqrt() }
        }).fold(0.0, f64::max);
        prop_assert!((predicted_s - analytic_s).abs() < 1e-6, "{predicted_s} vs {analytic_s}");
        let mut cycles = 1usize;
        let mut status = first;
        while status != Status::Reached {
            prop_assert!(cycles < 10_000);
            status = stage.update(&target, &mut out);
            cycles += 1;
        }
        let reached_s = cycles as f64 * DT_S;
        // Reached is reported on the first cycle at or past the predicted time.
        prop_assert!(reached_s >= predicted_s - 1e-9 && reached_s <= predicted_s + DT_S + 1e-9,
            "reached after {reached_s} s, predicted {predicted_s} s");
        for i in 0..DOF {
            prop_assert!((out.velocity_rad_s[i] - target[i]).abs() < 1e-9);
            prop_assert!(out.acceleration_rad_s2[i].abs() < 1e-9);
        }
    }

    #[test]
    fn stop_from_full_speed_ends_at_rest_within_the_analytic_bound(
        limits in limits_strategy(50.0..60.0),
        signs in prop::array::uniform7(prop::bool::ANY),
    ) {
        // Cruise at full speed, then stop.
        let mut start = JointSample::default();
        for i in 0..DOF {
            let v = limits.max_velocity_rad_s[i];
            start.velocity_rad_s[i] = if signs[i] { v } else { -v };
        }
        let mut stage = TrajectoryStage::new(limits, PERIOD_NS, &start).unwrap();
        let bound_s = stop_time_bound_s(&limits, &start);
        // Oracle for the bound from cruise: v/A + A/J if v ≥ A²/J, else 2√(v/J).
        let cruise_s = (0..DOF).map(|i| {
            let (v, a, j) = (limits.max_velocity_rad_s[i], limits.max_acceleration_rad_s2[i], limits.max_jerk_rad_s3[i]);
            if v >= a * a / j { v / a + a / j } else { 2.0 * (v / j).sqrt() }
        }).fold(0.0, f64::max);
        prop_assert!((bound_s - cruise_s).abs() < 1e-9);
        stage.request_stop();
        let target = start.velocity_rad_s; // ignored while stopping
        let mut out = JointSample::default();
        let mut prev = start;
        let mut cycles = 0usize;
        loop {
            let status = stage.update(&target, &mut out);
            cycles += 1;
            check_step(&limits, &prev, &out).map_err(TestCaseError::fail)?;
            prev = out;
            if status == Status::Stopped { break; }
            prop_assert_eq!(status, Status::Stopping);
            prop_assert!(cycles < 100_000);
        }
        let t_s = cycles as f64 * DT_S;
        prop_assert!(t_s <= bound_s + DT_S + 1e-9, "stopped after {t_s} s, bound {bound_s} s");
        // Time-optimal: not much earlier than the bound either.
        prop_assert!(t_s >= bound_s - 1e-9, "stopped after {t_s} s, bound {bound_s} s");
        prop_assert!(stage.is_stopped());
        // Holds.
        let held = out;
        for _ in 0..10 {
            prop_assert_eq!(stage.update(&target, &mut out), Status::Stopped);
            prop_assert_eq!(out, held);
        }
        prop_assert_eq!(out.velocity_rad_s, [0.0; DOF]);
    }
}
