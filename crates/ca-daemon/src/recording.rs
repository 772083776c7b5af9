//! A recording as the controller's boundaries, for `replay`: its depth frames are a
//! [`DepthSource`], its joint states (or, for a bag without them, the simulated arm
//! executing the commands) a [`RobotBackend`].

use std::collections::VecDeque;

use anyhow::Result;
use ca_control::{CapturedFrame, CommandRejected, DepthSource, JointHistory, RobotBackend};
use ca_depth::{Camera, DepthFrame};
use ca_sim::SimLwr;
use ca_traj::JointSample;
use nalgebra::Isometry3;

/// The recorded depth frames not yet delivered, in log-time order.
#[derive(Debug)]
pub struct RecordingSource {
    camera: Camera,
    world_from_camera: Isometry3<f64>,
    frames: VecDeque<CapturedFrame>,
}

impl RecordingSource {
    /// A source for frames of `camera` at `world_from_camera` (from the session's config).
    pub fn new(camera: Camera, world_from_camera: Isometry3<f64>) -> Self {
        Self {
            camera,
            world_from_camera,
            frames: VecDeque::new(),
        }
    }

    /// Queues a recorded frame captured at `stamp_ns`.
    pub fn push(&mut self, stamp_ns: u64, depth: DepthFrame) {
        let mut mm = Vec::new();
        depth.write_mm_u16(&mut mm);
        self.frames.push_back(CapturedFrame {
            stamp_ns,
            depth,
            mm,
        });
    }

    /// Capture time of the newest queued frame.
    pub fn newest_stamp_ns(&self) -> Option<u64> {
        self.frames.back().map(|f| f.stamp_ns)
    }
}

impl DepthSource for RecordingSource {
    type Scene = ();

    fn camera(&self) -> &Camera {
        &self.camera
    }

    fn world_from_camera(&self) -> &Isometry3<f64> {
        &self.world_from_camera
    }

    /// The oldest queued frame captured at or before `t_ns`.
    fn capture(&mut self, t_ns: u64, _scene: &(), out: &mut CapturedFrame) -> Result<bool> {
        match self.frames.pop_front() {
            Some(frame) if frame.stamp_ns <= t_ns => {
                *out = frame;
                Ok(true)
            }
            Some(later) => {
                self.frames.push_front(later);
                Ok(false)
            }
            None => Ok(false),
        }
    }
}

/// The arm of a replay: the recorded joint states (interpolated at the cycle's time), or
/// the simulated LWR executing the commands when the recording has none.
#[derive(Debug)]
pub struct ReplayArm {
    /// Recorded and replayed joint states; also the capture-time joints of the self-filter.
    pub history: JointHistory,
    sim: Option<SimLwr>,
    start_q_rad: [f64; 7],
}

impl ReplayArm {
    /// The recorded arm; before any joint state it stands at `start_q_rad`.
    pub fn new(history: JointHistory, start_q_rad: [f64; 7]) -> Self {
        Self {
            history,
            sim: None,
            start_q_rad,
        }
    }

    /// From now on the simulated `arm` executes the commands and is measured.
    pub fn simulate(&mut self, arm: SimLwr) {
        self.sim = Some(arm);
    }
}

impl RobotBackend for ReplayArm {
    type Scene = ();

    fn measured_rad(&mut self, t_ns: u64) -> [f64; 7] {
        match &self.sim {
            Some(arm) => arm.measured_rad(),
            None => self.history.at(t_ns).unwrap_or(self.start_q_rad),
        }
    }

    fn command(
        &mut self,
        _t_ns: u64,
        command: &JointSample,
        period_ns: u64,
    ) -> Result<(), CommandRejected> {
        match self.sim.as_mut() {
            Some(arm) => {
                arm.command(&command.position_rad, period_ns)
                    .map_err(|_| CommandRejected {
                        why: "the simulated arm rejected the command",
                    })
            }
            None => Ok(()),
        }
    }

    fn scene(&self) -> &() {
        &()
    }
}
