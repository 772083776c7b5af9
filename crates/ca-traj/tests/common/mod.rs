//! Shared helpers for the integration tests (included with `mod common;`).
#![allow(dead_code, clippy::needless_range_loop)]

use ca_traj::{JointLimits, JointSample, DOF};

pub const PERIOD_NS: u64 = 1_000_000;
pub const DT_S: f64 = 1e-3;

/// The LWR IV (SPEC §4): ±170°/±120°, datasheet velocities; acceleration/jerk are test values.
pub fn lwr4_limits() -> JointLimits {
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

/// Violations found by [`check_step`], as a message.
pub fn check_step(
    limits: &JointLimits,
    prev: &JointSample,
    next: &JointSample,
) -> Result<(), String> {
    // Relative + absolute tolerance for round-off only.
    let tol = |bound: f64| bound * (1.0 + 1e-7) + 1e-9;
    for i in 0..DOF {
        let (p, v, a) = (
            next.position_rad[i],
            next.velocity_rad_s[i],
            next.acceleration_rad_s2[i],
        );
        if !(p.is_finite() && v.is_finite() && a.is_finite()) {
            return Err(format!("joint {i}: non-finite output {next:?}"));
        }
        let fd_v = (p - prev.position_rad[i]) / DT_S;
        let fd_a = (v - prev.velocity_rad_s[i]) / DT_S;
        let fd_j = (a - prev.acceleration_rad_s2[i]) / DT_S;
        let checks = [
            ("velocity", v.abs(), limits.max_velocity_rad_s[i]),
            (
                "finite-difference velocity",
                fd_v.abs(),
                limits.max_velocity_rad_s[i],
            ),
            ("acceleration", a.abs(), limits.max_acceleration_rad_s2[i]),
            (
                "finite-difference acceleration",
                fd_a.abs(),
                limits.max_acceleration_rad_s2[i],
            ),
            (
                "finite-difference jerk",
                fd_j.abs(),
                limits.max_jerk_rad_s3[i] * (1.0 + 1e-5),
            ),
        ];
        for (what, value, bound) in checks {
            if value > tol(bound) {
                return Err(format!("joint {i}: {what} {value} exceeds {bound}"));
            }
        }
        if p < limits.position_min_rad[i] || p > limits.position_max_rad[i] {
            return Err(format!(
                "joint {i}: position {p} outside [{}, {}]",
                limits.position_min_rad[i], limits.position_max_rad[i]
            ));
        }
    }
    Ok(())
}
