//! The boundaries of the controller (SPEC §10): where depth frames come from
//! ([`DepthSource`]), where commands go and measured joints come from ([`RobotBackend`]),
//! and where the session's records go ([`RecordSink`]). Drivers are written against these
//! traits only; the daemon's simulated Kinect, simulated LWR, MCAP recording and MCAP
//! recorder are implementations, and so are the hand-written ones of the crate's tour.
//!
//! Calls a driver makes every control cycle ([`RobotBackend::measured_rad`],
//! [`RobotBackend::command`], [`RobotBackend::advance`], [`RecordSink::cycle`],
//! [`RecordSink::fault`]) must not allocate, lock, block (beyond a lockstep recorder's
//! back-pressure) or panic; frame-rate calls run off the control thread in realtime.

use anyhow::Result;
use ca_depth::{Camera, DepthFrame};
use ca_traj::JointSample;
use nalgebra::{Isometry3, Point3, Vector3};

use crate::core::FaultEvent;
use crate::perception::{Perception, PerceptionResult};

/// What a depth source needs to see of the backend's world when it captures: a simulated
/// camera renders the simulated backend's scene; a real camera or a recording looks at
/// nothing of it and uses `()`.
pub trait Scene: Clone + Send + 'static {
    /// Makes `self` a copy of `other` without allocating once `self` has the capacity (a
    /// realtime driver hands scene snapshots from the control thread to the source's).
    fn copy_from(&mut self, other: &Self);
}

impl Scene for () {
    fn copy_from(&mut self, _other: &Self) {}
}

/// One depth frame as a source delivers it: planar depth in metres (0 = invalid) for
/// perception and the same frame in whole millimetres for the recording, both the size of
/// the source's camera, stamped with the capture time.
#[derive(Debug, Clone)]
pub struct CapturedFrame {
    /// Capture time, ns (session clock).
    pub stamp_ns: u64,
    /// Planar depth, m.
    pub depth: DepthFrame,
    /// The frame in millimetres, row-major (what a Kinect delivers and a recording stores).
    pub mm: Vec<u16>,
}

impl CapturedFrame {
    /// An empty (all invalid) frame of `camera`'s size, its buffers allocated.
    pub fn new(camera: &Camera) -> Self {
        let (w, h) = (camera.width(), camera.height());
        Self {
            stamp_ns: 0,
            depth: DepthFrame::new(w, h),
            mm: Vec::with_capacity((w * h) as usize),
        }
    }
}

/// A depth camera: frames with capture stamps, its camera model and its pose.
pub trait DepthSource {
    /// What the source must see of the backend's world at capture time (see [`Scene`]).
    type Scene: Scene;

    /// The camera model; every frame has its size.
    fn camera(&self) -> &Camera;

    /// The camera's pose in the world (robot base) frame.
    fn world_from_camera(&self) -> &Isometry3<f64>;

    /// Delivers into `out` the next frame captured at or before `t_ns`, with `scene` the
    /// world at `t_ns` (a simulated source captures it now). `Ok(false)`: no frame (none
    /// due, a stalled sensor); `Err`: the source failed and the session cannot go on.
    fn capture(&mut self, t_ns: u64, scene: &Self::Scene, out: &mut CapturedFrame) -> Result<bool>;
}

/// A robot backend refused a command; the arm holds its last accepted set-point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandRejected {
    /// Why, for the log.
    pub why: &'static str,
}

/// The arm: measured joint state in, joint-position command out.
pub trait RobotBackend {
    /// What a depth source sees of the backend's world (see [`Scene`]; `()` for hardware).
    type Scene: Scene;

    /// Measured joint positions for the control cycle at `t_ns`, rad.
    fn measured_rad(&mut self, t_ns: u64) -> [f64; 7];

    /// Sends the joint-position command of the cycle at `t_ns` (`period_ns` until the next).
    fn command(
        &mut self,
        t_ns: u64,
        command: &JointSample,
        period_ns: u64,
    ) -> Result<(), CommandRejected>;

    /// After the cycle's command: the world moves on to `t_next_ns` (a simulated backend
    /// steps its scene, in which a pursuing hand aims at `tool_in_world`; hardware and
    /// recordings do nothing).
    fn advance(&mut self, t_next_ns: u64, tool_in_world: &Point3<f64>) {
        let _ = (t_next_ns, tool_in_world);
    }

    /// The world a depth source sees now.
    fn scene(&self) -> &Self::Scene;
}

/// What the control core records of one cycle (plain data; a [`RecordSink`] turns it into
/// its own messages).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CycleRecord {
    /// Control cycle time, ns.
    pub stamp_ns: u64,
    /// Measured joint positions the cycle used, rad.
    pub q_measured_rad: [f64; 7],
    /// The command sent to the backend.
    pub command: JointSample,
    /// Capture time of the perception result used, ns; 0 = none yet.
    pub frame_stamp_ns: u64,
    /// Stopping or held by a fault.
    pub hold: bool,
    /// Active faults, [`crate::faults::FaultMonitor::active_bits`].
    pub fault_bits: u32,
    /// End-effector repulsive velocity used, world frame, m/s.
    pub repulsive_ee_in_world_m_s: Vector3<f64>,
    /// Tool point from the measured joints, world frame, m.
    pub tool_in_world: Point3<f64>,
    /// Tool-point distance from its held position, m.
    pub tool_displacement_m: f64,
    /// Joint velocity asked of the trajectory stage, rad/s.
    pub desired_velocity_rad_s: [f64; 7],
}

/// Where a session's records go (the daemon's MCAP recorder, a live view, a test's list).
pub trait RecordSink {
    /// One control cycle (every `record_every_n_cycles`th). Per-cycle path.
    fn cycle(&mut self, record: &CycleRecord);

    /// A fault was raised or cleared. Per-cycle path.
    fn fault(&mut self, event: &FaultEvent);

    /// One perceived frame: the frame, the perception stage that processed it (mask,
    /// control spheres, link poses at capture time) and its result. Frame rate, off the
    /// control thread in realtime.
    fn frame(&mut self, frame: &CapturedFrame, perception: &Perception, result: &PerceptionResult);

    /// Speed and separation monitoring of one cycle (with `safety.enabled`, every
    /// `record_every_n_cycles`th). Per-cycle path. Default: not recorded.
    fn safety(&mut self, record: &crate::ssm::SafetyRecord) {
        let _ = record;
    }

    /// One perceived frame of camera `k` (issue 17; camera 0 is [`RecordSink::frame`], which
    /// the default calls; a sink that records several cameras overrides this).
    fn camera_frame(
        &mut self,
        k: usize,
        frame: &CapturedFrame,
        perception: &Perception,
        result: &PerceptionResult,
    ) {
        if k == 0 {
            self.frame(frame, perception, result);
        }
    }
}

/// Records nothing.
impl RecordSink for () {
    fn cycle(&mut self, _record: &CycleRecord) {}
    fn fault(&mut self, _event: &FaultEvent) {}
    fn frame(&mut self, _: &CapturedFrame, _: &Perception, _: &PerceptionResult) {}
}

/// Records to the sink if there is one.
impl<R: RecordSink> RecordSink for Option<R> {
    fn cycle(&mut self, record: &CycleRecord) {
        if let Some(r) = self {
            r.cycle(record);
        }
    }
    fn fault(&mut self, event: &FaultEvent) {
        if let Some(r) = self {
            r.fault(event);
        }
    }
    fn frame(&mut self, frame: &CapturedFrame, perception: &Perception, result: &PerceptionResult) {
        if let Some(r) = self {
            r.frame(frame, perception, result);
        }
    }
    fn safety(&mut self, record: &crate::ssm::SafetyRecord) {
        if let Some(r) = self {
            r.safety(record);
        }
    }
    fn camera_frame(
        &mut self,
        k: usize,
        frame: &CapturedFrame,
        perception: &Perception,
        result: &PerceptionResult,
    ) {
        if let Some(r) = self {
            r.camera_frame(k, frame, perception, result);
        }
    }
}

/// Records to both sinks (a tee: the daemon's MCAP recorder and its live view).
impl<A: RecordSink, B: RecordSink> RecordSink for (A, B) {
    fn cycle(&mut self, record: &CycleRecord) {
        self.0.cycle(record);
        self.1.cycle(record);
    }
    fn fault(&mut self, event: &FaultEvent) {
        self.0.fault(event);
        self.1.fault(event);
    }
    fn frame(&mut self, frame: &CapturedFrame, perception: &Perception, result: &PerceptionResult) {
        self.0.frame(frame, perception, result);
        self.1.frame(frame, perception, result);
    }
    fn safety(&mut self, record: &crate::ssm::SafetyRecord) {
        self.0.safety(record);
        self.1.safety(record);
    }
    fn camera_frame(
        &mut self,
        k: usize,
        frame: &CapturedFrame,
        perception: &Perception,
        result: &PerceptionResult,
    ) {
        self.0.camera_frame(k, frame, perception, result);
        self.1.camera_frame(k, frame, perception, result);
    }
}
