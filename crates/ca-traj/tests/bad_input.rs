//! Bad input: a clear error from `new`, or a safe stop; never NaN out, never a panic.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop
)]

mod common;

use ca_traj::{JointSample, SafeStopCause, Status, TrajError, TrajectoryStage, DOF};
use common::{check_step, lwr4_limits, PERIOD_NS};

#[test]
fn negative_zero_nan_and_infinite_limits_are_rejected() {
    let bad_values = [-1.0, 0.0, f64::NAN, f64::INFINITY];
    let start = JointSample::default();
    for value in bad_values {
        for field in 0..3 {
            let mut limits = lwr4_limits();
            let slot = match field {
                0 => &mut limits.max_velocity_rad_s,
                1 => &mut limits.max_acceleration_rad_s2,
                _ => &mut limits.max_jerk_rad_s3,
            };
            slot[3] = value;
            let err = TrajectoryStage::new(limits, PERIOD_NS, &start).unwrap_err();
            assert!(
                matches!(err, TrajError::InvalidLimit { joint: 3, .. }),
                "{err}"
            );
        }
    }
    let mut limits = lwr4_limits();
    limits.position_min_rad[2] = limits.position_max_rad[2];
    let err = TrajectoryStage::new(limits, PERIOD_NS, &start).unwrap_err();
    assert!(matches!(
        err,
        TrajError::InvalidPositionRange { joint: 2, .. }
    ));
    let mut limits = lwr4_limits();
    limits.position_max_rad[0] = f64::NAN;
    assert!(TrajectoryStage::new(limits, PERIOD_NS, &start).is_err());
}

#[test]
fn bad_period_and_non_finite_start_are_rejected() {
    let start = JointSample::default();
    assert!(matches!(
        TrajectoryStage::new(lwr4_limits(), 0, &start),
        Err(TrajError::InvalidPeriod { period_ns: 0 })
    ));
    let mut start = JointSample::default();
    start.velocity_rad_s[5] = f64::NEG_INFINITY;
    let err = TrajectoryStage::new(lwr4_limits(), PERIOD_NS, &start).unwrap_err();
    assert_eq!(
        err,
        TrajError::NonFiniteStart {
            field: "velocity_rad_s",
            joint: 5
        }
    );
}

#[test]
fn nan_or_infinite_target_brakes_safely_and_says_so() {
    let limits = lwr4_limits();
    let start = JointSample {
        velocity_rad_s: [1.0; DOF],
        ..JointSample::default()
    };
    let mut stage = TrajectoryStage::new(limits, PERIOD_NS, &start).unwrap();
    let mut out = JointSample::default();
    let mut prev = start;
    let bad = [
        f64::NAN,
        0.0,
        f64::INFINITY,
        0.0,
        f64::NEG_INFINITY,
        0.0,
        0.0,
    ];
    let mut at_rest = false;
    for _ in 0..2000 {
        let status = stage.update(&bad, &mut out);
        match status {
            Status::SafeStop {
                cause: SafeStopCause::NonFiniteTarget,
                at_rest: r,
            } => at_rest = r,
            other => panic!("unexpected {other:?}"),
        }
        check_step(&limits, &prev, &out).unwrap();
        prev = out;
    }
    assert!(at_rest, "came to rest within 2 s");
    assert!(out.velocity_rad_s.iter().all(|v| v.abs() < 1e-9));
    // The next finite target resumes (not latched).
    let status = stage.update(&[0.1; DOF], &mut out);
    assert_eq!(status, Status::Working);
    check_step(&limits, &prev, &out).unwrap();
}

#[test]
fn reset_with_non_finite_state_keeps_the_output_finite() {
    let mut stage =
        TrajectoryStage::new(lwr4_limits(), PERIOD_NS, &JointSample::default()).unwrap();
    let mut bad = JointSample::default();
    bad.position_rad[0] = f64::NAN;
    bad.velocity_rad_s[1] = f64::INFINITY;
    bad.acceleration_rad_s2[2] = f64::NAN;
    stage.reset(&bad);
    let mut out = JointSample::default();
    stage.update(&[0.2; DOF], &mut out);
    assert!(out
        .position_rad
        .iter()
        .chain(&out.velocity_rad_s)
        .chain(&out.acceleration_rad_s2)
        .all(|x| x.is_finite()));
}

#[test]
fn release_stop_resumes_following_the_target() {
    let limits = lwr4_limits();
    let mut stage = TrajectoryStage::new(limits, PERIOD_NS, &JointSample::default()).unwrap();
    let mut out = JointSample::default();
    let target = [0.3; DOF];
    stage.request_stop();
    assert_eq!(stage.update(&target, &mut out), Status::Stopped);
    assert!(stage.is_stopped());
    stage.release_stop();
    let mut prev = out;
    let mut status = Status::Working;
    for _ in 0..1000 {
        status = stage.update(&target, &mut out);
        check_step(&limits, &prev, &out).unwrap();
        prev = out;
    }
    assert_eq!(status, Status::Reached);
    assert!((out.velocity_rad_s[0] - 0.3).abs() < 1e-9);
}
