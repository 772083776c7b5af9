//! The only file that knows Ruckig: a narrow velocity-interface backend, 7 joints.
//!
//! A backend swap (Ruckig Pro, another library, our own generator) replaces this file (and
//! the bridge it calls) only.
//!
//! Ruckig runs through our own bridge (`src/bridge.rs`, `cpp/ruckig7.cpp`) to the upstream
//! core's `ruckig::Ruckig<7>`: the degrees of freedom are fixed at compile time, so every
//! container of the input, the output and the calculator is a `std::array` and an update
//! allocates nothing, on either side (`tests/alloc.rs` counts both). The `ruckig` crate's
//! own Rust wrapper (`Ruckig<0>`, which copies eleven `std::vector`s in and three `Vec`s
//! out per call) is only the oracle of `tests/bridge.rs`, which checks that both give the
//! same states bit for bit.
//!
//! Facts about the core (`ruckig` 0.19.4, checked in its source):
//! - Position limits are ignored: the community core forwards `min_position`/`max_position`
//!   only to the cloud (Pro) calculator, so the stage's own shaping is the guarantee.
//! - The C++ object sits behind a `cxx::UniquePtr` of an opaque type, which is neither
//!   `Send` nor `Sync`, so neither is the stage.

use crate::bridge::ffi;
use crate::limits::{JointLimits, JointSample, DOF};

/// Outcome of one successful backend step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BackendStep {
    /// Still moving toward the target velocity.
    Working,
    /// Every joint is at its target velocity with zero acceleration.
    Finished,
}

/// A backend failure: Ruckig's result code, or non-finite output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct BackendFault {
    /// Ruckig's `Result` code (negative), or 0 for a non-finite output.
    pub(crate) code: i32,
}

/// Ruckig in the velocity control interface, the joints synchronised
/// (`Synchronization::Phase`, set in `cpp/ruckig7.cpp`: on a straight line in joint-velocity
/// space where the input allows it, i.e. when the current velocity, acceleration and target
/// are collinear, else Ruckig's fallback, time synchronisation: every joint reaches the
/// target at the same time). With `None` each joint was time-optimal on its own, and during
/// a change of target the fast joints arrived long before the slow ones: the joint velocity,
/// and with it every point of the arm, passed through directions neither the old nor the new
/// target had (up to 23 % above the Cartesian speed of both in the sweep scenario, and a
/// component toward the obstacle is possible). Synchronisation only lengthens the faster
/// joints' profiles to the slowest one's duration, so the stop time bound and the
/// position-limit guard, which checks every proposed state joint by joint, are unchanged.
pub(crate) struct RuckigBackend {
    ruckig: cxx::UniquePtr<ffi::Ruckig7>,
    current: ffi::Sample7,
    next: ffi::Sample7,
    #[cfg(test)]
    pub(crate) fail_next: bool,
}

impl std::fmt::Debug for RuckigBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RuckigBackend")
            .field("time_to_target_s", &self.time_to_target_s())
            .finish_non_exhaustive()
    }
}

/// Ruckig's `Result::Working` and `Result::Finished`.
const RUCKIG_WORKING: i32 = 0;
const RUCKIG_FINISHED: i32 = 1;

impl RuckigBackend {
    /// Backend for `limits` at cycle period `period_s` (s). Limits are validated by the caller.
    pub(crate) fn new(limits: &JointLimits, period_s: f64) -> Self {
        // max_velocity is fixed at the configured bound for good: the stage lowers the
        // *target* velocity instead, so it is never below the current speed.
        let bounds = ffi::Limits7 {
            max_velocity: limits.max_velocity_rad_s,
            max_acceleration: limits.max_acceleration_rad_s2,
            max_jerk: limits.max_jerk_rad_s3,
        };
        let rest = || ffi::Sample7 {
            position: [0.0; DOF],
            velocity: [0.0; DOF],
            acceleration: [0.0; DOF],
        };
        Self {
            ruckig: ffi::ruckig7_new(&bounds, period_s),
            current: rest(),
            next: rest(),
            #[cfg(test)]
            fail_next: false,
        }
    }

    /// One cycle: from `current`, toward `target_velocity_rad_s` (each within ±max velocity),
    /// writes the state one period later into `next`.
    pub(crate) fn step(
        &mut self,
        current: &JointSample,
        target_velocity_rad_s: &[f64; DOF],
        next: &mut JointSample,
    ) -> Result<BackendStep, BackendFault> {
        #[cfg(test)]
        if std::mem::take(&mut self.fail_next) {
            return Err(BackendFault { code: -1 });
        }
        let Some(ruckig) = self.ruckig.as_mut() else {
            return Err(BackendFault { code: 0 });
        };
        self.current.position = current.position_rad;
        self.current.velocity = current.velocity_rad_s;
        self.current.acceleration = current.acceleration_rad_s2;
        let step = match ruckig.step(&self.current, target_velocity_rad_s, &mut self.next) {
            RUCKIG_WORKING => BackendStep::Working,
            RUCKIG_FINISHED => BackendStep::Finished,
            code => return Err(BackendFault { code }),
        };
        next.position_rad = self.next.position;
        next.velocity_rad_s = self.next.velocity;
        next.acceleration_rad_s2 = self.next.acceleration;
        if next.first_non_finite().is_some() {
            return Err(BackendFault { code: 0 });
        }
        Ok(step)
    }

    /// Time (s) until the target velocity of the last step is reached, as Ruckig predicted at
    /// its last recalculation; 0 once reached.
    pub(crate) fn time_to_target_s(&self) -> f64 {
        self.ruckig
            .as_ref()
            .map_or(0.0, ffi::Ruckig7::time_to_target_s)
    }

    /// Forgets the current trajectory (the next step recalculates).
    pub(crate) fn reset(&mut self) {
        if let Some(ruckig) = self.ruckig.as_mut() {
            ruckig.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use rand::{Rng, SeedableRng};
    use ruckig::{
        ControlInterface, InputParameter, OutputParameter, Result as RuckigResult, Ruckig,
        Synchronization,
    };

    /// The `ruckig` crate's own wrapper of the same core (`Ruckig<0>`, dynamic vectors), set
    /// up as our bridge is: the oracle that the bridge keeps upstream Ruckig's results.
    struct Upstream {
        ruckig: Ruckig,
        input: InputParameter,
        output: OutputParameter,
    }

    impl Upstream {
        fn new(limits: &JointLimits, period_s: f64) -> Self {
            let mut input = InputParameter::new(DOF);
            input.control_interface = ControlInterface::Velocity;
            input.synchronization = Synchronization::Phase;
            input.max_velocity = limits.max_velocity_rad_s.to_vec();
            input.max_acceleration = limits.max_acceleration_rad_s2.to_vec();
            input.max_jerk = limits.max_jerk_rad_s3.to_vec();
            Self {
                ruckig: Ruckig::new_direct(DOF, period_s),
                input,
                output: OutputParameter::new_direct(DOF),
            }
        }

        fn step(&mut self, current: &JointSample, target: &[f64; DOF]) -> (i32, JointSample) {
            self.input.current_position = current.position_rad.to_vec();
            self.input.current_velocity = current.velocity_rad_s.to_vec();
            self.input.current_acceleration = current.acceleration_rad_s2.to_vec();
            self.input.target_velocity = target.to_vec();
            let code = match self.ruckig.update(&mut self.input, &mut self.output) {
                RuckigResult::Working => 0,
                RuckigResult::Finished => 1,
                other => other as i32,
            };
            let mut next = JointSample::default();
            for i in 0..DOF {
                next.position_rad[i] = self.output.new_position[i];
                next.velocity_rad_s[i] = self.output.new_velocity[i];
                next.acceleration_rad_s2[i] = self.output.new_acceleration[i];
            }
            (code, next)
        }

        fn time_to_target_s(&self) -> f64 {
            (self.output.trajectory().get_duration() - self.output.time).max(0.0)
        }
    }

    fn limits() -> JointLimits {
        JointLimits {
            max_velocity_rad_s: [1.9, 1.9, 2.2, 2.2, 3.5, 3.2, 3.2],
            max_acceleration_rad_s2: [6.0, 6.0, 7.0, 7.0, 10.0, 10.0, 10.0],
            max_jerk_rad_s3: [60.0, 60.0, 70.0, 70.0, 100.0, 100.0, 100.0],
            position_min_rad: [-3.0; DOF],
            position_max_rad: [3.0; DOF],
        }
    }

    /// Over seeded random target sequences (held for a random number of cycles, sometimes
    /// changed every cycle, sometimes from a state the stage altered, sometimes after a
    /// reset), the bridge and the upstream wrapper give the same result codes, states and
    /// predicted times, bit for bit.
    #[test]
    fn bridge_matches_the_upstream_wrapper_bit_for_bit() {
        let l = limits();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for run in 0..20 {
            let mut ours = RuckigBackend::new(&l, 1e-3);
            let mut theirs = Upstream::new(&l, 1e-3);
            let mut state = JointSample::at_rest([0.1 * run as f64; DOF]);
            let mut target = [0.0; DOF];
            let mut hold = 0;
            for k in 0..3000 {
                if hold == 0 {
                    for (i, t) in target.iter_mut().enumerate() {
                        *t = rng.gen_range(-1.0..1.0) * l.max_velocity_rad_s[i];
                    }
                    hold = if rng.gen_bool(0.3) {
                        1
                    } else {
                        rng.gen_range(1..400)
                    };
                }
                hold -= 1;
                if rng.gen_bool(0.002) {
                    ours.reset();
                    theirs.ruckig.reset();
                }
                if rng.gen_bool(0.01) {
                    // The stage fed back a state of its own (e.g. after its guard).
                    state.acceleration_rad_s2 = [0.0; DOF];
                }
                let mut next = JointSample::default();
                let got = match ours.step(&state, &target, &mut next) {
                    Ok(BackendStep::Working) => 0,
                    Ok(BackendStep::Finished) => 1,
                    Err(f) => f.code,
                };
                let (code, expected) = theirs.step(&state, &target);
                assert_eq!(got, code, "run {run} cycle {k}: result code");
                for i in 0..DOF {
                    assert_eq!(
                        (
                            next.position_rad[i].to_bits(),
                            next.velocity_rad_s[i].to_bits(),
                            next.acceleration_rad_s2[i].to_bits()
                        ),
                        (
                            expected.position_rad[i].to_bits(),
                            expected.velocity_rad_s[i].to_bits(),
                            expected.acceleration_rad_s2[i].to_bits()
                        ),
                        "run {run} cycle {k} joint {i}"
                    );
                }
                assert_eq!(
                    ours.time_to_target_s().to_bits(),
                    theirs.time_to_target_s().to_bits(),
                    "run {run} cycle {k}: time to target"
                );
                state = next;
            }
        }
    }
}
