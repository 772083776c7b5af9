//! FK, Jacobians, DLS and null space of `models/lwr4.urdf`, against independent oracles
//! (published link lengths, finite differences, SVD identities).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use ca_kin::{
    dls_inverse_6x7, dls_inverse_6x7_with_info, null_space_projector, DampingParams, LinkPoses,
    Matrix6x7, DOF,
};
use nalgebra::{Isometry3, Matrix6, Point3, Vector6};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn fk(chain: &ca_kin::Chain, q: &[f64; DOF]) -> LinkPoses {
    let mut poses = LinkPoses::new(chain);
    chain.forward(q, &mut poses);
    poses
}

/// Central-difference tool Jacobian: position rows from the tool origin, orientation rows
/// from the rotation vector of R(q + h·e_j)·R(q − h·e_j)ᵀ.
fn finite_difference_tool_jacobian(chain: &ca_kin::Chain, q: &[f64; DOF]) -> Matrix6x7<f64> {
    let h = 1e-6;
    let mut jac = Matrix6x7::zeros();
    for j in 0..DOF {
        let (mut qp, mut qm) = (*q, *q);
        qp[j] += h;
        qm[j] -= h;
        let (tp, tm) = (
            *fk(chain, &qp).world_from_tool(),
            *fk(chain, &qm).world_from_tool(),
        );
        let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
        let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&v);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&w);
    }
    jac
}

#[test]
fn flange_at_q_zero_is_the_summed_link_lengths_above_the_base() {
    let chain = common::lwr4();
    let poses = fk(&chain, &[0.0; DOF]);
    // SPEC §4: 0.11 + 0.2005 + 0.20 + 0.20 + 0.20 + 0.19 + 0.078 = 1.1785 m.
    let flange = chain.link_index("lwr_link_7").unwrap();
    let expected = Isometry3::translation(0.0, 0.0, 1.1785);
    assert!((poses.world_from_link(flange).to_matrix() - expected.to_matrix()).norm() < 1e-12);
    assert!((poses.world_from_tool().to_matrix() - expected.to_matrix()).norm() < 1e-12);
    // A2 at 0.3105 m, A4 (elbow) 0.40 m above, A6 0.39 m above that.
    for (link, z) in [
        ("lwr_link_2", 0.3105),
        ("lwr_link_4", 0.7105),
        ("lwr_link_6", 1.1005),
    ] {
        let i = chain.link_index(link).unwrap();
        assert!(
            (poses.world_from_link(i).translation.z - z).abs() < 1e-12,
            "{link}"
        );
    }
}

#[test]
fn model_has_the_published_limits() {
    let chain = common::lwr4();
    assert_eq!(chain.tip_link(), "lwr_tool");
    let deg = |d: f64| d.to_radians();
    let max = [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0].map(deg);
    let vel = [110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0].map(deg);
    for j in 0..DOF {
        assert!((chain.position_max_rad()[j] - max[j]).abs() < 1e-9);
        assert!((chain.position_min_rad()[j] + max[j]).abs() < 1e-9);
        assert!((chain.max_velocity_rad_s()[j] - vel[j]).abs() < 1e-9);
    }
    assert_eq!(
        chain.max_effort_nm(),
        [176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0]
    );
}

#[test]
fn elbow_bends_about_minus_y_for_a_positive_a2_angle() {
    // Axis of A2 is −y: a positive q2 tips the arm towards −x (right-hand rule).
    let chain = common::lwr4();
    let poses = fk(
        &chain,
        &[0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    let tool = poses.world_from_tool().translation.vector;
    assert!((tool.x + (1.1785 - 0.3105)).abs() < 1e-12, "{tool}");
    assert!((tool.z - 0.3105).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn tool_jacobian_equals_finite_differences_of_fk(seed in any::<u64>()) {
        let chain = common::lwr4();
        let q = common::random_q(&chain, &mut ChaCha8Rng::seed_from_u64(seed));
        let analytic = chain.tool_jacobian(&fk(&chain, &q));
        let numeric = finite_difference_tool_jacobian(&chain, &q);
        prop_assert!((analytic - numeric).amax() < 1e-7, "{analytic} vs {numeric}");
    }

    #[test]
    fn point_jacobian_equals_finite_differences_of_fk(
        seed in any::<u64>(),
        link in 0usize..9,
        offset in prop::array::uniform3(-0.2f64..0.2),
    ) {
        let chain = common::lwr4();
        let q = common::random_q(&chain, &mut ChaCha8Rng::seed_from_u64(seed));
        let p = Point3::from(offset);
        let analytic = chain.point_jacobian(&fk(&chain, &q), link, &p);
        let h = 1e-6;
        for j in 0..DOF {
            let (mut qp, mut qm) = (q, q);
            qp[j] += h;
            qm[j] -= h;
            let d = (fk(&chain, &qp).world_from_link(link) * p
                - fk(&chain, &qm).world_from_link(link) * p) / (2.0 * h);
            prop_assert!((analytic.column(j) - d).amax() < 1e-7, "joint {j}");
        }
    }

    #[test]
    fn null_space_annihilates_the_task_at_regular_configurations(seed in any::<u64>()) {
        let chain = common::lwr4();
        let q = common::random_q(&chain, &mut ChaCha8Rng::seed_from_u64(seed));
        let jac = chain.tool_jacobian(&fk(&chain, &q));
        let damping = DampingParams::default();
        let (pinv, info) = dls_inverse_6x7_with_info(&jac, &damping);
        prop_assume!(info.sigma_min > damping.epsilon);
        prop_assert_eq!(info.lambda, 0.0);
        let null = null_space_projector(&jac, &pinv);
        prop_assert!((null * pinv).amax() < 1e-9);
        prop_assert!((jac * null).amax() < 1e-9);
        prop_assert!((null * null - null).amax() < 1e-9, "idempotent");
        prop_assert!((jac * pinv - Matrix6::identity()).amax() < 1e-9);
    }

    #[test]
    fn dls_inverse_reproduces_a_feasible_task_velocity(
        seed in any::<u64>(),
        task in prop::array::uniform6(-0.3f64..0.3),
    ) {
        let chain = common::lwr4();
        let q = common::random_q(&chain, &mut ChaCha8Rng::seed_from_u64(seed));
        let jac = chain.tool_jacobian(&fk(&chain, &q));
        let damping = DampingParams::default();
        let (pinv, info) = dls_inverse_6x7_with_info(&jac, &damping);
        prop_assume!(info.sigma_min > damping.epsilon);
        let xdot = Vector6::from(task);
        prop_assert!((jac * (pinv * xdot) - xdot).norm() < 1e-9);
        // Minimum norm: no solution of J q̇ = ẋ is shorter (the SVD oracle: J⁺ = V Σ⁻¹ Uᵀ).
        let svd = jac.svd(true, true);
        let reference = svd.solve(&xdot, 1e-12).unwrap();
        prop_assert!((pinv * xdot - reference).norm() < 1e-9);
    }
}

#[test]
fn dls_inverse_stays_bounded_at_a_singular_configuration() {
    let chain = common::lwr4();
    // q = 0: arm stretched straight up, A1 A3 A5 A7 coaxial → rank 4 (SVD shows it).
    let jac = chain.tool_jacobian(&fk(&chain, &[0.0; DOF]));
    let damping = DampingParams::default();
    let (pinv, info) = dls_inverse_6x7_with_info(&jac, &damping);
    assert!(
        info.sigma_min < 1e-12,
        "q = 0 is singular, sigma_min {}",
        info.sigma_min
    );
    assert!((info.lambda - damping.lambda_max).abs() < 1e-9);
    assert!(pinv.iter().all(|v| v.is_finite()));
    // σ/(σ² + λ²) ≤ 1/(2λ): the spectral norm is bounded by 1/(2 λ_max).
    let bound = 1.0 / (2.0 * damping.lambda_max);
    assert!(pinv.svd(false, false).singular_values.max() <= bound + 1e-12);
    // Approaching a singularity (the elbow straightening, A4 → 0): the damped inverse stays
    // within 1/(2λ) whenever damping is active, and below 1/σ_min otherwise.
    for q4 in [0.5, 1e-1, 1e-2, 1e-4, 1e-6] {
        let q = [0.0, 0.4, 0.0, q4, 0.0, 0.3, 0.0];
        let jac = chain.tool_jacobian(&fk(&chain, &q));
        let (pinv, info) = dls_inverse_6x7_with_info(&jac, &damping);
        assert!(pinv.iter().all(|v| v.is_finite()));
        let norm = pinv.svd(false, false).singular_values.max();
        let bound = if info.lambda > 0.0 {
            0.5 / info.lambda
        } else {
            1.0 / info.sigma_min
        };
        assert!(norm <= bound + 1e-9, "q4 = {q4}: {norm} > {bound}");
    }
}

#[test]
fn damping_is_zero_above_epsilon_and_grows_to_lambda_max() {
    let d = DampingParams {
        lambda_max: 0.2,
        epsilon: 0.1,
    };
    assert_eq!(d.lambda_squared(0.1), 0.0);
    assert_eq!(d.lambda_squared(0.5), 0.0);
    assert!((d.lambda_squared(0.0) - 0.04).abs() < 1e-15);
    assert!((d.lambda_squared(0.05) - 0.75 * 0.04).abs() < 1e-15);
}

#[test]
fn non_finite_jacobian_gives_no_motion_instead_of_nan() {
    let mut jac = Matrix6x7::<f64>::zeros();
    jac[(2, 3)] = f64::NAN;
    let (pinv, info) = dls_inverse_6x7_with_info(&jac, &DampingParams::default());
    assert!(!info.ok);
    assert_eq!(pinv, nalgebra::SMatrix::<f64, 7, 6>::zeros());
    // All-zero Jacobian: finite, zero.
    let pinv = dls_inverse_6x7(&Matrix6x7::zeros(), &DampingParams::default());
    assert!(pinv.iter().all(|v| *v == 0.0));
}
