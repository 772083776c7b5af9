//! The only file that knows Ruckig: a narrow velocity-interface backend, 7 joints.
//!
//! A backend swap (Ruckig Pro, another library, our own generator) replaces this file only.
//!
//! Facts about the bindings (`ruckig` 0.19.4, `src/wrapper/rust.rs`), checked in its source:
//! - Position limits are ignored: the community core forwards `min_position`/`max_position`
//!   only to the cloud (Pro) calculator, so the stage's own shaping is the guarantee.
//! - Every `Ruckig::update` copies all eleven input vectors into the C++ object with a fresh
//!   `std::vector` each (C++ `operator new`, not the Rust allocator) and rebuilds the three
//!   output `Vec<f64>` on the Rust side. The input/output objects are created once here and
//!   reused; the remaining per-call allocations cannot be avoided through the public API (the
//!   bridge and the inner C++ objects are private). `tests/alloc.rs` counts them.
//! - The C++ objects sit behind `cxx::UniquePtr` of opaque types, which are neither `Send`
//!   nor `Sync`, so neither is the stage.

use ruckig::{
    ControlInterface, InputParameter, OutputParameter, Result as RuckigResult, Ruckig,
    Synchronization,
};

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
/// (`Synchronization::Phase`: on a straight line in joint-velocity space where the input
/// allows it, i.e. when the current velocity, acceleration and target are collinear, else
/// Ruckig's fallback, time synchronisation: every joint reaches the target at the same
/// time). With `None` each joint was time-optimal on its own, and during a change of target
/// the fast joints arrived long before the slow ones: the joint velocity, and with it every
/// point of the arm, passed through directions neither the old nor the new target had (up
/// to 23 % above the Cartesian speed of both in the sweep scenario, and a component toward
/// the obstacle is possible). Synchronisation only lengthens the faster joints' profiles to
/// the slowest one's duration, so the stop time bound and the position-limit guard, which
/// checks every proposed state joint by joint, are unchanged.
pub(crate) struct RuckigBackend {
    ruckig: Ruckig,
    input: InputParameter,
    output: OutputParameter,
    #[cfg(test)]
    pub(crate) fail_next: bool,
}

impl std::fmt::Debug for RuckigBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RuckigBackend")
            .field("time_s", &self.output.time)
            .finish_non_exhaustive()
    }
}

impl RuckigBackend {
    /// Backend for `limits` at cycle period `period_s` (s). Limits are validated by the caller.
    pub(crate) fn new(limits: &JointLimits, period_s: f64) -> Self {
        let mut input = InputParameter::new(DOF);
        input.control_interface = ControlInterface::Velocity;
        input.synchronization = Synchronization::Phase;
        // max_velocity is fixed at the configured bound for good: the stage lowers the
        // *target* velocity instead, so it is never below the current speed.
        copy(&mut input.max_velocity, &limits.max_velocity_rad_s);
        copy(&mut input.max_acceleration, &limits.max_acceleration_rad_s2);
        copy(&mut input.max_jerk, &limits.max_jerk_rad_s3);
        Self {
            ruckig: Ruckig::new_direct(DOF, period_s),
            input,
            output: OutputParameter::new_direct(DOF),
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
        let inp = &mut self.input;
        // Same-length copies into preallocated Vecs: no Rust allocation.
        copy(&mut inp.current_position, &current.position_rad);
        copy(&mut inp.current_velocity, &current.velocity_rad_s);
        copy(&mut inp.current_acceleration, &current.acceleration_rad_s2);
        copy(&mut inp.target_velocity, target_velocity_rad_s);
        let step = match self.ruckig.update(inp, &mut self.output) {
            RuckigResult::Working => BackendStep::Working,
            RuckigResult::Finished => BackendStep::Finished,
            other => return Err(BackendFault { code: other as i32 }),
        };
        let out = &self.output;
        let complete = out.new_position.len() == DOF
            && out.new_velocity.len() == DOF
            && out.new_acceleration.len() == DOF;
        if !complete {
            return Err(BackendFault { code: 0 });
        }
        for i in 0..DOF {
            next.position_rad[i] = out.new_position[i];
            next.velocity_rad_s[i] = out.new_velocity[i];
            next.acceleration_rad_s2[i] = out.new_acceleration[i];
        }
        if next.first_non_finite().is_some() {
            return Err(BackendFault { code: 0 });
        }
        Ok(step)
    }

    /// Time (s) until the target velocity of the last step is reached, as Ruckig predicted at
    /// its last recalculation; 0 once reached.
    pub(crate) fn time_to_target_s(&self) -> f64 {
        (self.output.trajectory().get_duration() - self.output.time).max(0.0)
    }

    /// Forgets the current trajectory (the next step recalculates).
    pub(crate) fn reset(&mut self) {
        self.ruckig.reset();
    }
}

/// Copies `src` into `dst` element-wise without reallocating (lengths are equal by
/// construction; a shorter `dst` would just be partly filled, never a panic).
fn copy(dst: &mut [f64], src: &[f64; DOF]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = *s;
    }
}
