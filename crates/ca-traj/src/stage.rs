//! The trajectory stage: target shaping, the backend, the position-limit guard, stops.

use crate::backend::{BackendStep, RuckigBackend};
use crate::brake::BrakeProfile;
use crate::error::TrajError;
use crate::limits::{max_speed_for_stop_distance, JointLimits, JointSample, DOF};

/// Distance (rad) the guard keeps from each position limit, so round-off in the backend's
/// integration (≈1e-12 rad) can never carry a joint onto the limit itself.
pub const POSITION_MARGIN_RAD: f64 = 1e-6;

/// Below these magnitudes a joint counts as at rest (rad/s, rad/s²).
const REST_VELOCITY_RAD_S: f64 = 1e-9;
const REST_ACCELERATION_RAD_S2: f64 = 1e-6;

/// What one [`TrajectoryStage::update`] did. Ours, not Ruckig's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Status {
    /// Moving toward the target velocity (or limited by a position limit).
    Working,
    /// Every joint is at its (scaled) target velocity with zero acceleration.
    Reached,
    /// A requested stop is in progress.
    Stopping,
    /// A requested stop is complete: at rest, holding position until `release_stop`.
    Stopped,
    /// A safe stop the caller did not request, caused by bad input or the backend.
    SafeStop {
        /// Why.
        cause: SafeStopCause,
        /// Every joint is at rest.
        at_rest: bool,
    },
}

/// Cause of a [`Status::SafeStop`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum SafeStopCause {
    /// The target held NaN or ±inf: this cycle brakes toward zero velocity (not latched;
    /// the next finite target resumes — latching is the caller's policy, SPEC §6).
    NonFiniteTarget,
    /// The backend (Ruckig) returned an error or a non-finite state. The stage brakes every
    /// joint with its own closed-form jerk-limited stop (latched until at rest) and then
    /// resumes with the backend. `code` is Ruckig's result code (0: non-finite output).
    Backend {
        /// Ruckig's `Result` code of the failure.
        code: i32,
    },
}

/// Jerk-limited joint-velocity execution with position-limit shaping (SPEC §5 steps 4–5).
///
/// Per cycle, in order:
/// 1. Target: NaN/inf or a requested stop → zero.
/// 2. Velocity and position-limit shaping (smooth layer): each joint's bound is its max
///    velocity and, toward each limit, [`max_speed_for_stop_distance`] of the remaining
///    distance (minus [`POSITION_MARGIN_RAD`]), so a cruising joint is slowed before it gets
///    near. Where a bound bites, the whole target vector is scaled by one factor (not each
///    joint clamped), so the commanded direction is kept.
/// 3. Ruckig, velocity interface, the joints phase-synchronised (time-synchronised where
///    the input is not collinear), so a change of target bends the direction as little as
///    Ruckig allows. `max_velocity` stays at the configured bound; speed is only ever
///    lowered through the target velocity.
/// 4. Position-limit guard (the guarantee): for each joint, the exact excursion of the
///    time-optimal jerk-limited stop (closed form, `BrakeProfile`) from the proposed next
///    state must stay within the limits minus the margin (or not exceed braking from the
///    current state, for a joint already outside). Otherwise that joint follows that stop
///    from the current state instead. By the principle of optimality the stop's own next
///    state passes the same test, so by induction no sample ever crosses a limit. Ruckig's
///    bindings ignore position limits, so this is the only guard.
#[derive(Debug)]
pub struct TrajectoryStage {
    limits: JointLimits,
    period_s: f64,
    state: JointSample,
    candidate: JointSample,
    backend: RuckigBackend,
    stop_requested: bool,
    holding: bool,
    fallback: Option<i32>,
    limited: bool,
}

impl TrajectoryStage {
    /// A stage for `limits` at cycle `period_ns`, starting from `start` (normally the
    /// measured joint state at rest). Allocates everything the cycle needs.
    pub fn new(
        limits: JointLimits,
        period_ns: u64,
        start: &JointSample,
    ) -> Result<Self, TrajError> {
        limits.validate()?;
        if period_ns == 0 || period_ns > 1_000_000_000 {
            return Err(TrajError::InvalidPeriod { period_ns });
        }
        if let Some((field, joint)) = start.first_non_finite() {
            return Err(TrajError::NonFiniteStart { field, joint });
        }
        let period_s = period_ns as f64 * 1e-9;
        Ok(Self {
            backend: RuckigBackend::new(&limits, period_s),
            limits,
            period_s,
            state: *start,
            candidate: *start,
            stop_requested: false,
            holding: false,
            fallback: None,
            limited: false,
        })
    }

    /// One control cycle: the joint state one period later, toward `target_velocity_rad_s`
    /// (joint velocities, rad/s), written to `out`. No allocation of its own (the Ruckig
    /// bindings allocate, see the crate docs), no panic, never a non-finite output.
    pub fn update(&mut self, target_velocity_rad_s: &[f64; DOF], out: &mut JointSample) -> Status {
        let status = if let Some(code) = self.fallback {
            self.brake_all();
            let at_rest = self.at_rest();
            if at_rest {
                self.fallback = None;
                self.backend.reset();
            }
            Status::SafeStop {
                cause: SafeStopCause::Backend { code },
                at_rest,
            }
        } else if self.stop_requested && self.holding {
            Status::Stopped
        } else {
            self.follow(target_velocity_rad_s)
        };
        *out = self.state;
        status
    }

    /// The normal path: shape, backend, guard.
    fn follow(&mut self, target_velocity_rad_s: &[f64; DOF]) -> Status {
        let finite = target_velocity_rad_s.iter().all(|x| x.is_finite());
        let mut target = [0.0; DOF];
        if finite && !self.stop_requested {
            target = *target_velocity_rad_s;
        }
        self.limited = self.shape(&mut target);
        let step = match self.backend.step(&self.state, &target, &mut self.candidate) {
            Ok(step) => step,
            Err(fault) => {
                self.fallback = Some(fault.code);
                self.brake_all();
                let at_rest = self.at_rest();
                return Status::SafeStop {
                    cause: SafeStopCause::Backend { code: fault.code },
                    at_rest,
                };
            }
        };
        let guarded = self.guard_position_limits();
        self.limited |= guarded;
        self.state = self.candidate;
        let at_rest = self.at_rest();
        if !finite {
            Status::SafeStop {
                cause: SafeStopCause::NonFiniteTarget,
                at_rest,
            }
        } else if self.stop_requested {
            if at_rest {
                self.hold();
                Status::Stopped
            } else {
                Status::Stopping
            }
        } else if step == BackendStep::Finished && !guarded {
            Status::Reached
        } else {
            Status::Working
        }
    }

    /// Steps 1–2: the target's largest multiple (≤ 1) within every joint's ±max velocity and
    /// position-limit bound. Returns whether a position-limit bound was what lowered it.
    ///
    /// The whole vector is scaled by one factor rather than each joint clamped on its own:
    /// clamping joints separately changes the direction of the joint velocity, and with it
    /// the Cartesian direction of every point of the arm (an evasion saturating one joint
    /// could gain a component toward the obstacle). With one factor the arm moves along the
    /// commanded direction, only slower. The price: a joint at its position limit that the
    /// target pushes further out stops the whole arm until the target turns (SPEC §5 step 4
    /// is still met: every joint can stop before its limit).
    fn shape(&self, target: &mut [f64; DOF]) -> bool {
        let l = &self.limits;
        let mut scale: f64 = 1.0;
        let mut by_position = false;
        for (i, &t) in target.iter().enumerate() {
            let (acc, jerk) = (l.max_acceleration_rad_s2[i], l.max_jerk_rad_s3[i]);
            let p = self.state.position_rad[i];
            let room = if t > 0.0 {
                l.position_max_rad[i] - POSITION_MARGIN_RAD - p
            } else {
                p - l.position_min_rad[i] - POSITION_MARGIN_RAD
            };
            // Within a further margin of the limit the bound is 0: it only approaches 0 as
            // the room does, and scaled by it the other joints would creep on at µrad/s.
            let position_bound = if room > POSITION_MARGIN_RAD {
                max_speed_for_stop_distance(room, acc, jerk)
            } else {
                0.0
            };
            let bound = position_bound.min(l.max_velocity_rad_s[i]);
            if t.abs() > bound {
                let s = bound / t.abs();
                if s < scale {
                    scale = s;
                    by_position = position_bound < l.max_velocity_rad_s[i];
                }
            }
        }
        if scale < 1.0 {
            for t in target.iter_mut() {
                *t *= scale;
            }
        }
        by_position
    }

    /// Step 4: replaces a joint's proposed next state by its time-optimal stop when stopping
    /// from the proposal could cross a limit. Returns whether any joint was replaced.
    fn guard_position_limits(&mut self) -> bool {
        let l = &self.limits;
        let mut guarded = false;
        for i in 0..DOF {
            let (acc, jerk) = (l.max_acceleration_rad_s2[i], l.max_jerk_rad_s3[i]);
            let (p, v, a) = (
                self.state.position_rad[i],
                self.state.velocity_rad_s[i],
                self.state.acceleration_rad_s2[i],
            );
            let brake_now = BrakeProfile::new(v, a, acc, jerk);
            let (hi_now, lo_now) = brake_now.excursion(v, a);
            let hi_allowed = (l.position_max_rad[i] - POSITION_MARGIN_RAD).max(p + hi_now);
            let lo_allowed = (l.position_min_rad[i] + POSITION_MARGIN_RAD).min(p + lo_now);
            let c = &mut self.candidate;
            let (pc, vc, ac) = (
                c.position_rad[i],
                c.velocity_rad_s[i],
                c.acceleration_rad_s2[i],
            );
            let (hi, lo) = BrakeProfile::new(vc, ac, acc, jerk).excursion(vc, ac);
            if pc + hi > hi_allowed || pc + lo < lo_allowed {
                let (pn, vn, an) = brake_now.sample((p, v, a), self.period_s);
                c.position_rad[i] = pn;
                c.velocity_rad_s[i] = vn;
                c.acceleration_rad_s2[i] = an;
                guarded = true;
            }
        }
        guarded
    }

    /// Every joint follows its own closed-form stop for one period (backend not used).
    fn brake_all(&mut self) {
        let l = &self.limits;
        let s = &mut self.state;
        for i in 0..DOF {
            let (v, a) = (s.velocity_rad_s[i], s.acceleration_rad_s2[i]);
            let brake = BrakeProfile::new(v, a, l.max_acceleration_rad_s2[i], l.max_jerk_rad_s3[i]);
            let (p, v, a) = brake.sample((s.position_rad[i], v, a), self.period_s);
            s.position_rad[i] = p;
            s.velocity_rad_s[i] = v;
            s.acceleration_rad_s2[i] = a;
        }
    }

    fn at_rest(&self) -> bool {
        let s = &self.state;
        s.velocity_rad_s
            .iter()
            .all(|v| v.abs() <= REST_VELOCITY_RAD_S)
            && s.acceleration_rad_s2
                .iter()
                .all(|a| a.abs() <= REST_ACCELERATION_RAD_S2)
    }

    /// Enters the hold of a completed stop: exact zeros, position frozen.
    fn hold(&mut self) {
        self.state.velocity_rad_s = [0.0; DOF];
        self.state.acceleration_rad_s2 = [0.0; DOF];
        self.holding = true;
    }

    /// Requests a jerk-limited stop of every joint (fault, stale sensor); once at rest the
    /// stage holds position and reports [`Status::Stopped`]. Idempotent. The stop takes at
    /// most [`stop_time_bound_s`] from the state at the request, plus one period.
    pub fn request_stop(&mut self) {
        self.stop_requested = true;
    }

    /// Ends a requested stop: the next `update` follows its target again (jerk-limited from
    /// the current state, also if the stop is still in progress).
    pub fn release_stop(&mut self) {
        self.stop_requested = false;
        self.holding = false;
    }

    /// True while a requested stop is complete and holding.
    pub fn is_stopped(&self) -> bool {
        self.stop_requested && self.holding
    }

    /// True if the last `update` lowered a target because of a position limit.
    pub fn is_limited(&self) -> bool {
        self.limited
    }

    /// Time (s) until the current target velocity is reached, as the backend predicted at
    /// its last recalculation (0 once reached).
    pub fn time_to_target_s(&self) -> f64 {
        self.backend.time_to_target_s()
    }

    /// Restarts from `state` (e.g. the measured state after a backend reconnect). Non-finite
    /// velocities/accelerations are taken as 0, a non-finite position keeps the current one.
    /// A pending stop request stays.
    pub fn reset(&mut self, state: &JointSample) {
        for i in 0..DOF {
            let s = &mut self.state;
            let finite_or = |x: f64, other: f64| if x.is_finite() { x } else { other };
            s.position_rad[i] = finite_or(state.position_rad[i], s.position_rad[i]);
            s.velocity_rad_s[i] = finite_or(state.velocity_rad_s[i], 0.0);
            s.acceleration_rad_s2[i] = finite_or(state.acceleration_rad_s2[i], 0.0);
        }
        self.candidate = self.state;
        self.fallback = None;
        self.holding = false;
        self.limited = false;
        self.backend.reset();
    }

    /// The current commanded joint state (what the last `update` wrote).
    pub fn state(&self) -> &JointSample {
        &self.state
    }

    /// The limits the stage enforces.
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }
}

/// Analytic upper bound (s) on the time every joint needs to come to rest from `from` under
/// `limits`: the longest per-joint time-optimal jerk-limited stop, in closed form (crate
/// docs: from cruise at speed v, 2√(v/J) if v ≤ A²/J, else v/A + A/J). A stage following a
/// requested stop reports `Stopped` within this bound plus one period. Invalid limits or a
/// non-finite state give +inf.
pub fn stop_time_bound_s(limits: &JointLimits, from: &JointSample) -> f64 {
    if limits.validate().is_err() || from.first_non_finite().is_some() {
        return f64::INFINITY;
    }
    (0..DOF)
        .map(|i| {
            let (v, a) = (from.velocity_rad_s[i], from.acceleration_rad_s2[i]);
            BrakeProfile::new(
                v,
                a,
                limits.max_acceleration_rad_s2[i],
                limits.max_jerk_rad_s3[i],
            )
            .duration_s()
        })
        .fold(0.0, f64::max)
}

/// A jerk-limited stop of every joint begun now, per joint (the stage's own brake,
/// `brake.rs`, the profile its safe stop follows).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointStopBound {
    /// Time until the slowest joint is at rest, s.
    pub time_s: f64,
    /// Largest |displacement| of each joint from its position now while it stops, rad.
    pub distance_rad: [f64; DOF],
}

/// The time-optimal jerk-limited stop of each joint from `from` under `limits` (closed form,
/// no allocation): its duration and each joint's largest excursion. Invalid limits or a
/// non-finite state give +inf everywhere.
pub fn joint_stop_bound(limits: &JointLimits, from: &JointSample) -> JointStopBound {
    if limits.validate().is_err() || from.first_non_finite().is_some() {
        return JointStopBound {
            time_s: f64::INFINITY,
            distance_rad: [f64::INFINITY; DOF],
        };
    }
    let mut out = JointStopBound::default();
    for i in 0..DOF {
        let (v, a) = (from.velocity_rad_s[i], from.acceleration_rad_s2[i]);
        let profile = BrakeProfile::new(
            v,
            a,
            limits.max_acceleration_rad_s2[i],
            limits.max_jerk_rad_s3[i],
        );
        let (hi, lo) = profile.excursion(v, a);
        out.distance_rad[i] = hi.max(-lo);
        out.time_s = out.time_s.max(profile.duration_s());
    }
    out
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

    fn limits() -> JointLimits {
        JointLimits {
            max_velocity_rad_s: [1.5; DOF],
            max_acceleration_rad_s2: [4.0; DOF],
            max_jerk_rad_s3: [40.0; DOF],
            position_min_rad: [-3.0; DOF],
            position_max_rad: [3.0; DOF],
        }
    }

    #[test]
    fn backend_error_falls_back_to_our_own_stop_then_resumes() {
        let l = limits();
        let mut stage = TrajectoryStage::new(l, 1_000_000, &JointSample::default()).unwrap();
        let mut out = JointSample::default();
        let target = [1.0; DOF];
        for _ in 0..300 {
            stage.update(&target, &mut out);
        }
        let (v_before, a_before) = (out.velocity_rad_s[0], out.acceleration_rad_s2[0]);
        assert!(v_before > 0.5);
        let bound_s = stop_time_bound_s(&l, &out);
        stage.backend.fail_next = true;
        let mut prev = out;
        let mut cycles = 0;
        loop {
            let status = stage.update(&target, &mut out);
            cycles += 1;
            let Status::SafeStop {
                cause: SafeStopCause::Backend { code: -1 },
                at_rest,
            } = status
            else {
                panic!("{status:?}");
            };
            // Jerk-limited (finite differences at the period).
            for i in 0..DOF {
                let jerk = (out.acceleration_rad_s2[i] - prev.acceleration_rad_s2[i]) / 1e-3;
                assert!(jerk.abs() <= 40.0 * (1.0 + 1e-9), "{jerk}");
                assert!(out.acceleration_rad_s2[i].abs() <= 4.0 + 1e-9);
            }
            prev = out;
            if at_rest {
                break;
            }
            assert!(cycles < 5000);
        }
        assert!(
            cycles as f64 * 1e-3 <= bound_s + 1e-3 + 1e-9,
            "{cycles} vs {bound_s}"
        );
        assert!(v_before > 0.0 && a_before.is_finite());
        // Resumes with the backend.
        assert_eq!(stage.update(&target, &mut out), Status::Working);
    }

    /// Issue 20: a target beyond the velocity limits is followed along its direction (one
    /// factor for every joint), not clamped joint by joint.
    #[test]
    fn a_target_beyond_the_velocity_limits_is_scaled_along_its_direction() {
        let l = limits();
        let mut stage = TrajectoryStage::new(l, 1_000_000, &JointSample::default()).unwrap();
        let target = [3.0, -1.0, 0.5, 2.0, 0.0, -0.3, 1.0];
        let mut out = JointSample::default();
        for _ in 0..800 {
            stage.update(&target, &mut out);
        }
        // The largest joint (3.0) is at its limit 1.5: every joint at half its target.
        for i in 0..DOF {
            let expected = target[i] * 1.5 / 3.0;
            assert!(
                (out.velocity_rad_s[i] - expected).abs() < 1e-9,
                "joint {i}: {} rad/s, expected {expected}",
                out.velocity_rad_s[i]
            );
        }
        assert!(!stage.is_limited());
    }

    /// Issue 20: the position-limit shaping scales the whole target as well, and says so.
    #[test]
    fn the_position_shaping_scales_the_whole_target() {
        let l = limits();
        let mut start = JointSample::default();
        start.position_rad[0] = 2.99; // 0.01 rad below position_max_rad
        let stage = TrajectoryStage::new(l, 1_000_000, &start).unwrap();
        let target = [1.0, 0.5, -0.5, 0.0, 0.2, 0.0, -1.0];
        let mut shaped = target;
        assert!(stage.shape(&mut shaped));
        let bound = max_speed_for_stop_distance(0.01 - POSITION_MARGIN_RAD, 4.0, 40.0);
        assert!(bound < 1.0);
        for i in 0..DOF {
            assert!((shaped[i] - target[i] * bound).abs() < 1e-12, "joint {i}");
        }
        // Away from the limit nothing bites.
        let mut back = target.map(|v| -v);
        assert!(!stage.shape(&mut back));
        assert_eq!(back, target.map(|v| -v));
    }

    #[test]
    fn a_joint_outside_its_range_may_move_back_in_but_not_further_out() {
        let l = limits();
        let mut start = JointSample::default();
        start.position_rad[0] = 3.2; // beyond position_max_rad
        let mut stage = TrajectoryStage::new(l, 1_000_000, &start).unwrap();
        let mut out = JointSample::default();
        let mut target = [0.0; DOF];
        target[0] = 1.0;
        for _ in 0..100 {
            stage.update(&target, &mut out);
            assert!(out.position_rad[0] <= 3.2);
        }
        target[0] = -1.0;
        for _ in 0..1000 {
            stage.update(&target, &mut out);
        }
        assert!(out.position_rad[0] < 3.0);
    }
}
