//! A session: builds every stage from the config, runs the chosen driver (lockstep or
//! realtime) on the simulated Kinect and LWR, finishes the recording and assembles the
//! summary. This is the wiring: the drivers know only the traits of `ca_control::io`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use ca_control::{ControlCore, Controller, FaultEvent, Perception, RecordSink, RobotBackend};
use ca_control::{FaultPolicy, Settings};
use ca_depth::Camera;
use ca_kin::Chain;
use ca_record::{Recorder, RecorderConfig};
use ca_sim::GroundTruthSample;
use nalgebra::Isometry3;

use crate::config::{ClockMode, Config};
use crate::plant::Plant;
use crate::records::Sink;
use crate::sensor::SimSensor;
use crate::summary::{Histogram, Summary};

/// Frame id of the depth camera in recordings.
pub const CAMERA_FRAME: &str = "camera_depth_optical_frame";

/// Everything a driver needs, built once.
#[derive(Debug)]
pub struct Setup {
    /// The validated config.
    pub config: Config,
    /// The arm.
    pub chain: Chain,
    /// The depth camera.
    pub camera: Camera,
    /// Camera pose in the world.
    pub world_from_camera: Isometry3<f64>,
    /// Control period, ns.
    pub period_ns: u64,
    /// Camera frame period, ns.
    pub frame_period_ns: u64,
    /// Number of control cycles to run.
    pub cycles: u64,
    /// The controller's settings (from the config).
    pub settings: Settings,
    /// Cameras 1.. (`[[extra_cameras]]`); camera 0 is `camera`.
    pub extra_cameras: Vec<CameraSetup>,
    /// Capture time of camera 0's first frame, ns: one period plus its phase.
    pub first_frame_ns: u64,
}

/// One further camera of a session.
#[derive(Debug, Clone)]
pub struct CameraSetup {
    /// The camera model.
    pub camera: Camera,
    /// Its pose in the world.
    pub world_from_camera: Isometry3<f64>,
    /// Frame period, ns.
    pub frame_period_ns: u64,
    /// Capture time of its first frame, ns (one period plus its phase).
    pub first_frame_ns: u64,
}

impl Setup {
    /// Validates the config (again: replay changes the camera from the recording's camera
    /// info), loads the URDF, checks the limits against it and derives the camera and
    /// timing from the config.
    pub fn new(config: Config) -> Result<Self> {
        crate::config::validate(&config)?;
        let chain = Chain::from_urdf_path(&config.robot.urdf)
            .with_context(|| format!("key `robot.urdf` ({})", config.robot.urdf.display()))?;
        crate::config::check_against_urdf(&config, &chain)?;
        let camera = Camera::new(config.camera.intrinsics()).context("key `camera`")?;
        let world_from_camera = config.camera.world_from_camera().context("key `camera`")?;
        let period_ns = (1e9 / config.session.control_rate_hz).round() as u64;
        let cycles = (config.session.duration_s * 1e9 / period_ns as f64).round() as u64;
        let frame_period_ns = config.camera.frame_period_ns();
        let mut extra_cameras = Vec::with_capacity(config.extra_cameras.len());
        for (i, c) in config.extra_cameras.iter().enumerate() {
            let key = || format!("key `extra_cameras[{i}]`");
            extra_cameras.push(CameraSetup {
                camera: Camera::new(c.intrinsics()).with_context(key)?,
                world_from_camera: c.world_from_camera().with_context(key)?,
                frame_period_ns: c.frame_period_ns(),
                first_frame_ns: c.frame_period_ns() + (c.phase_ms * 1e6).round() as u64,
            });
        }
        let first_frame_ns = frame_period_ns + (config.camera.phase_ms * 1e6).round() as u64;
        Ok(Self {
            extra_cameras,
            first_frame_ns,
            settings: settings(&config, period_ns, frame_period_ns, &world_from_camera),
            frame_period_ns,
            config,
            chain,
            camera,
            world_from_camera,
            period_ns,
            cycles,
        })
    }

    /// The perception stage.
    pub fn perception(&self) -> Result<Perception> {
        let mut cameras = vec![(self.camera.clone(), self.world_from_camera)];
        cameras.extend(
            self.extra_cameras
                .iter()
                .map(|c| (c.camera.clone(), c.world_from_camera)),
        );
        let mut perception =
            Perception::with_cameras(&self.config.perception, self.chain.clone(), &cameras)?;
        let kinects = std::iter::once(&self.config.camera).chain(&self.config.extra_cameras);
        for (k, kinect) in kinects.enumerate() {
            if let Some(noise) = depth_noise(kinect) {
                perception
                    .set_depth_noise(k, &noise, &self.config.perception)
                    .with_context(|| format!("camera {k}"))?;
            }
        }
        if self.config.perception.distance_rate_hz > 0.0 {
            perception.enable_per_cycle(ca_control::per_cycle::margin_m(&self.settings))?;
            if !self.extra_cameras.is_empty() {
                let rate_hz = self
                    .config
                    .perception
                    .multi_camera_distance_rate_hz
                    .min(self.config.perception.distance_rate_hz);
                tracing::info!(
                    "several cameras: each control point's per-cycle distance at {rate_hz} Hz, \
                     the points in turn (perception.multi_camera_distance_rate_hz)"
                );
            }
        }
        Ok(perception)
    }

    /// Poses and intrinsics of the cameras 1, 2, … (what the recording needs of them).
    pub fn extra_camera_models(&self) -> Vec<(Isometry3<f64>, ca_depth::CameraIntrinsics)> {
        self.extra_cameras
            .iter()
            .map(|c| (c.world_from_camera, *c.camera.intrinsics()))
            .collect()
    }

    /// Frame clock of camera `k`: (period, first capture time), ns.
    pub fn frame_clock(&self, k: usize) -> (u64, u64) {
        match k.checked_sub(1).and_then(|i| self.extra_cameras.get(i)) {
            Some(c) => (c.frame_period_ns, c.first_frame_ns),
            None => (self.frame_period_ns, self.first_frame_ns),
        }
    }

    /// The control core.
    pub fn core<R: RecordSink>(
        &self,
        recorder: R,
        events: crossbeam_channel::Sender<FaultEvent>,
        measure_overrun: bool,
    ) -> Result<ControlCore<R>> {
        core(
            &self.settings,
            self.chain.clone(),
            recorder,
            events,
            measure_overrun,
        )
    }

    /// Starts a recorder at `path` with this session's names.
    pub fn recorder(&self, path: &Path, point_names: Vec<String>) -> Result<Recorder> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let rc = self.recorder_config(path, point_names)?;
        Recorder::start(rc).with_context(|| format!("cannot record to {}", path.display()))
    }

    /// The live view of `[live]` (issue 16) with the recording's encoder, bound and
    /// serving; `None` when it is off.
    pub fn live_view(&self, perception: &Perception) -> Result<Option<crate::live::LiveView>> {
        if !self.config.live.enabled {
            return Ok(None);
        }
        let rc = self.recorder_config(Path::new(""), perception.point_names())?;
        let statics = crate::records::static_records(
            &self.world_from_camera,
            CAMERA_FRAME,
            self.camera.intrinsics(),
        );
        // The camera mounts (camera 0's, then one record with the others'): what a new
        // `/tf_static` subscriber is sent.
        let extra = self.extra_camera_models();
        let extra_mounts = crate::records::extra_static_records(&extra, CAMERA_FRAME);
        let mounts = statics
            .into_iter()
            .take(1)
            .chain(extra_mounts.into_iter().take(1));
        let cameras: Vec<_> = std::iter::once(*self.camera.intrinsics())
            .chain(extra.iter().map(|(_, k)| *k))
            .collect();
        let view = crate::live::LiveView::start(
            &self.config.live,
            ca_record::Encoder::new(&rc),
            mounts.collect(),
            &cameras,
        )?;
        Ok(Some(view))
    }

    /// The recorder settings of this session (frames, names, config metadata).
    fn recorder_config(&self, path: &Path, point_names: Vec<String>) -> Result<RecorderConfig> {
        let mut rc = RecorderConfig::new(path);
        rc.queue_capacity = self.config.record.queue_capacity;
        rc.camera_frame = CAMERA_FRAME.into();
        rc.joint_names = self.chain.joint_names().clone();
        rc.control_point_names = point_names;
        rc.safety_channel = self.config.safety.enabled;
        rc.extra_cameras = self.extra_cameras.len();
        let toml = toml::to_string(&self.config).context("cannot serialise the config")?;
        rc.metadata = vec![(
            "ca_config".to_string(),
            std::collections::BTreeMap::from([("toml".to_string(), toml)]),
        )];
        Ok(rc)
    }
}

/// The controller's settings of `config`: its `[perception]`, `[control]` and `[trajectory]`
/// sections, the fault policy of `[faults]`, the start pose and the rates.
fn settings(
    config: &Config,
    period_ns: u64,
    frame_period_ns: u64,
    world_from_camera: &Isometry3<f64>,
) -> Settings {
    let cam = &config.camera;
    Settings {
        start_q_rad: config.robot.start_q_rad,
        period_ns,
        frame_period_ns,
        perception: config.perception.clone(),
        control: config.control.clone(),
        trajectory: config.trajectory.clone(),
        faults: FaultPolicy {
            stale_frame_ms: config.faults.stale_frame_ms,
            resume_after_ms: config.faults.resume_after_ms,
            max_late_cycles: config.faults.max_late_cycles,
        },
        record_every_n_cycles: config.record.every_n_cycles,
        safety: config.safety.clone(),
        depth_uncertainty: depth_uncertainty(cam, world_from_camera),
    }
}

/// SSM's Z_d model: the simulated Kinect's own noise model (ca-sim `kinect.rs`), whether or
/// not the simulation applies it.
pub fn depth_uncertainty(
    cam: &ca_sim::KinectConfig,
    world_from_camera: &Isometry3<f64>,
) -> ca_control::DepthUncertainty {
    ca_control::DepthUncertainty {
        camera_from_world: world_from_camera.inverse(),
        axial_sigma_const_m: cam.axial_sigma_const_m,
        axial_sigma_quad_per_m: cam.axial_sigma_quad_per_m,
        axial_sigma_offset_m: cam.axial_sigma_offset_m,
        disparity_scale_m: cam.disparity_steps_per_px * cam.fx * cam.baseline_m,
    }
}

/// Builds a control core (on the thread that runs it: the Ruckig backend is not `Send`).
pub fn core<R: RecordSink>(
    settings: &Settings,
    chain: Chain,
    recorder: R,
    events: crossbeam_channel::Sender<FaultEvent>,
    measure_overrun: bool,
) -> Result<ControlCore<R>> {
    let controller = Controller::new(settings, chain)?;
    Ok(ControlCore::new(
        settings,
        controller,
        recorder,
        events,
        measure_overrun,
    ))
}

/// The backend side of control cycle `t_ns`, shared by the lockstep and realtime drivers:
/// run the core's cycle on the measured joints `q`, send its command to the backend (a
/// rejection is a backend fault), let the backend's world move on one period.
pub fn control_cycle<B: RobotBackend, R: RecordSink>(
    core: &mut ControlCore<R>,
    backend: &mut B,
    q: &[f64; 7],
    (t_ns, period_ns): (u64, u64),
    report: &mut DriverReport,
) {
    let (out, _status) = core.cycle(t_ns, q);
    let (command, tool) = (out.command, out.tool_in_world);
    if let Some(age_ns) = core.distance_pose_age_ns(t_ns) {
        report.distance_pose_age.record_us(age_ns as f64 * 1e-3);
    }
    let verdict = backend.command(t_ns, &command, period_ns);
    core.backend_fault(verdict.is_err(), t_ns);
    backend.advance(t_ns + period_ns, &tool);
    report.end_ns = t_ns + period_ns;
}

/// Options of one run from the command line.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Where to record; `None` = do not record.
    pub record_path: Option<PathBuf>,
    /// Print progress while running.
    pub progress: bool,
}

/// Ground-truth statistics over a session.
#[derive(Debug, Clone, Copy, Default)]
pub struct TruthStats {
    /// Smallest robot–obstacle distance seen, metres.
    pub min_distance_m: Option<f64>,
    /// Rising edges of contact.
    pub collisions: u64,
    in_contact: bool,
    /// Speed and separation monitoring against ground truth (`ssm_truth.rs`).
    pub ssm: crate::ssm_truth::SsmTruthStats,
}

impl TruthStats {
    /// Adds one sample.
    pub fn add(&mut self, s: &GroundTruthSample) {
        let Some(d) = s.obstacle_m else {
            self.in_contact = false;
            return;
        };
        self.min_distance_m = Some(self.min_distance_m.map_or(d, |m| m.min(d)));
        let contact = d <= 0.0;
        if contact && !self.in_contact {
            self.collisions += 1;
        }
        self.in_contact = contact;
    }
}

/// What a driver measured, besides the core's statistics.
#[derive(Debug, Default)]
pub struct DriverReport {
    /// Frames perceived.
    pub frames: u64,
    /// Realtime cycles that started more than half a period late.
    pub deadline_misses: u64,
    /// Time between cycle starts, µs.
    pub loop_period: Histogram,
    /// Perception time per frame, µs.
    pub perception_time: Histogram,
    /// Per cycle: age of the arm pose behind the distances used, µs (issue 19).
    pub distance_pose_age: Histogram,
    /// Ground truth.
    pub truth: TruthStats,
    /// Session time of the first cycle, ns (0 for our sessions; a replayed third-party bag
    /// starts at its own epoch).
    pub start_ns: u64,
    /// Session time reached, ns.
    pub end_ns: u64,
    /// Realtime only: what the threads were granted (priorities, affinity, locked memory).
    pub scheduling: Option<crate::sched::Scheduling>,
    /// Realtime with `session.count_allocations`: allocations made on the control thread
    /// after its first second.
    pub control_thread_allocations: Option<u64>,
    /// Depth sources the driver ran (0 = not set: one).
    pub cameras: u64,
}

/// What the control core ends a session with (the core itself stays on its thread: the
/// Ruckig backend is not `Send`).
#[derive(Debug, Clone, Copy)]
pub struct CoreOutcome {
    /// The core's statistics.
    pub stats: ca_control::CoreStats,
    /// Fault counts.
    pub faults: ca_control::FaultCounts,
}

impl CoreOutcome {
    /// Takes the outcome of `core`.
    pub fn of<R: RecordSink>(core: &ControlCore<R>) -> Self {
        Self {
            stats: *core.stats(),
            faults: core.faults().counts(),
        }
    }
}

/// Set by Ctrl-C / SIGTERM; every driver polls it once per cycle.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&flag))
            .context("cannot install signal handler")?;
    }
    Ok(flag)
}

/// Runs a session to the end (or to Ctrl-C) and returns its summary.
pub fn run(config: Config, options: &RunOptions) -> Result<Summary> {
    let setup = Setup::new(config)?;
    let perception = setup.perception()?;
    let recorder = match &options.record_path {
        Some(p) => Some(setup.recorder(p, perception.point_names())?),
        None => None,
    };
    let blocking = setup.config.session.clock == ClockMode::Lockstep;
    let intrinsics = *setup.camera.intrinsics();
    let extra_intrinsics = setup.extra_camera_models().iter().map(|c| c.1).collect();
    let sender = recorder
        .as_ref()
        .map(|r| Sink::new(r.sender(), blocking, intrinsics).with_extra_cameras(extra_intrinsics));
    if let Some(rec) = &sender {
        crate::records::send_static(
            rec,
            &setup.world_from_camera,
            CAMERA_FRAME,
            setup.camera.intrinsics(),
        );
        crate::records::send_extra_static(rec, &setup.extra_camera_models(), CAMERA_FRAME);
    }
    let stop = stop_flag()?;
    let wall = Instant::now();
    let source = SimSensor::new(&setup.config, &setup.camera, &setup.world_from_camera)?;
    let mut extra_sources = Vec::with_capacity(setup.extra_cameras.len());
    for (c, kinect) in setup.extra_cameras.iter().zip(&setup.config.extra_cameras) {
        extra_sources.push(SimSensor::with_kinect(
            &setup.config,
            kinect,
            &c.camera,
            &c.world_from_camera,
        )?);
    }
    // In realtime, the control thread's producers (the plant side, the core) each get their
    // own wait-free ring to the recorder.
    let control_thread_sink = || match setup.config.session.clock {
        ClockMode::Lockstep => sender.clone(),
        ClockMode::Realtime => sender
            .as_ref()
            .map(|r| r.ring(setup.config.record.queue_capacity)),
    };
    let mut plant = Plant::new(&setup.config, setup.chain.clone(), control_thread_sink())?;
    if setup.config.live.enabled && setup.config.session.clock == ClockMode::Lockstep {
        tracing::warn!("the live view serves realtime sessions only; this one is lockstep");
    }
    let mut live_dropped = None;
    let (mut report, outcome) = match setup.config.session.clock {
        ClockMode::Lockstep => crate::lockstep::run(
            &setup,
            perception,
            std::iter::once(source).chain(extra_sources).collect(),
            &mut plant,
            sender.clone(),
            &stop,
            options,
        )?,
        ClockMode::Realtime => {
            let live = setup.live_view(&perception)?;
            let live_sink = || -> Option<crate::live::LiveSink> {
                live.as_ref().and_then(crate::live::LiveView::sink)
            };
            let (report, outcome, back) = crate::realtime::run(
                &setup,
                perception,
                std::iter::once(source).chain(extra_sources).collect(),
                plant,
                (sender.clone(), live_sink()),
                (control_thread_sink(), live_sink()),
                &stop,
                options,
            )?;
            live_dropped = live.map(crate::live::LiveView::finish);
            plant = back;
            (report, outcome)
        }
    };
    report.truth = plant.truth();
    let wall_s = wall.elapsed().as_secs_f64();
    let mut dropped = sender.as_ref().map_or(0, Sink::dropped);
    drop(sender);
    if let Some(r) = recorder {
        let stats = r.finish().context("recording did not finish cleanly")?;
        dropped = dropped.max(stats.dropped);
    }
    if stop.load(Ordering::Relaxed) {
        tracing::info!("stopped by signal; recording finished");
    }
    let mut summary = summarise(
        &report,
        &outcome,
        wall_s,
        dropped,
        options.record_path.as_deref(),
    );
    summary.live_dropped = live_dropped;
    Ok(summary)
}

/// Assembles the summary from a driver's report and the core.
pub fn summarise(
    report: &DriverReport,
    outcome: &CoreOutcome,
    wall_s: f64,
    records_dropped: u64,
    recording: Option<&Path>,
) -> Summary {
    let stats = &outcome.stats;
    let duration_s = report.end_ns.saturating_sub(report.start_ns) as f64 * 1e-9;
    Summary {
        duration_s,
        frames: report.frames,
        cycles: stats.cycles,
        deadline_misses: report.deadline_misses,
        loop_period_us: report.loop_period.stats(),
        perception_time_us: report.perception_time.stats(),
        min_control_point_distance_m: stats.min_control_point_distance_m,
        ground_truth_min_distance_m: report.truth.min_distance_m,
        collisions: report.truth.collisions,
        faults: outcome.faults,
        records_dropped,
        max_tool_displacement_m: stats.max_tool_displacement_m,
        max_control_point_speed_m_s: stats.max_control_point_speed_m_s,
        final_tool_position_error_m: stats.last_tool_displacement_m,
        speed_factor: if wall_s > 0.0 {
            duration_s / wall_s
        } else {
            0.0
        },
        recording: recording.map(|p| p.display().to_string()),
        scheduling: report.scheduling.clone(),
        control_thread_allocations: report.control_thread_allocations,
        live_dropped: None,
        ssm_reduced_s: stats.ssm_reduced_s,
        ssm_protective_stops: stats.ssm_protective_stops,
        contact_approach_speed_max_m_s: report.truth.ssm.contact_approach_speed_max_m_s,
        ground_truth_ssm_violations: report.truth.ssm.violations,
        distance_updates: stats.distance_updates,
        distance_pose_age_us: report.distance_pose_age.stats(),
        max_command_jerk_rad_s3: stats.max_command_jerk_rad_s3,
        cameras: report.cameras.max(1),
        collisions_arm_not_approaching: report.truth.ssm.collisions_arm_not_approaching,
    }
}

/// The noise model of a simulated Kinect as perception's filters read it (issue 17); `None`
/// with its noise off (exact frames need no tolerance).
pub(crate) fn depth_noise(kinect: &ca_sim::KinectConfig) -> Option<ca_depth::DepthNoise> {
    kinect.noise.then_some(ca_depth::DepthNoise {
        sigma_const_m: kinect.axial_sigma_const_m,
        sigma_quad_per_m: kinect.axial_sigma_quad_per_m,
        sigma_offset_m: kinect.axial_sigma_offset_m,
        disparity_scale_m: kinect.disparity_steps_per_px * kinect.fx * kinect.baseline_m,
    })
}
