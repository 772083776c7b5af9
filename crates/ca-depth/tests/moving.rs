//! Obstacle velocity and the rotation of the repulsive direction (SPEC §3, paper §IV).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_depth::{rotate_repulsive, ObstacleVelocityEstimator, ObstacleVelocityParams, HEAD_ON_SIN};
use nalgebra::{Point3, Vector3};
use proptest::prelude::*;

fn unit(v: Vector3<f64>) -> Vector3<f64> {
    v / v.norm()
}

fn vec3() -> impl Strategy<Value = Vector3<f64>> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
        .prop_filter("non-zero", |(x, y, z)| x * x + y * y + z * z > 1e-2)
        .prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn rotation_is_orthogonal_to_the_obstacle_velocity_at_full_speed(
        r in vec3(), o in vec3(), k in 1.0..5.0f64,
    ) {
        prop_assume!(r.dot(&o) > 1e-3);
        let robot_max = o.norm() / k; // s = min(k, 1) = 1
        let out = rotate_repulsive(&r, &o, robot_max, &Vector3::zeros());
        prop_assert!(out.dot(&unit(o)).abs() < 1e-12 * out.norm().max(1.0));
        prop_assert!((out.norm() - r.norm()).abs() < 1e-12);
        // Outside the head-on cone it stays in the plane of r and o, on r's side; inside it
        // the deterministic head-on normal is used (tested below).
        let n = unit(r) - unit(o) * unit(r).dot(&unit(o));
        if n.norm() > HEAD_ON_SIN {
            prop_assert!(out.dot(&r.cross(&o)).abs() < 1e-9);
            prop_assert!(out.dot(&r) > 0.0);
        }
    }

    #[test]
    fn rotation_turns_by_the_fraction_s_of_the_angle(r in vec3(), o in vec3(), s in 0.0..1.0f64) {
        prop_assume!(r.dot(&o) > 1e-2 * r.norm() * o.norm());
        prop_assume!(unit(r).cross(&unit(o)).norm() > HEAD_ON_SIN);
        let out = rotate_repulsive(&r, &o, o.norm() / s.max(1e-9), &Vector3::zeros());
        // Angle from r̂ to the plane orthogonal to ô is asin(r̂·ô); the result keeps (1 − s) of it.
        let before = unit(r).dot(&unit(o)).asin();
        let after = unit(out).dot(&unit(o)).clamp(-1.0, 1.0).asin();
        prop_assert!((after - (1.0 - s) * before).abs() < 1e-9, "{after} vs {}", (1.0 - s) * before);
        prop_assert!((out.norm() - r.norm()).abs() < 1e-12);
    }

    #[test]
    fn receding_obstacle_leaves_the_vector_unchanged(r in vec3(), o in vec3()) {
        prop_assume!(r.dot(&o) <= 0.0);
        prop_assert_eq!(rotate_repulsive(&r, &o, 0.1, &Vector3::new(0.3, 0.0, 0.0)), r);
    }
}

#[test]
fn head_on_is_deterministic_and_orthogonal() {
    let r = Vector3::new(0.3, 0.0, 0.0);
    let o = Vector3::new(1.0, 0.0, 0.0); // obstacle moving along r̂: straight at the robot
                                         // World up first, whatever the robot's own velocity.
    let with_v = rotate_repulsive(&r, &o, 0.5, &Vector3::new(0.2, 0.1, 0.0));
    assert!((with_v - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
    let a = rotate_repulsive(&r, &o, 0.5, &Vector3::zeros());
    assert!((a - Vector3::new(0.0, 0.0, 0.3)).norm() < 1e-12);
    // Obstacle falling onto the robot: up is useless, the robot's own sideways velocity wins.
    let falling = rotate_repulsive(
        &Vector3::new(0.0, 0.0, 0.2),
        &Vector3::new(0.0, 0.0, 2.0),
        1.0,
        &Vector3::new(0.0, 0.3, 0.1),
    );
    assert!(
        (falling - Vector3::new(0.0, 0.2, 0.0)).norm() < 1e-12,
        "{falling}"
    );
    // Obstacle moving straight down onto the robot (r̂ = up): up is useless, x is chosen.
    let up = rotate_repulsive(
        &Vector3::new(0.0, 0.0, 0.2),
        &Vector3::new(0.0, 0.0, 2.0),
        1.0,
        &Vector3::zeros(),
    );
    assert!((up - Vector3::new(0.2, 0.0, 0.0)).norm() < 1e-12);
    // Bit-identical on repetition.
    assert_eq!(a, rotate_repulsive(&r, &o, 0.5, &Vector3::zeros()));
}

#[test]
fn degenerate_inputs_pass_through() {
    let r = Vector3::new(0.1, 0.2, 0.0);
    assert_eq!(
        rotate_repulsive(&r, &Vector3::zeros(), 1.0, &Vector3::zeros()),
        r
    );
    assert_eq!(
        rotate_repulsive(
            &r,
            &Vector3::new(f64::NAN, 0.0, 0.0),
            1.0,
            &Vector3::zeros()
        ),
        r
    );
    assert_eq!(
        rotate_repulsive(&Vector3::zeros(), &r, 1.0, &Vector3::zeros()),
        Vector3::zeros()
    );
}

fn params() -> ObstacleVelocityParams {
    ObstacleVelocityParams {
        filter_time_constant_s: 0.05,
        jump_gate_m: 0.1,
        max_gap_ns: 100_000_000,
    }
}

#[test]
fn estimator_converges_to_a_constant_velocity() {
    let mut est = ObstacleVelocityEstimator::new(params());
    let v = Vector3::new(0.6, -0.3, 0.1);
    let period_ns = 33_333_333u64;
    let mut last = None;
    for i in 0..60u64 {
        let t_s = (i * period_ns) as f64 * 1e-9;
        let p = Point3::new(0.5, 0.2, 0.4) + v * t_s;
        last = est.update(i * period_ns, Some(&p));
        if i == 0 {
            assert!(last.is_none());
        }
    }
    assert!((last.unwrap() - v).norm() < 1e-6);
}

#[test]
fn estimator_low_pass_matches_the_first_order_response() {
    // A step from rest to 1 m/s along x: after the first difference the filter output is
    // 1 − (1 − β)^n with β = Δt/(τ + Δt).
    let mut est = ObstacleVelocityEstimator::new(params());
    let dt_ns = 10_000_000u64;
    est.update(0, Some(&Point3::origin()));
    est.update(dt_ns, Some(&Point3::origin())); // velocity 0
    let beta = 0.01 / (0.05 + 0.01);
    let mut x = 0.0;
    for n in 1..=10 {
        x += 0.01;
        let got = est
            .update((n + 1) * dt_ns, Some(&Point3::new(x, 0.0, 0.0)))
            .unwrap();
        let want = 1.0 - (1.0f64 - beta).powi(n as i32);
        assert!((got.x - want).abs() < 1e-9, "{} vs {want}", got.x);
    }
}

#[test]
fn estimator_resets_on_gaps_jumps_and_missing_points() {
    let mut est = ObstacleVelocityEstimator::new(params());
    est.update(0, Some(&Point3::origin()));
    assert!(est
        .update(10_000_000, Some(&Point3::new(0.01, 0.0, 0.0)))
        .is_some());
    // A jump beyond the gate: another obstacle.
    assert!(est
        .update(20_000_000, Some(&Point3::new(0.5, 0.0, 0.0)))
        .is_none());
    assert!(est
        .update(30_000_000, Some(&Point3::new(0.51, 0.0, 0.0)))
        .is_some());
    // A gap longer than max_gap_ns.
    assert!(est
        .update(300_000_000, Some(&Point3::new(0.52, 0.0, 0.0)))
        .is_none());
    assert!(est
        .update(310_000_000, Some(&Point3::new(0.53, 0.0, 0.0)))
        .is_some());
    // No closest point.
    assert!(est.update(320_000_000, None).is_none());
    assert!(est
        .update(330_000_000, Some(&Point3::new(0.53, 0.0, 0.0)))
        .is_none());
    // Non-finite input.
    assert!(est
        .update(340_000_000, Some(&Point3::new(f64::NAN, 0.0, 0.0)))
        .is_none());
}

#[test]
fn nearly_head_on_uses_the_deterministic_normal() {
    // 10° off head-on: the noisy residual is not trusted; world up decides, also against a
    // sideways own velocity.
    let a = 10f64.to_radians();
    let r = Vector3::new(a.cos(), a.sin(), 0.0) * 0.4;
    let o = Vector3::new(1.5, 0.0, 0.0);
    let out = rotate_repulsive(&r, &o, 1.0, &Vector3::new(0.0, 0.3, 0.0));
    assert!((out - Vector3::new(0.0, 0.0, 0.4)).norm() < 1e-12, "{out}");
    // Without an own velocity: the same.
    let up = rotate_repulsive(&r, &o, 1.0, &Vector3::zeros());
    assert!((up - Vector3::new(0.0, 0.0, 0.4)).norm() < 1e-12, "{up}");
}

/// Regression: the head-on branch turned the head-on normal by the angle computed for the
/// residual normal, and switched normals at `HEAD_ON_SIN`: the result jumped by up to ~40°
/// (s ≈ 0) and up to 180° (s = 1, residual opposite to world up) as r̂ crossed the threshold.
/// Sweep the angle between r̂ and ô from 8° to 32° (through both edges of the blend band) in
/// steps of 0.001°: neighbouring results differ by less than 1°.
#[test]
fn the_result_is_continuous_across_the_head_on_threshold() {
    let o = Vector3::new(1.2, 0.0, 0.0);
    let step = 0.001f64.to_radians();
    // (s, direction of the residual around ô): opposite to world up, orthogonal to it, between.
    let cases = [
        (0.02, -90.0),
        (0.5, -90.0),
        (0.9, -90.0),
        (0.5, 0.0),
        (1.0, 0.0),
        (0.7, 135.0),
        (1.0, 60.0),
    ];
    for (s, beta_deg) in cases {
        let beta = f64::to_radians(beta_deg);
        let at = |a: f64| {
            let r = Vector3::new(a.cos(), a.sin() * beta.cos(), a.sin() * beta.sin()) * 0.4;
            rotate_repulsive(&r, &o, o.norm() / s, &Vector3::zeros())
        };
        let (from, to) = (8f64.to_radians(), 32f64.to_radians());
        assert!(from.sin() < ca_depth::HEAD_ON_BLEND_SIN && to.sin() > HEAD_ON_SIN);
        let mut prev = at(from);
        let mut worst: f64 = 0.0;
        let mut a = from;
        while a < to {
            a += step;
            let out = at(a);
            assert!((out.norm() - 0.4).abs() < 1e-12);
            let turn = unit(out)
                .dot(&unit(prev))
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees();
            worst = worst.max(turn);
            prev = out;
        }
        assert!(
            worst < 1.0,
            "s = {s}, residual at {beta_deg}°: a step of {worst}°"
        );
    }
}
