#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;

const FRAME_NS: u64 = 33_333_333;
const PERIOD_NS: u64 = 1_000_000;

fn limits() -> JointLimits {
    JointLimits {
        max_velocity_rad_s: [2.0; 7],
        max_acceleration_rad_s2: [6.0; 7],
        max_jerk_rad_s3: [60.0; 7],
        position_min_rad: [-3.0; 7],
        position_max_rad: [3.0; 7],
    }
}

/// A point whose velocity is q̇[0..3] (J = [I₃ | 0]).
fn jacobian() -> Matrix3x7<f64> {
    let mut j = Matrix3x7::zeros();
    j[(0, 0)] = 1.0;
    j[(1, 1)] = 1.0;
    j[(2, 2)] = 1.0;
    j
}

fn ssm(mode: SafetyMode) -> Ssm {
    let config = SafetyConfig {
        enabled: true,
        mode,
        ..SafetyConfig::default()
    };
    Ssm::new(
        &config,
        DepthUncertainty::default(),
        FRAME_NS,
        PERIOD_NS,
        300.0,
    )
}

/// An obstacle point 1 m further along +x from a point at (0, 0, 2) in the camera frame.
fn obstacle(separation_m: f64) -> PointResult {
    PointResult {
        min_distance_m: Some(separation_m),
        closest_in_world: Point3::new(1.0, 0.0, 2.0),
        ..PointResult::default()
    }
}

#[test]
fn protective_separation_matches_the_hand_computed_formula() {
    // T_r = 2·33.333333 ms + 1 ms; Z_d(2 m) = 3·(0.0012 + 0.0019·1.6²) + 2²/(8·575.8·0.075).
    let t_r = reaction_time_s(FRAME_NS, PERIOD_NS, 0.0);
    assert!((t_r - 0.067_666_666).abs() < 1e-12, "{t_r}");
    let z_d = DepthUncertainty::default().at_depth_m(2.0);
    assert!((z_d - 0.029_770_094_245_687).abs() < 1e-12, "{z_d}");
    assert!((intrusion_distance_m(40.0) - 0.208).abs() < 1e-15);
    let terms = SsmTerms {
        human_speed_m_s: 1.6,
        reaction_time_s: t_r,
        stop_time_s: 0.2,
        stop_distance_m: 0.05,
        intrusion_m: 0.208,
        sensor_uncertainty_m: z_d,
        robot_uncertainty_m: 0.01,
    };
    // 1.6·(T_r + 0.2) + 0.5·T_r + 0.05 + 0.208 + Z_d + 0.01, by hand: 0.759870093 m.
    assert!((terms.protective_separation_m(0.5) - 0.759_870_092_845_687).abs() < 1e-12);
    // Moving away adds nothing; the allowed speed solves S_p(v) = separation.
    let s0 = terms.protective_separation_m(0.0);
    assert_eq!(terms.protective_separation_m(-1.0), s0);
    let v = terms.allowed_speed_m_s(0.759_870_092_845_687);
    assert!((v - 0.5).abs() < 1e-9, "{v}");
    assert_eq!(terms.allowed_speed_m_s(s0 - 0.01), 0.0);
}

#[test]
fn stop_distance_is_the_brake_excursion_through_the_jacobian() {
    // One joint at 1 rad/s, A = 6, J = 60: trapezoidal stop, d = v²/2A + vA/2J = 0.1333 rad
    // in v/A + A/J = 0.2667 s; a Jacobian column of 0.5 m/rad → S_s = 0.0667 m.
    let mut stage = JointSample::at_rest([0.0; 7]);
    stage.velocity_rad_s[3] = 1.0;
    let stop = joint_stop_bound(&limits(), &stage);
    assert!(
        (stop.time_s - 0.266_666_666_666_666_7).abs() < 1e-12,
        "{}",
        stop.time_s
    );
    assert!((stop.distance_rad[3] - 0.133_333_333_333_333_3).abs() < 1e-12);
    let mut j = Matrix3x7::zeros();
    j[(1, 3)] = 0.3;
    j[(2, 3)] = 0.4;
    assert!((stop_distance_bound_m(&j, &stop) - 0.066_666_666_666_666_7).abs() < 1e-12);
}

#[test]
fn avoid_caps_the_approach_and_never_the_escape() {
    let mut s = ssm(SafetyMode::Avoid);
    let t_r = s.reaction_time_s();
    let at_rest = JointSample::at_rest([0.0; 7]);
    let center = [Point3::new(0.0, 0.0, 2.0)];
    let jac = [jacobian()];
    // Separation with 0.1 m/s of allowed approach: S_p(0) + 0.1·T_r (arm at rest: T_s = S_s = 0).
    let s_p0 = 1.6 * t_r + 0.208 + DepthUncertainty::default().at_depth_m(2.0) + 0.01;
    let separation = s_p0 + 0.1 * t_r;
    assert!(!s.evaluate(
        0,
        &[obstacle(separation)],
        &center,
        &jac,
        &at_rest,
        &limits()
    ));
    let p = s.points()[0];
    assert!((p.protective_separation_m - s_p0).abs() < 1e-12);
    assert!(
        (p.allowed_speed_m_s - 0.1).abs() < 1e-9,
        "{}",
        p.allowed_speed_m_s
    );

    // Toward the obstacle at 0.5 m/s with 0.2 m/s sideways: capped to 0.1, sideways kept.
    let capped = s.cap_approach([0.5, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0], &jac);
    assert!(
        (capped[0] - 0.1).abs() < 1e-9 && (capped[1] - 0.2).abs() < 1e-12,
        "{capped:?}"
    );
    assert_eq!(s.state(), SafetyState::Reduced);
    // Away from it at 0.5 m/s: untouched.
    s.evaluate(
        1,
        &[obstacle(separation)],
        &center,
        &jac,
        &at_rest,
        &limits(),
    );
    let escape = [-0.5, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(s.cap_approach(escape, &jac), escape);
    assert_eq!(s.state(), SafetyState::Monitoring);

    // Below S_p(0): no approach at all, escape still free.
    s.evaluate(
        2,
        &[obstacle(s_p0 - 0.05)],
        &center,
        &jac,
        &at_rest,
        &limits(),
    );
    let capped = s.cap_approach([0.5, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0], &jac);
    assert!(
        capped[0].abs() < 1e-9 && (capped[2] - 0.3).abs() < 1e-12,
        "{capped:?}"
    );
    assert_eq!(s.cap_approach(escape, &jac), escape);
}

#[test]
fn stop_mode_holds_until_clear_for_the_resume_time() {
    let mut s = ssm(SafetyMode::Stop);
    let at_rest = JointSample::at_rest([0.0; 7]);
    let (center, jac) = ([Point3::new(0.0, 0.0, 2.0)], [jacobian()]);
    let near = [obstacle(0.2)];
    let far = [obstacle(0.39)];
    let ms = 1_000_000;
    assert!(!s.evaluate(0, &far, &center, &jac, &at_rest, &limits()));
    assert!(s.evaluate(10 * ms, &near, &center, &jac, &at_rest, &limits()));
    assert_eq!(s.state(), SafetyState::ProtectiveStop);
    // Clear from 20 ms: still held until 320 ms.
    assert!(s.evaluate(20 * ms, &far, &center, &jac, &at_rest, &limits()));
    assert!(s.evaluate(319 * ms, &far, &center, &jac, &at_rest, &limits()));
    assert!(!s.evaluate(320 * ms, &far, &center, &jac, &at_rest, &limits()));
    assert_eq!(s.protective_stops(), 1);
    // Mode stop never reshapes the velocity.
    let q_dot = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    s.evaluate(321 * ms, &near, &center, &jac, &at_rest, &limits());
    assert_eq!(s.cap_approach(q_dot, &jac), q_dot);
    assert_eq!(s.protective_stops(), 2);
}

#[test]
fn off_or_nothing_in_range_never_limits() {
    let config = SafetyConfig::default();
    let mut off = Ssm::new(
        &config,
        DepthUncertainty::default(),
        FRAME_NS,
        PERIOD_NS,
        300.0,
    );
    let at_rest = JointSample::at_rest([0.0; 7]);
    let (center, jac) = ([Point3::new(0.0, 0.0, 2.0)], [jacobian()]);
    assert!(!off.evaluate(0, &[obstacle(0.0)], &center, &jac, &at_rest, &limits()));
    let q_dot = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(off.cap_approach(q_dot, &jac), q_dot);
    assert_eq!(off.state(), SafetyState::Off);
    let mut on = ssm(SafetyMode::Avoid);
    on.evaluate(
        0,
        &[PointResult::default()],
        &center,
        &jac,
        &at_rest,
        &limits(),
    );
    assert_eq!(on.cap_approach(q_dot, &jac), q_dot);
    assert_eq!(on.state(), SafetyState::Monitoring);
}

#[test]
fn a_moving_point_needs_more_separation() {
    // The same obstacle: the arm moving toward it at 0.5 m/s (joint 0 → +x) has S_p grown by
    // v_r·T_r plus the stop terms over the arm at rest.
    let mut s = ssm(SafetyMode::Avoid);
    let (center, jac) = ([Point3::new(0.0, 0.0, 2.0)], [jacobian()]);
    let at_rest = JointSample::at_rest([0.0; 7]);
    s.evaluate(0, &[obstacle(0.3)], &center, &jac, &at_rest, &limits());
    let rest = s.points()[0].protective_separation_m;
    let mut moving = at_rest;
    moving.velocity_rad_s[0] = 0.5;
    s.evaluate(1, &[obstacle(0.3)], &center, &jac, &moving, &limits());
    let p = s.points()[0];
    assert!((p.approach_speed_m_s - 0.5).abs() < 1e-12);
    let stop = joint_stop_bound(&limits(), &moving);
    let expected = rest + 0.5 * s.reaction_time_s() + 1.6 * stop.time_s + stop.distance_rad[0];
    assert!(
        (p.protective_separation_m - expected).abs() < 1e-12,
        "{p:?}"
    );
}

/// World position of the point `t` metres along link 2's z (the shoulder sphere's link
/// axis) at joints `q`, by forward kinematics: the oracle for the Jacobians below.
fn link2_axis_point(chain: &ca_kin::Chain, q: &[f64; 7], t: f64) -> Point3<f64> {
    let mut poses = ca_kin::LinkPoses::new(chain);
    chain.forward(q, &mut poses);
    let link = chain.link_index("lwr_link_2").unwrap();
    poses.world_from_link(link) * Point3::new(0.0, 0.0, t)
}

/// The shoulder sphere sits on the A1/A2 axes: turning A2 leaves its centre still while
/// the upper arm it covers tilts toward an obstacle beside it. Centres alone let that
/// through (the 75 ground-truth violations of the rush); the witness on the link axis
/// caps it, checked by forward kinematics, and the tilt away stays free.
#[test]
fn the_witness_caps_the_link_turning_about_a_still_centre() {
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = ca_kin::Chain::from_urdf_path(urdf.as_ref()).unwrap();
    let points = ca_kin::ControlPoints::new(&chain, &ca_kin::default_control_points()).unwrap();
    let n = points.len();
    let shoulder = points.names().iter().position(|s| s == "shoulder").unwrap();
    let q = [0.3, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0];
    let mut poses = ca_kin::LinkPoses::new(&chain);
    chain.forward(&q, &mut poses);
    let mut centres = vec![Point3::origin(); n];
    points.positions_in_world(&poses, &mut centres);
    let jacobians: Vec<_> = (0..n).map(|i| points.jacobian(&chain, &poses, i)).collect();
    let c = centres[shoulder];
    // The obstacle lies 0.06 m up the link axis and 0.3 m off it, on the side the upper
    // arm tilts to when A2 turns positive (found by forward kinematics).
    let eps = 1e-6;
    let mut q_tilted = q;
    q_tilted[1] += eps;
    let axis = (link2_axis_point(&chain, &q, 0.1) - c).normalize();
    let side = (link2_axis_point(&chain, &q_tilted, 0.06) - link2_axis_point(&chain, &q, 0.06))
        .normalize();
    assert!((jacobians[shoulder] * SVector::<f64, 7>::from(unit(1))).norm() < 1e-12);
    let closest = c + axis * 0.06 + side * 0.3;
    let mut obstacles = vec![PointResult::default(); n];
    obstacles[shoulder] = PointResult {
        min_distance_m: Some(0.2),
        closest_in_world: closest,
        ..PointResult::default()
    };
    let at_rest = JointSample::at_rest(q);
    let tilt = unit(1).map(|x| 0.5 * x);
    let toward = (closest - c).normalize();
    let approach = |q_dot: &[f64; 7]| {
        let mut q_next = q;
        for (x, v) in q_next.iter_mut().zip(q_dot) {
            *x += v * eps;
        }
        (link2_axis_point(&chain, &q_next, 0.06) - link2_axis_point(&chain, &q, 0.06)).dot(&toward)
            / eps
    };
    assert!(
        approach(&tilt) > 0.02,
        "the tilt approaches: {}",
        approach(&tilt)
    );

    // Centres only (no extent): the tilt passes.
    let mut centres_only = ssm(SafetyMode::Avoid);
    centres_only.evaluate(0, &obstacles, &centres, &jacobians, &at_rest, &limits());
    assert_eq!(centres_only.cap_approach(tilt, &jacobians), tilt);

    let mut s = ssm(SafetyMode::Avoid);
    s.update_extent(&chain, &poses, &points);
    s.evaluate(0, &obstacles, &centres, &jacobians, &at_rest, &limits());
    assert_eq!(s.points()[shoulder].allowed_speed_m_s, 0.0);
    let capped = s.cap_approach(tilt, &jacobians);
    assert!(
        approach(&capped) < 1e-6,
        "{capped:?}: {}",
        approach(&capped)
    );
    assert_eq!(s.state(), SafetyState::Reduced);
    let away = tilt.map(|x| -x);
    assert_eq!(s.cap_approach(away, &jacobians), away);
}

fn unit(j: usize) -> [f64; 7] {
    let mut e = [0.0; 7];
    e[j] = 1.0;
    e
}
