//! `ca-daemon replay FILE.mcap`: re-runs perception and control on recorded depth frames and
//! joint states, in lockstep (never paced by the wall clock).
//!
//! Messages are grouped by log time; each group is one instant, handled in the order the
//! live loop used: measured joints → capture/perceive the group's frames → apply the result
//! the recorded cycle used (`/ca/control_state`'s `frame_stamp`; without it, a result is
//! applied `perception.lockstep_latency_ms` after capture) → the control cycle. With
//! `--check`, every recomputed distance and command is compared with the recorded one.
//!
//! Our recordings carry one measured joint state per control cycle: each becomes a cycle.
//! Third-party bags (depth + camera info, joint states optional) get cycles at the control
//! rate from the first frame on; without joint states the simulated arm executes the
//! commands, with them the recorded arm is followed (the commands are computed, not executed).
//!
//! The recording is the cycle's depth source ([`RecordingSource`]) and its joint states the
//! robot backend ([`ReplayArm`]); records go to the same [`RecordSink`] as a live session's.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use ca_control::{CapturedFrame, DepthSource, RecordSink, RobotBackend};
use ca_control::{ControlCore, FaultEvent, JointHistory, Perception, PerceptionResult};
use ca_depth::DepthFrame;
use ca_record::{
    CameraInput, DistancesInput, InputMessage, JointStateInput, JointTopic, Recorder,
    SessionReader, TopicSelection,
};

use crate::cli::ReplayArgs;
use crate::config::{self, Config};
use crate::recording::{RecordingSource, ReplayArm};
use crate::records::Sink;
use crate::session::{self, CoreOutcome, DriverReport, Setup};

/// Tolerance of the command comparison, rad and rad/s (distances compare exactly).
const COMMAND_TOLERANCE: f64 = 1e-9;

/// Largest jump of the frame stamps that synthesised cycles bridge (third-party bags), ns:
/// each cycle is run, so a bag whose first stamp is 0 and the others epoch times would
/// otherwise take hours.
const MAX_STAMP_GAP_NS: u64 = 60 * 1_000_000_000;

/// Runs the subcommand.
pub fn run(args: &ReplayArgs) -> Result<ExitCode> {
    let config = replay_config(args)?;
    let selection = TopicSelection {
        depth: args.depth_topic.clone(),
        camera_info: args.camera_info_topic.clone(),
        joint_states: args.joint_topic.clone(),
        ..TopicSelection::default()
    };
    let reader = SessionReader::open(&args.file, &selection)
        .with_context(|| format!("cannot replay {}", args.file.display()))?;
    let mut replay = Replay::new(config, args, reader.topics())?;
    let wall = Instant::now();
    let mut group: Vec<InputMessage> = Vec::new();
    for item in reader {
        let message = match item {
            Ok(m) => m,
            Err(e) if matches!(e, ca_record::RecordError::Corrupt { .. }) => {
                tracing::warn!("{e}; replaying the readable prefix");
                break;
            }
            Err(e) => {
                tracing::warn!("skipping a message: {e}");
                continue;
            }
        };
        if group
            .first()
            .is_some_and(|g| g.log_time_ns() != message.log_time_ns())
        {
            if let Some(code) = stop(replay.instant(&mut group))? {
                return Ok(code);
            }
        }
        group.push(message);
    }
    if !group.is_empty() {
        if let Some(code) = stop(replay.instant(&mut group))? {
            return Ok(code);
        }
    }
    replay.finish(args, wall.elapsed().as_secs_f64())
}

/// Why a replay stops early: a `--check` mismatch (exit 1) or an error (exit 2).
#[derive(Debug)]
enum Stop {
    Mismatch(String),
    Error(anyhow::Error),
}

impl From<String> for Stop {
    fn from(mismatch: String) -> Self {
        Stop::Mismatch(mismatch)
    }
}

/// Maps the outcome of one instant to "go on", an exit code, or an error.
fn stop(outcome: Result<(), Stop>) -> Result<Option<ExitCode>> {
    match outcome {
        Ok(()) => Ok(None),
        Err(Stop::Mismatch(m)) => {
            eprintln!("ca-daemon: replay --check: {m}");
            Ok(Some(ExitCode::from(1)))
        }
        Err(Stop::Error(e)) => Err(e),
    }
}

/// The config: `--config`, else the one embedded in our recordings, else config/lab.toml.
fn replay_config(args: &ReplayArgs) -> Result<Config> {
    if let Some(path) = &args.config {
        return config::load(path, &[]);
    }
    if let Ok(entries) = ca_record::read_metadata(&args.file) {
        if let Some((_, map)) = entries.iter().find(|(name, _)| name == "ca_config") {
            if let Some(text) = map.get("toml") {
                // Validated before anything of it is used (it names the URDF that is opened).
                const NAME: &str = "config embedded in the recording";
                let config = config::parse_str(text, NAME)?;
                config::validate(&config)
                    .with_context(|| format!("{NAME}: invalid config (pass --config)"))?;
                return Ok(config);
            }
        }
    }
    config::load(Path::new("config/lab.toml"), &[])
}

/// Replay state.
struct Replay {
    setup: Option<Setup>,
    config: Config,
    check: bool,
    record_path: Option<PathBuf>,
    own_recording: bool,
    perception: Option<Perception>,
    core: Option<ControlCore<Option<Sink>>>,
    recorder: Option<Recorder>,
    sender: Option<Sink>,
    arm: ReplayArm,
    /// Every camera's recorded frames (index = camera) and its capture buffer.
    sources: Vec<(RecordingSource, CapturedFrame)>,
    results: VecDeque<PerceptionResult>,
    /// Per-cycle candidates of the queued results, in the same order.
    candidates: ca_control::CandidateQueue,
    recorded_distances: VecDeque<DistancesInput>,
    report: DriverReport,
    joint_names: Option<[String; 7]>,
    next_cycle_ns: Option<u64>,
    checked: u64,
    events: Option<crossbeam_channel::Receiver<FaultEvent>>,
}

impl Replay {
    fn new(config: Config, args: &ReplayArgs, topics: &TopicSelection) -> Result<Self> {
        let arm = ReplayArm::new(JointHistory::new(8192), config.robot.start_q_rad);
        Ok(Self {
            setup: None,
            check: args.check,
            record_path: args.record.clone(),
            own_recording: topics.joint_command.is_some(),
            config,
            perception: None,
            core: None,
            recorder: None,
            sender: None,
            arm,
            sources: Vec::new(),
            results: VecDeque::new(),
            candidates: ca_control::CandidateQueue::default(),
            recorded_distances: VecDeque::new(),
            report: DriverReport::default(),
            joint_names: None,
            next_cycle_ns: None,
            checked: 0,
            events: None,
        })
    }

    /// Builds the stages on the first frame (camera intrinsics come from camera info).
    fn ensure_setup(&mut self, width: u32, height: u32) -> Result<()> {
        if self.setup.is_some() {
            return Ok(());
        }
        let (w, h) = (self.config.camera.width, self.config.camera.height);
        if (w, h) != (width, height) {
            bail!("depth frames are {width}×{height} but the camera is {w}×{h}: pass --config");
        }
        let setup = Setup::new(self.config.clone())?;
        let perception = setup.perception()?;
        if let Some(path) = &self.record_path {
            let rec = setup.recorder(path, perception.point_names())?;
            let extra = setup.extra_camera_models().iter().map(|c| c.1).collect();
            let sink = Sink::new(rec.sender(), true, *setup.camera.intrinsics());
            self.sender = Some(sink.with_extra_cameras(extra));
            self.recorder = Some(rec);
        }
        let (events_tx, events) = crossbeam_channel::bounded(1024);
        self.events = Some(events);
        self.core = Some(setup.core(self.sender.clone(), events_tx, false)?);
        self.joint_names = Some(setup.chain.joint_names().clone());
        if !self.own_recording {
            self.arm
                .simulate(crate::plant::backend(&setup.config, &setup.chain)?);
        }
        let first = (setup.camera.clone(), setup.world_from_camera);
        let others = setup
            .extra_cameras
            .iter()
            .map(|c| (c.camera.clone(), c.world_from_camera));
        self.sources = std::iter::once(first)
            .chain(others)
            .map(|(camera, pose)| {
                let source = RecordingSource::new(camera, pose);
                let frame = CapturedFrame::new(source.camera());
                (source, frame)
            })
            .collect();
        self.perception = Some(perception);
        self.setup = Some(setup);
        Ok(())
    }

    /// Queues camera `k`'s depth frame `d`, which must have the size of the camera the
    /// stages were built for (from the first camera info or the config).
    fn push_frame(&mut self, k: usize, d: &ca_record::DepthInput) -> Result<()> {
        let n = self.sources.len();
        let Some((source, _)) = self.sources.get_mut(k) else {
            bail!(
                "the recording has frames of camera {k} but the config has {n} camera(s) \
                 (key `extra_cameras`): pass --config"
            );
        };
        let (w, h) = (source.camera().width(), source.camera().height());
        if (d.width, d.height) != (w, h) {
            bail!(
                "depth frame of camera {k} at t = {:.3} s is {}×{} but the camera (camera info or config) is {w}×{h}",
                d.stamp_ns as f64 * 1e-9,
                d.width,
                d.height
            );
        }
        let frame = DepthFrame::from_m_f32(d.width, d.height, &d.depth_m)?;
        source.push(d.stamp_ns, frame);
        Ok(())
    }

    /// Handles all messages of one log time.
    fn instant(&mut self, group: &mut Vec<InputMessage>) -> Result<(), Stop> {
        let messages = std::mem::take(group);
        let mut measured: Option<(u64, [f64; 7])> = None;
        let mut command: Option<JointStateInput> = None;
        let mut frame_stamp: Option<u64> = None;
        for m in messages {
            match m {
                InputMessage::CameraInfo(ci) if self.setup.is_none() => {
                    let c = &mut self.config.camera;
                    (c.width, c.height, c.fx, c.fy, c.cx, c.cy) =
                        (ci.width, ci.height, ci.fx, ci.fy, ci.cx, ci.cy);
                    self.ensure_setup(ci.width, ci.height)
                        .context("with the camera info of the recording")
                        .map_err(Stop::Error)?;
                }
                InputMessage::Depth(d) => {
                    self.ensure_setup(d.width, d.height).map_err(Stop::Error)?;
                    self.push_frame(0, &d).map_err(Stop::Error)?;
                }
                InputMessage::Camera(k, CameraInput::Depth(d)) => {
                    // Camera 0's size decides the set-up (as in a one-camera recording).
                    let c = &self.config.camera;
                    let (w, h) = (c.width, c.height);
                    self.ensure_setup(w, h).map_err(Stop::Error)?;
                    self.push_frame(k, &d).map_err(Stop::Error)?;
                }
                InputMessage::JointState(j) => match j.role {
                    JointTopic::Measured => {
                        let names = self.joint_names.clone();
                        let q = names
                            .as_ref()
                            .and_then(|n| j.positions_for(n))
                            .or_else(|| j.position_rad.get(..7).and_then(|s| s.try_into().ok()));
                        if let Some(q) = q {
                            measured = Some((j.log_time_ns, q));
                        }
                    }
                    JointTopic::Command => command = Some(j),
                },
                InputMessage::Distances(d) => self.recorded_distances.push_back(d),
                InputMessage::ControlState(c) => frame_stamp = Some(c.state.frame_stamp_ns),
                _ => {}
            }
        }
        if self.setup.is_none() {
            return Ok(());
        }
        for e in self.events.iter().flat_map(|rx| rx.try_iter()) {
            e.log();
        }
        if self.own_recording {
            if let Some((t, q)) = measured {
                self.cycle(t, q, frame_stamp, command.as_ref())?;
            }
        } else {
            self.synthesized_cycles(measured)?;
        }
        Ok(())
    }

    /// Cycles at the control rate up to the newest frame (third-party bags).
    fn synthesized_cycles(&mut self, measured: Option<(u64, [f64; 7])>) -> Result<(), Stop> {
        if let Some((t, q)) = measured {
            self.arm.history.push(t, &q);
        }
        let newest = self
            .sources
            .iter()
            .filter_map(|(s, _)| s.newest_stamp_ns())
            .max();
        let Some(newest) = newest else {
            return Ok(());
        };
        let period = self.setup.as_ref().map_or(1_000_000, |s| s.period_ns);
        let mut t = *self.next_cycle_ns.get_or_insert(newest);
        if newest.saturating_sub(t) > MAX_STAMP_GAP_NS {
            return Err(Stop::Error(anyhow::anyhow!(
                "depth frame stamps jump from t = {:.3} s to t = {:.3} s: replay runs every \
                 control cycle in between and bridges gaps of at most {} s (re-stamp the bag)",
                t as f64 * 1e-9,
                newest as f64 * 1e-9,
                MAX_STAMP_GAP_NS / 1_000_000_000
            )));
        }
        // Up to the first cycle at or after the newest frame, which perceives it.
        while t < newest.saturating_add(period) {
            let q = self.arm.measured_rad(t);
            self.cycle(t, q, None, None)?;
            t += period;
        }
        self.next_cycle_ns = Some(t);
        Ok(())
    }

    /// One control cycle at `t` with the measured joints `q`.
    fn cycle(
        &mut self,
        t: u64,
        q: [f64; 7],
        frame_stamp: Option<u64>,
        command: Option<&JointStateInput>,
    ) -> Result<(), String> {
        let (Some(setup), Some(perception), Some(core)) =
            (&self.setup, self.perception.as_mut(), self.core.as_mut())
        else {
            return Ok(());
        };
        self.arm.history.push(t, &q);
        // Cameras in index order, as the live drivers take them.
        for (k, (source, frame)) in self.sources.iter_mut().enumerate() {
            while source.capture(t, &(), frame).unwrap_or(false) {
                let stamp = frame.stamp_ns;
                let q_capture = self.arm.history.at(stamp).unwrap_or(q);
                let mut result = PerceptionResult::default();
                let started = Instant::now();
                perception.process_camera(k, &frame.depth, stamp, &q_capture, &mut result);
                self.report
                    .perception_time
                    .record_us(started.elapsed().as_secs_f64() * 1e6);
                self.report.frames += 1;
                self.sender.camera_frame(k, frame, perception, &result);
                if self.check {
                    check_distances(
                        &mut self.recorded_distances,
                        &result,
                        &perception.point_names(),
                    )?;
                }
                self.results.push_back(result);
                self.candidates.push_from(perception);
            }
        }
        let latency_ns = (setup.config.perception.lockstep_latency_ms * 1e6) as u64;
        while let Some(r) = self.results.front() {
            let due = match frame_stamp {
                Some(f) => r.stamp_ns <= f,
                None => r.stamp_ns.saturating_add(latency_ns) <= t,
            };
            if !due {
                break;
            }
            if let Some(r) = self.results.pop_front() {
                core.apply_result(&r, t);
                self.candidates.apply_next(core);
            }
        }
        let (out, _) = core.cycle(t, &q);
        let cmd = out.command;
        if let Some(age_ns) = core.distance_pose_age_ns(t) {
            self.report
                .distance_pose_age
                .record_us(age_ns as f64 * 1e-3);
        }
        // A replay follows the recording: a simulated arm's verdict is not a fault here.
        let _ = self.arm.command(t, &cmd, setup.period_ns);
        if self.report.end_ns == 0 {
            self.report.start_ns = t;
        }
        self.report.end_ns = t + setup.period_ns;
        if let (true, Some(rec)) = (self.check, command) {
            self.checked += 1;
            compare_command(t, &cmd.position_rad, &cmd.velocity_rad_s, rec)?;
        }
        Ok(())
    }

    fn finish(mut self, args: &ReplayArgs, wall_s: f64) -> Result<ExitCode> {
        let Some(core) = self.core.take() else {
            bail!("{}: no depth frames to replay", args.file.display());
        };
        if self.check && self.own_recording && !self.recorded_distances.is_empty() {
            eprintln!(
                "ca-daemon: replay --check: {} recorded distance messages were never recomputed",
                self.recorded_distances.len()
            );
            return Ok(ExitCode::from(1));
        }
        for e in self.events.iter().flat_map(|rx| rx.try_iter()) {
            e.log();
        }
        let outcome = CoreOutcome::of(&core);
        drop(core);
        let dropped = self.sender.take().map_or(0, |s| s.dropped());
        if let Some(r) = self.recorder.take() {
            r.finish().context("recording did not finish cleanly")?;
        }
        let summary = session::summarise(
            &self.report,
            &outcome,
            wall_s,
            dropped,
            self.record_path.as_deref(),
        );
        print!("{}", summary.table());
        if self.check {
            println!(
                "replay --check: {} frames and {} commands match the recording",
                self.report.frames, self.checked
            );
        }
        if let Some(p) = &args.summary_json {
            let json = serde_json::to_string_pretty(&summary)?;
            std::fs::write(p, json + "\n")
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
        Ok(ExitCode::SUCCESS)
    }
}

fn check_distances(
    recorded: &mut VecDeque<DistancesInput>,
    result: &PerceptionResult,
    names: &[String],
) -> Result<(), String> {
    while recorded
        .front()
        .is_some_and(|d| d.stamp_ns < result.stamp_ns)
    {
        recorded.pop_front();
    }
    let Some(rec) = recorded.front() else {
        return Ok(()); // not recorded (third-party bag): nothing to compare
    };
    if rec.stamp_ns != result.stamp_ns {
        return Ok(());
    }
    let now = crate::records::distances(result);
    for (i, (a, b)) in rec.points.iter().zip(&now.points).enumerate() {
        if a != b {
            let name = names.get(i).map_or("?", String::as_str);
            return Err(format!(
                "frame at t = {:.3} s, control point '{name}': recorded {a:?}, recomputed {b:?}",
                result.stamp_ns as f64 * 1e-9
            ));
        }
    }
    if rec.points.len() != now.points.len() {
        return Err(format!(
            "frame at t = {:.3} s: {} recorded control points, {} recomputed",
            result.stamp_ns as f64 * 1e-9,
            rec.points.len(),
            now.points.len()
        ));
    }
    recorded.pop_front();
    Ok(())
}

fn compare_command(
    t: u64,
    position: &[f64; 7],
    velocity: &[f64; 7],
    recorded: &JointStateInput,
) -> Result<(), String> {
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= COMMAND_TOLERANCE)
    };
    if !close(position, &recorded.position_rad) || !close(velocity, &recorded.velocity_rad_s) {
        return Err(format!(
            "command at t = {:.3} s: recorded q {:?} q̇ {:?}, recomputed q {:?} q̇ {:?}",
            t as f64 * 1e-9,
            recorded.position_rad,
            recorded.velocity_rad_s,
            position,
            velocity
        ));
    }
    Ok(())
}
