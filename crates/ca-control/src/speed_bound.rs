//! The Cartesian speed bound of every control point (issue 21) and its measurement.
//!
//! `control.max_point_speed_m_s` bounds the speed of every control point, whatever produced
//! the motion (task, repulsion, body constraints, null space, joint-space return, and the
//! trajectory stage's own smoothing). Where the bound bites, the whole joint velocity is
//! scaled by one factor, so every point keeps its direction of motion and only slows down.
//!
//! Where it is applied, and why there:
//! 1. On the desired joint velocity, after every term is summed ([`SpeedBound::scale_to`]):
//!    the speed of point i is ‖J_i q̇‖ with J_i its 3×7 position Jacobian at the measured
//!    joints, so the largest factor that keeps every point within a limit ℓ is
//!    min(1, ℓ / maxᵢ ‖J_i q̇‖): linear in q̇, exact for this cycle's configuration. The
//!    target is held to 97 % of the bound (controller.rs), room for steps 2 and 3.
//! 2. Inside the trajectory stage, Ruckig synchronises the joints (ca-traj `backend.rs`):
//!    a change of target then moves the joint velocity close to the line between the old
//!    and the new one, and the set of joint velocities that keep every point within the
//!    bound is convex, so that line stays inside. Unsynchronised, a fast joint arrived long
//!    before a slow one and the arm passed 23 % over the bound in the sweep scenario.
//! 3. On the stage's own motion, ahead of time ([`SpeedBound::stage_margin`]): its output
//!    cannot be changed in one cycle without breaking the jerk limit, and not clipped
//!    either (position and velocity must stay consistent), so it is watched instead. From
//!    the stage's state (v, a), each joint easing its acceleration to zero at full jerk
//!    ends at v̂ = v + a·|a| / (2·J), the least it can still reach; while the control
//!    points' speeds at v̂ pass the bound b, the target is lowered by (b / ŝ)⁸, so the
//!    stage brakes early. The stage keeps its joint limits underneath and stays
//!    jerk-limited: only its target changes.
//!
//! Together these keep every shipped scenario within the bound + 1.3 %, and every run of the
//! README's scenario table within + 2 % (`tests/scenarios.rs` checks + 2 % from the recorded
//! commands with the `k` crate's FK).
//! It is not a proof: the Jacobians change during a transition, and Ruckig's time
//! synchronisation is not a straight line when the target turns mid-transition.
//!
//! The summary's `max_control_point_speed_m_s` is measured independently of both, from the
//! measured joint positions: finite differences of the control points' positions by
//! forward kinematics ([`PointSpeedMeter`]).
//!
//! No allocation, no I/O, no panic.

use ca_kin::{Chain, ControlPoints, LinkPoses, Matrix3x7};
use nalgebra::{Point3, SVector};

use crate::perception::MAX_POINTS;

/// Point Jacobians of this cycle and the bound.
#[derive(Debug, Clone)]
pub struct SpeedBound {
    max_point_speed_m_s: f64,
    jacobians: [Matrix3x7<f64>; MAX_POINTS],
    n: usize,
}

impl SpeedBound {
    /// A bound of `max_point_speed_m_s` (> 0, checked by the config loader).
    pub fn new(max_point_speed_m_s: f64) -> Self {
        Self {
            max_point_speed_m_s,
            jacobians: [Matrix3x7::zeros(); MAX_POINTS],
            n: 0,
        }
    }

    /// The bound, m/s.
    pub fn max_point_speed_m_s(&self) -> f64 {
        self.max_point_speed_m_s
    }

    /// Takes the control points' Jacobians at `poses` (call once per cycle, after FK).
    pub fn update(&mut self, chain: &Chain, poses: &LinkPoses, points: &ControlPoints) {
        self.n = points.len().min(MAX_POINTS);
        for (i, j) in self.jacobians.iter_mut().enumerate().take(self.n) {
            *j = points.jacobian(chain, poses, i);
        }
    }

    /// This cycle's control-point Jacobians (3×7, world frame, m/rad).
    pub fn jacobians(&self) -> &[Matrix3x7<f64>] {
        &self.jacobians[..self.n]
    }

    /// Largest speed of any control point at joint velocity `q_dot`, m/s.
    pub fn max_speed_m_s(&self, q_dot: &[f64; 7]) -> f64 {
        let v = SVector::<f64, 7>::from(*q_dot);
        self.jacobians[..self.n]
            .iter()
            .map(|j| (j * v).norm())
            .fold(0.0, f64::max)
    }

    /// Scales `q_dot` by one factor so that no control point is faster than `limit_m_s`;
    /// returns the factor (1 when the bound does not bite; 0 for a non-finite speed).
    pub fn scale_to(&self, q_dot: &mut [f64; 7], limit_m_s: f64) -> f64 {
        let speed = self.max_speed_m_s(q_dot);
        let factor = if !speed.is_finite() {
            0.0
        } else if speed > limit_m_s {
            limit_m_s / speed
        } else {
            return 1.0;
        };
        for v in q_dot.iter_mut() {
            *v *= factor;
        }
        factor
    }

    /// Factor (≤ 1) for the stage's target: the bound over the largest point speed at the
    /// velocity the stage can still reach at the least from `velocity`/`acceleration`
    /// (each joint easing its acceleration to zero at its jerk limit, see the module docs).
    pub fn stage_margin(
        &self,
        velocity_rad_s: &[f64; 7],
        acceleration_rad_s2: &[f64; 7],
        max_jerk_rad_s3: &[f64; 7],
    ) -> f64 {
        let mut reach = [0.0; 7];
        for i in 0..7 {
            let a = acceleration_rad_s2[i];
            reach[i] = velocity_rad_s[i] + a * a.abs() / (2.0 * max_jerk_rad_s3[i]);
        }
        let speed = self.max_speed_m_s(&reach);
        if speed > self.max_point_speed_m_s {
            self.max_point_speed_m_s / speed
        } else if speed.is_finite() {
            1.0
        } else {
            0.0
        }
    }
}

/// Control-point speeds from the measured joints: the points' positions by forward
/// kinematics of each measured state, differenced over the control period.
#[derive(Debug, Clone)]
pub struct PointSpeedMeter {
    previous: [Point3<f64>; MAX_POINTS],
    have_previous: bool,
}

impl Default for PointSpeedMeter {
    fn default() -> Self {
        Self {
            previous: [Point3::origin(); MAX_POINTS],
            have_previous: false,
        }
    }
}

impl PointSpeedMeter {
    /// Takes the control points' positions of one measured state, `period_s` after the
    /// previous one, and returns the largest point speed since it, m/s (0 for the first).
    pub fn measure(&mut self, centers: &[Point3<f64>], period_s: f64) -> f64 {
        let n = centers.len().min(MAX_POINTS);
        let mut max_speed: f64 = 0.0;
        if self.have_previous && period_s > 0.0 {
            for (c, p) in centers[..n].iter().zip(&self.previous) {
                let speed = (c - p).norm() / period_s;
                if speed.is_finite() {
                    max_speed = max_speed.max(speed);
                }
            }
        }
        self.previous[..n].copy_from_slice(&centers[..n]);
        self.have_previous = true;
        max_speed
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use std::path::Path;

    use nalgebra::Vector3;

    use super::*;
    use crate::controller::{ControlInput, ControlOutput, Controller};
    use crate::settings::Settings as Config;

    const PERIOD_NS: u64 = 1_000_000;

    fn chain() -> Chain {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lwr4.urdf");
        Chain::from_urdf_path(&path).unwrap()
    }

    /// The control points' positions (default set, tool first) at every commanded state.
    struct Run {
        points: Vec<Vec<Point3<f64>>>,
    }

    impl Run {
        /// Largest speed of any control point over cycles `from..`, m/s.
        fn max_point_speed_m_s(&self, from: usize) -> f64 {
            let period_s = PERIOD_NS as f64 * 1e-9;
            self.points[from..]
                .windows(2)
                .flat_map(|w| w[1].iter().zip(&w[0]).map(|(a, b)| (a - b).norm()))
                .fold(0.0, f64::max)
                / period_s
        }

        /// The tool point's velocity from cycle `k - 1` to `k`, m/s.
        fn tool_velocity(&self, k: usize) -> Vector3<f64> {
            (self.points[k][0] - self.points[k - 1][0]) / (PERIOD_NS as f64 * 1e-9)
        }
    }

    /// Runs the controller on an ideal arm (measured = the previous command) for `cycles`,
    /// with the repulsive velocity `repulsion(k)` at the tool in cycle k.
    fn run(config: &Config, cycles: usize, repulsion: impl Fn(usize) -> Vector3<f64>) -> Run {
        let mut controller = Controller::new(config, chain()).unwrap();
        let fk = chain();
        let specs = crate::perception::control_point_specs(&config.perception).unwrap();
        let points = ControlPoints::new(&fk, &specs).unwrap();
        let mut poses = LinkPoses::new(&fk);
        let mut input = ControlInput {
            q_measured_rad: config.start_q_rad,
            repulsive_ee_in_world_m_s: Vector3::zeros(),
            repulsive_in_world_m_s: [Vector3::zeros(); MAX_POINTS],
            hold: false,
            now_ns: 0,
            obstacles: [crate::perception::PointResult::default(); MAX_POINTS],
        };
        let mut out = ControlOutput::default();
        let mut run = Run { points: Vec::new() };
        for k in 0..cycles {
            input.repulsive_ee_in_world_m_s = repulsion(k);
            input.repulsive_in_world_m_s[0] = repulsion(k);
            controller.update(&input, &mut out);
            input.q_measured_rad = out.command.position_rad;
            fk.forward(&out.command.position_rad, &mut poses);
            let mut centers = vec![Point3::origin(); points.len()];
            points.positions_in_world(&poses, &mut centers);
            run.points.push(centers);
        }
        run
    }

    fn config(max_point_speed_m_s: f64) -> Config {
        let mut c = Config::default();
        c.control.max_point_speed_m_s = max_point_speed_m_s;
        c
    }

    /// Issue 20: after an evasion, the joint-space return (q̇ = K_p·(q₀ − q), once nothing
    /// has repelled for 0.5 s and the 0.5 s blend is over) moves no control point faster
    /// than the task's speed limit. Unbounded, it ran the arm back at up to ~1.9 rad/s.
    #[test]
    fn the_joint_space_return_is_no_faster_than_the_task_anywhere_on_the_arm() {
        let c = config(10.0); // the overall bound out of the way
        let away = Vector3::new(0.0, 1.0, 0.3);
        let evasion = 1500;
        let r = run(
            &c,
            6000,
            |k| if k < evasion { away } else { Vector3::zeros() },
        );
        let displaced = (r.points[evasion][0] - r.points[0][0]).norm();
        assert!(
            displaced > 0.4,
            "the evasion moved the tool only {displaced} m"
        );
        // From the end of the blend (0.5 s + 0.5 s after the last repulsion) on; the stage
        // is jerk-limited, so allow it 0.1 s to follow the blend's end.
        let task = c.control.max_task_speed_m_s;
        let speed = r.max_point_speed_m_s(evasion + 1100);
        assert!(
            speed <= task * 1.02,
            "the return moved a control point at {speed} m/s (task limit {task} m/s)"
        );
        let back = (r.points[5999][0] - r.points[0][0]).norm();
        assert!(
            back < 0.01,
            "the tool is {back} m from its held pose at the end"
        );
    }

    /// Issue 21: with a bound of 0.25 m/s (ISO 10218 reduced speed) the evasion keeps its
    /// direction away from the obstacle, only slower than with the default bound.
    #[test]
    fn a_reduced_speed_bound_slows_the_evasion_but_keeps_it_away_from_the_obstacle() {
        let away = Vector3::new(0.0, 1.0, 0.0); // obstacle on the −y side of the tool
        let cycles = 800;
        let slow = run(&config(0.25), cycles, |_| away);
        let fast = run(&config(1.0), cycles, |_| away);
        let slow_speed = slow.max_point_speed_m_s(0);
        assert!(slow_speed <= 0.25 * 1.02, "{slow_speed} m/s");
        assert!(fast.max_point_speed_m_s(0) <= 1.02);
        for k in 50..cycles {
            let v = slow.tool_velocity(k);
            assert!(
                v.dot(&away) > 0.9 * v.norm() && v.norm() > 1e-3,
                "cycle {k}: the tool moves at {v:?}, not away along {away:?}"
            );
        }
        let gained = |r: &Run| (r.points[cycles - 1][0] - r.points[0][0]).dot(&away);
        let (g_slow, g_fast) = (gained(&slow), gained(&fast));
        assert!(
            g_slow > 0.05 && g_slow < 0.6 * g_fast,
            "moved away {g_slow} m with the bound 0.25 m/s, {g_fast} m with 1.0 m/s"
        );
    }

    /// Issue 20: where the joints' velocity limits bite, the whole joint velocity is scaled,
    /// so the tool still flees along the repulsion (per-joint clamping bent it).
    #[test]
    fn the_escape_keeps_its_direction_when_joint_velocity_limits_bite() {
        let mut c = config(10.0);
        c.trajectory.max_velocity_rad_s = vec![0.25; 7];
        let away = Vector3::new(0.0, 0.8, -0.6);
        let r = run(&c, 600, |_| 2.0 * away);
        for k in 100..600 {
            let v = r.tool_velocity(k);
            let cos = v.dot(&away) / (v.norm() * away.norm());
            assert!(cos > 0.97, "cycle {k}: tool velocity {v:?}, cos {cos}");
        }
    }

    #[test]
    fn scaling_keeps_the_direction_and_meets_the_bound() {
        let fk = chain();
        let specs = ca_kin::default_control_points();
        let points = ControlPoints::new(&fk, &specs).unwrap();
        let mut poses = LinkPoses::new(&fk);
        let q = Config::default().start_q_rad;
        fk.forward(&q, &mut poses);
        let mut bound = SpeedBound::new(0.5);
        bound.update(&fk, &poses, &points);
        let q_dot = [1.0, -0.5, 0.3, 0.8, -1.2, 0.4, 2.0];
        // Brute force: finite differences of the points' positions.
        let h = 1e-6;
        let mut q2 = q;
        for i in 0..7 {
            q2[i] += h * q_dot[i];
        }
        let mut poses2 = LinkPoses::new(&fk);
        fk.forward(&q2, &mut poses2);
        let mut a = vec![Point3::origin(); points.len()];
        let mut b = a.clone();
        points.positions_in_world(&poses, &mut a);
        points.positions_in_world(&poses2, &mut b);
        let brute = a
            .iter()
            .zip(&b)
            .map(|(p, r)| (r - p).norm() / h)
            .fold(0.0, f64::max);
        let speed = bound.max_speed_m_s(&q_dot);
        assert!((speed - brute).abs() < 1e-4 * brute, "{speed} vs {brute}");
        let mut scaled = q_dot;
        let factor = bound.scale_to(&mut scaled, 0.5);
        assert!((bound.max_speed_m_s(&scaled) - 0.5).abs() < 1e-12);
        for i in 0..7 {
            assert!((scaled[i] - factor * q_dot[i]).abs() < 1e-15);
        }
        let mut slow = [0.0; 7];
        slow[6] = 1e-3;
        assert_eq!(bound.scale_to(&mut slow, 0.5), 1.0);
    }
}
