//! Our own time-optimal jerk-limited stop of one joint, in closed form.
//!
//! Used for the position-limit check (how far a joint travels if it starts braking now), the
//! analytic stop-time bound, and the safe stop when the backend fails. Independent of Ruckig.

/// One constant-jerk phase of a stop profile.
#[derive(Debug, Clone, Copy, Default)]
struct Phase {
    jerk_rad_s3: f64,
    duration_s: f64,
}

/// The time-optimal stop of one joint from velocity v and acceleration a to rest, with
/// |q̈| ≤ A and |q⃛| ≤ J: at most three constant-jerk phases.
///
/// Let v₀ = v + a·|a|/(2J), the velocity once the acceleration is driven to zero as fast as
/// possible; its sign s is the braking direction. Mirror to s = +1 (v ← s·v, a ← s·a). Then
/// the stop is: jerk −J until the acceleration is −aₚ, hold −aₚ for T₂, jerk +J to zero, with
/// aₚ = √(J·v + a²/2) and T₂ = 0 if that is ≤ A, else aₚ = A and
/// T₂ = (v + a²/(2J) − A²/J)/A. Phase durations: (a + aₚ)/J, T₂, aₚ/J. (Velocity balance:
/// (a² − aₚ²)/(2J) − aₚ·T₂ − aₚ²/(2J) = −v.) If |a| > A (an infeasible start) A is raised to
/// |a| so the profile stays defined.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BrakeProfile {
    phases: [Phase; 3],
}

/// State (position rad, velocity rad/s, acceleration rad/s²) after `t_s` at constant jerk.
fn integrate(state: (f64, f64, f64), jerk: f64, t_s: f64) -> (f64, f64, f64) {
    let (p, v, a) = state;
    let t2 = t_s * t_s;
    (
        p + v * t_s + 0.5 * a * t2 + jerk * t2 * t_s / 6.0,
        v + a * t_s + 0.5 * jerk * t2,
        a + jerk * t_s,
    )
}

impl BrakeProfile {
    /// Stop profile from velocity `v` (rad/s) and acceleration `a` (rad/s²) under bounds
    /// `max_acc` (rad/s²) and `max_jerk` (rad/s³), both finite and > 0.
    pub(crate) fn new(v: f64, a: f64, max_acc: f64, max_jerk: f64) -> Self {
        let j = max_jerk;
        let a_lim = max_acc.max(a.abs());
        let v0 = v + a * a.abs() / (2.0 * j);
        let s = if v0 >= 0.0 { 1.0 } else { -1.0 };
        let (vm, am) = (s * v, s * a);
        let peak_free = (j * vm + 0.5 * am * am).max(0.0).sqrt();
        let (peak, hold_s) = if peak_free <= a_lim {
            (peak_free, 0.0)
        } else {
            (
                a_lim,
                ((vm + am * am / (2.0 * j)) - a_lim * a_lim / j) / a_lim,
            )
        };
        Self {
            phases: [
                Phase {
                    jerk_rad_s3: -s * j,
                    duration_s: ((am + peak) / j).max(0.0),
                },
                Phase {
                    jerk_rad_s3: 0.0,
                    duration_s: hold_s.max(0.0),
                },
                Phase {
                    jerk_rad_s3: s * j,
                    duration_s: peak / j,
                },
            ],
        }
    }

    /// Total stop time, s.
    pub(crate) fn duration_s(&self) -> f64 {
        self.phases.iter().map(|p| p.duration_s).sum()
    }

    /// State after following the stop for `dt_s` from `(p, v, a)`; at rest once it is over.
    pub(crate) fn sample(&self, state: (f64, f64, f64), dt_s: f64) -> (f64, f64, f64) {
        let mut state = state;
        let mut left_s = dt_s;
        for phase in &self.phases {
            let t = left_s.min(phase.duration_s);
            state = integrate(state, phase.jerk_rad_s3, t);
            left_s -= t;
            if left_s <= 0.0 {
                return state;
            }
        }
        // The profile is over: at rest (removes round-off of order 1e-16).
        (state.0, 0.0, 0.0)
    }

    /// Largest and smallest displacement (rad) from the start position while stopping from
    /// velocity `v` and acceleration `a`: (max ≥ 0, min ≤ 0). Exact up to round-off: checks
    /// each phase's end and every point where the velocity changes sign.
    pub(crate) fn excursion(&self, v: f64, a: f64) -> (f64, f64) {
        let mut state = (0.0, v, a);
        let (mut hi, mut lo) = (0.0f64, 0.0f64);
        for phase in &self.phases {
            let (j, t_end) = (phase.jerk_rad_s3, phase.duration_s);
            let (_, v0, a0) = state;
            // Roots of v0 + a0·t + j·t²/2 = 0 inside the phase.
            let mut roots = [f64::NAN; 2];
            if j != 0.0 {
                let disc = a0 * a0 - 2.0 * j * v0;
                if disc >= 0.0 {
                    let r = disc.sqrt();
                    roots = [(-a0 + r) / j, (-a0 - r) / j];
                }
            } else if a0 != 0.0 {
                roots[0] = -v0 / a0;
            }
            for t in roots {
                if t > 0.0 && t < t_end {
                    let p = integrate(state, j, t).0;
                    hi = hi.max(p);
                    lo = lo.min(p);
                }
            }
            state = integrate(state, j, t_end);
            hi = hi.max(state.0);
            lo = lo.min(state.0);
        }
        (hi, lo)
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::needless_range_loop
    )]
    use super::*;

    /// Brute force oracle: the profile integrated with fine explicit steps.
    fn simulate(v: f64, a: f64, max_acc: f64, max_jerk: f64) -> (f64, f64, f64, f64) {
        let profile = BrakeProfile::new(v, a, max_acc, max_jerk);
        let dt = 1e-5;
        let (mut hi, mut lo) = (0.0f64, 0.0f64);
        let mut t = 0.0;
        while t < profile.duration_s() + dt {
            let p = profile.sample((0.0, v, a), t).0;
            hi = hi.max(p);
            lo = lo.min(p);
            t += dt;
        }
        // End state without the final snap to rest: integrate the phases exactly.
        let mut end = (0.0, v, a);
        for phase in &profile.phases {
            end = integrate(end, phase.jerk_rad_s3, phase.duration_s);
        }
        (hi, lo, end.1, end.2)
    }

    #[test]
    fn stop_from_cruise_matches_closed_form_distance() {
        // Trapezoidal case: v = 2, A = 5, J = 50: d = v²/(2A) + vA/(2J) = 0.4 + 0.1.
        let p = BrakeProfile::new(2.0, 0.0, 5.0, 50.0);
        let (hi, lo) = p.excursion(2.0, 0.0);
        assert!((hi - 0.5).abs() < 1e-12, "{hi}");
        assert_eq!(lo, 0.0);
        assert!((p.duration_s() - (2.0 / 5.0 + 5.0 / 50.0)).abs() < 1e-12);
        // Triangular case: v = 0.1, A = 5, J = 50: d = v·√(v/J).
        let p = BrakeProfile::new(0.1, 0.0, 5.0, 50.0);
        let (hi, _) = p.excursion(0.1, 0.0);
        assert!((hi - 0.1 * (0.1f64 / 50.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn stop_ends_at_rest_and_excursion_matches_simulation() {
        let cases = [
            (1.0, 2.0),
            (1.0, -3.0),
            (0.01, -3.0), // decelerating too hard: overshoots and reverses
            (-0.5, 4.0),  // moving back but accelerating forward
            (-1.5, -1.0),
            (0.0, 0.0),
        ];
        for (v, a) in cases {
            let (hi, lo, v_end, a_end) = simulate(v, a, 5.0, 40.0);
            let (hi_exact, lo_exact) = BrakeProfile::new(v, a, 5.0, 40.0).excursion(v, a);
            assert!(
                v_end.abs() < 1e-9 && a_end.abs() < 1e-9,
                "{v} {a}: {v_end} {a_end}"
            );
            assert!(
                (hi - hi_exact).abs() < 1e-6 && (lo - lo_exact).abs() < 1e-6,
                "{v} {a}"
            );
        }
    }

    #[test]
    fn replanning_every_cycle_follows_the_same_stop() {
        // Principle of optimality, which the stage's position guard relies on.
        let (v, a, max_acc, max_jerk, dt) = (1.3, 1.0, 4.0, 30.0, 1e-3);
        let once = BrakeProfile::new(v, a, max_acc, max_jerk);
        let mut state = (0.0, v, a);
        let mut t = 0.0;
        while t < once.duration_s() + 2.0 * dt {
            state = BrakeProfile::new(state.1, state.2, max_acc, max_jerk).sample(state, dt);
            t += dt;
            let expected = once.sample((0.0, v, a), t);
            assert!((state.0 - expected.0).abs() < 1e-9, "t = {t}");
            assert!((state.1 - expected.1).abs() < 1e-9, "t = {t}");
        }
        assert_eq!((state.1, state.2), (0.0, 0.0));
    }
}
