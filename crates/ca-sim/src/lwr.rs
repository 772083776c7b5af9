//! The simulated KUKA LWR IV backend, modelled on FRI joint-position mode: a joint-position
//! command arrives every control cycle; the arm tracks it exactly, optionally some cycles late;
//! a command outside the position limits, or one implying a speed above the velocity limits,
//! is rejected with a [`SimFault`] and the arm holds the last accepted command.

use crate::error::{SimError, SimFault};

/// Joint limits the simulated arm enforces (from the URDF: ca-kin's `Chain`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LwrLimits {
    /// Lower position limits, rad.
    pub position_min_rad: [f64; 7],
    /// Upper position limits, rad.
    pub position_max_rad: [f64; 7],
    /// Speed limits, rad/s.
    pub max_velocity_rad_s: [f64; 7],
}

/// Longest supported command-to-measurement delay, cycles.
pub const MAX_DELAY_CYCLES: u32 = 16;

/// Relative slack on the velocity check (rounding of periods and positions).
const VELOCITY_TOLERANCE: f64 = 1e-6;

/// The simulated arm. All buffers are fixed-size; `command` never allocates or panics.
#[derive(Debug, Clone)]
pub struct SimLwr {
    limits: LwrLimits,
    last_accepted: [f64; 7],
    /// Ring of the last `delay + 1` accepted set-points; `measured` reads the oldest.
    history: [[f64; 7]; MAX_DELAY_CYCLES as usize + 1],
    head: usize,
    delay_cycles: usize,
    faults: u64,
    cycles: u64,
}

impl SimLwr {
    /// A resting arm at `start_q_rad`. `delay_cycles` = 0 measures the command of this cycle,
    /// 1 the one of the previous cycle (FRI's one-cycle lag), up to [`MAX_DELAY_CYCLES`].
    pub fn new(
        limits: &LwrLimits,
        start_q_rad: [f64; 7],
        delay_cycles: u32,
    ) -> Result<Self, SimError> {
        if delay_cycles > MAX_DELAY_CYCLES {
            return Err(SimError::config(
                "robot.backend_delay_cycles",
                format!("at most {MAX_DELAY_CYCLES}"),
            ));
        }
        #[allow(clippy::needless_range_loop)] // four parallel arrays indexed by joint
        for j in 0..7 {
            let (lo, hi, q) = (
                limits.position_min_rad[j],
                limits.position_max_rad[j],
                start_q_rad[j],
            );
            if !(lo.is_finite() && hi.is_finite() && lo < hi && limits.max_velocity_rad_s[j] > 0.0)
            {
                return Err(SimError::config(
                    format!("limits[{j}]"),
                    "need finite min < max and speed > 0",
                ));
            }
            if !(q >= lo && q <= hi) {
                return Err(SimError::config(
                    format!("robot.start_q_rad[{j}]"),
                    format!("{q} rad outside [{lo}, {hi}] rad"),
                ));
            }
        }
        Ok(Self {
            limits: *limits,
            last_accepted: start_q_rad,
            history: [start_q_rad; MAX_DELAY_CYCLES as usize + 1],
            head: 0,
            delay_cycles: delay_cycles as usize,
            faults: 0,
            cycles: 0,
        })
    }

    /// One control cycle: checks `q_cmd_rad` against the limits (position; speed = |Δq| /
    /// `period_ns` from the last accepted command) and executes it, or rejects it (the arm
    /// then holds the last accepted set-point for this cycle). Either way the arm advances
    /// one cycle.
    pub fn command(&mut self, q_cmd_rad: &[f64; 7], period_ns: u64) -> Result<(), SimFault> {
        let verdict = self.check(q_cmd_rad, period_ns);
        if verdict.is_ok() {
            self.last_accepted = *q_cmd_rad;
        } else {
            self.faults += 1;
        }
        self.head = (self.head + 1) % self.history.len();
        self.history[self.head] = self.last_accepted;
        self.cycles += 1;
        verdict
    }

    fn check(&self, q: &[f64; 7], period_ns: u64) -> Result<(), SimFault> {
        if period_ns == 0 {
            return Err(SimFault::ZeroPeriod);
        }
        let period_s = period_ns as f64 * 1e-9;
        #[allow(clippy::needless_range_loop)] // four parallel arrays indexed by joint
        for joint in 0..7 {
            let (lo, hi) = (
                self.limits.position_min_rad[joint],
                self.limits.position_max_rad[joint],
            );
            if !q[joint].is_finite() {
                return Err(SimFault::NotFinite { joint });
            }
            if q[joint] < lo || q[joint] > hi {
                return Err(SimFault::PositionLimit {
                    joint,
                    commanded_rad: q[joint],
                    min_rad: lo,
                    max_rad: hi,
                });
            }
            let speed_rad_s = (q[joint] - self.last_accepted[joint]).abs() / period_s;
            let max_rad_s = self.limits.max_velocity_rad_s[joint];
            if speed_rad_s > max_rad_s * (1.0 + VELOCITY_TOLERANCE) {
                return Err(SimFault::VelocityLimit {
                    joint,
                    speed_rad_s,
                    max_rad_s,
                });
            }
        }
        Ok(())
    }

    /// Measured joint positions, rad: the set-point accepted `delay_cycles` cycles ago.
    pub fn measured_rad(&self) -> [f64; 7] {
        let n = self.history.len();
        self.history[(self.head + n - self.delay_cycles) % n]
    }

    /// The last accepted set-point, rad.
    pub fn last_accepted_rad(&self) -> [f64; 7] {
        self.last_accepted
    }

    /// Number of rejected commands so far.
    pub fn faults(&self) -> u64 {
        self.faults
    }

    /// Number of cycles commanded so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    fn limits() -> LwrLimits {
        LwrLimits {
            position_min_rad: [-1.0; 7],
            position_max_rad: [1.0; 7],
            max_velocity_rad_s: [2.0; 7],
        }
    }

    #[test]
    fn delay_of_one_cycle_reports_the_previous_command() {
        let mut arm = SimLwr::new(&limits(), [0.0; 7], 1).unwrap();
        arm.command(&[0.001; 7], 1_000_000).unwrap();
        assert_eq!(arm.measured_rad(), [0.0; 7]);
        arm.command(&[0.002; 7], 1_000_000).unwrap();
        assert_eq!(arm.measured_rad(), [0.001; 7]);
        let mut direct = SimLwr::new(&limits(), [0.0; 7], 0).unwrap();
        direct.command(&[0.001; 7], 1_000_000).unwrap();
        assert_eq!(direct.measured_rad(), [0.001; 7]);
    }

    #[test]
    fn limit_breaking_commands_are_rejected_and_the_arm_holds() {
        let mut arm = SimLwr::new(&limits(), [0.0; 7], 0).unwrap();
        // 2 rad/s at 1 ms is 2 mrad per cycle: 1.9 mrad passes, 2.1 mrad faults.
        arm.command(&[0.0019; 7], 1_000_000).unwrap();
        let mut q = [0.0019; 7];
        q[3] += 0.0021;
        let fault = arm.command(&q, 1_000_000).unwrap_err();
        assert!(matches!(fault, SimFault::VelocityLimit { joint: 3, .. }));
        assert_eq!(arm.measured_rad(), [0.0019; 7]);
        let mut far = [0.0019; 7];
        far[6] = 1.0005;
        assert!(matches!(
            arm.command(&far, 1_000_000),
            Err(SimFault::PositionLimit { joint: 6, .. })
        ));
        let mut nan = [0.0019; 7];
        nan[2] = f64::NAN;
        assert!(matches!(
            arm.command(&nan, 1_000_000),
            Err(SimFault::NotFinite { joint: 2 })
        ));
        assert_eq!(arm.faults(), 3);
        assert_eq!(arm.measured_rad(), [0.0019; 7]);
        assert!(SimLwr::new(&limits(), [1.5; 7], 0).is_err());
    }
}
