//! [`DdsRobot`]: ca-control's [`RobotBackend`] over `/joint_states` in and joint-position
//! commands out. Its per-cycle calls run on the control thread: they only pop from and push
//! to wait-free rings (`rtrb`) and touch atomics; no lock, no allocation, no I/O.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use ca_control::{CommandRejected, RobotBackend};
use ca_traj::JointSample;

use crate::inputs::{InputFault, InputFaults};

/// A measured joint state as the DDS thread hands it on: URDF order, or why it was refused.
#[derive(Debug, Clone, Copy)]
pub enum JointInput {
    /// Positions, rad, URDF order.
    Good([f64; 7]),
    /// Refused (already counted and logged by the DDS thread).
    Refused,
}

/// A command for the DDS thread to publish.
#[derive(Debug, Clone, Copy, Default)]
pub struct CommandOut {
    /// Session time of the cycle, ns.
    pub t_ns: u64,
    /// Positions, rad, URDF order.
    pub position_rad: [f64; 7],
    /// Velocities, rad/s.
    pub velocity_rad_s: [f64; 7],
    /// Time until the next command, ns.
    pub period_ns: u64,
}

/// The arm over DDS. `measured_rad` gives the newest good joint state; while the newest
/// state was refused, or none arrived within the timeout, it gives NaN: the controller then
/// holds (its NaN-state fault) and brings the arm to rest jerk-limited from the last good
/// state, and resumes once states are good again.
#[derive(Debug)]
pub struct DdsRobot {
    joints: rtrb::Consumer<JointInput>,
    commands: rtrb::Producer<CommandOut>,
    q_rad: [f64; 7],
    good: bool,
    last_arrival_ns: u64,
    timeout_ns: u64,
    every_n: u64,
    cycle: u64,
    faults: Arc<InputFaults>,
    commands_sent: u64,
    invalid: Arc<AtomicBool>,
}

impl DdsRobot {
    /// A backend on `joints` from the DDS thread, `commands` to it; every `every_n`-th
    /// cycle's command is sent; `q0_rad` = the first good state (the held pose).
    pub fn new(
        joints: rtrb::Consumer<JointInput>,
        commands: rtrb::Producer<CommandOut>,
        q0_rad: [f64; 7],
        timeout_ns: u64,
        every_n: u64,
        faults: Arc<InputFaults>,
    ) -> Self {
        Self {
            joints,
            commands,
            q_rad: q0_rad,
            good: true,
            last_arrival_ns: 0,
            timeout_ns,
            every_n: every_n.max(1),
            cycle: 0,
            faults,
            commands_sent: 0,
            invalid: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Set while the last `measured_rad` was NaN (no usable joint state): a recorder on the
    /// control thread records NaN then, so that a replay sees what the controller saw.
    pub fn measured_invalid(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.invalid)
    }

    /// Commands handed to the DDS thread.
    pub fn commands_sent(&self) -> u64 {
        self.commands_sent
    }
}

impl RobotBackend for DdsRobot {
    type Scene = ();

    fn measured_rad(&mut self, t_ns: u64) -> [f64; 7] {
        while let Ok(input) = self.joints.pop() {
            self.last_arrival_ns = t_ns;
            match input {
                JointInput::Good(q) => {
                    self.q_rad = q;
                    self.good = true;
                }
                JointInput::Refused => self.good = false,
            }
        }
        let stale = t_ns.saturating_sub(self.last_arrival_ns) > self.timeout_ns;
        if stale {
            self.faults.raise(
                InputFault::StaleJointState,
                &"no joint state within the timeout",
            );
        }
        let usable = self.good && !stale;
        self.invalid.store(!usable, Ordering::Relaxed);
        if usable {
            self.q_rad
        } else {
            [f64::NAN; 7]
        }
    }

    fn command(
        &mut self,
        t_ns: u64,
        command: &JointSample,
        period_ns: u64,
    ) -> Result<(), CommandRejected> {
        let finite = command.position_rad.iter().all(|q| q.is_finite())
            && command.velocity_rad_s.iter().all(|v| v.is_finite());
        if !finite {
            return Err(CommandRejected {
                why: "non-finite command not sent",
            });
        }
        let due = self.cycle.is_multiple_of(self.every_n);
        self.cycle += 1;
        if due {
            let out = CommandOut {
                t_ns,
                position_rad: command.position_rad,
                velocity_rad_s: command.velocity_rad_s,
                period_ns: period_ns * self.every_n,
            };
            if self.commands.push(out).is_ok() {
                self.commands_sent += 1;
            }
        }
        Ok(())
    }

    fn scene(&self) -> &() {
        &()
    }
}
