//! The lockstep driver: simulated clock, a fixed order of everything, as fast as the
//! machine goes. Same config and seed → the same recorded bytes.
//!
//! Per control cycle k at t = k·T: (1) read the measured joints; (2) at frame times capture
//! and perceive (the result becomes usable `perception.lockstep_latency_ms` later, modelling
//! the pipeline delay); (3) apply due results; (4) the control cycle; (5) command the arm,
//! advance the backend's world to t + T.
//!
//! Pipelined when not recording: nothing in step (2) depends on the cycles that run before
//! its result is due, so the frames of cycle k are captured and perceived as a job on a
//! second thread (from a copy of the backend's scene at t and the joints at t) while the
//! cycles k, k+1, … run here; the job is joined at the first cycle that needs it: the one
//! its result is due at, or the next capture, whichever comes first. Its results, candidate
//! packages and counts are then queued in the order the unpipelined driver queues them, so
//! the session's results are the same bit for bit. When recording, a frame's records must
//! go out before its capture cycle's own (the recorded bytes are fixed), so the job is
//! joined at once and records on this thread, as unpipelined.
//!
//! The loop runs on a worker of a rayon pool of its own (rayon's default size): a frame
//! job's parallel render, noise model, self-filter and kernel use that pool, and the loop's
//! thread helps with them while it waits at a join.
//!
//! Written against `ca_control`'s traits: any [`DepthSource`] whose scene the
//! [`RobotBackend`] shows it, any [`RecordSink`].

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use ca_control::{CandidateQueue, ControlCore, FaultEvent, JointHistory, Perception};
use ca_control::{CapturedFrame, DepthSource, PerceptionResult, RecordSink, RobotBackend, Scene};
use crossbeam_channel::Receiver;

use crate::progress::Progress;
use crate::session::{CoreOutcome, DriverReport, RunOptions, Setup};

/// Runs the session in lockstep.
#[allow(clippy::too_many_arguments)] // the session, its three boundaries and the run's flags
pub fn run<S, B, R>(
    setup: &Setup,
    perception: Perception,
    sources: Vec<S>,
    backend: &mut B,
    recorder: R,
    stop: &AtomicBool,
    options: &RunOptions,
) -> Result<(DriverReport, CoreOutcome)>
where
    S: DepthSource + Send,
    B: RobotBackend<Scene = S::Scene> + Send,
    R: RecordSink + Clone + Send,
{
    let pool = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("lockstep-{i}"))
        .build()
        .context("cannot start the lockstep thread pool")?;
    let pipelined = options.record_path.is_none();
    pool.install(|| {
        let mut cameras = Cameras::new(perception, sources, backend.scene().clone());
        let mut driver = Driver::new(setup, backend, recorder, options)?;
        driver.run(&mut cameras, stop, pipelined)?;
        driver.progress.finish();
        Ok((driver.report, CoreOutcome::of(&driver.core)))
    })
}

/// The frame side of the session: the sources, their frame buffers and perception, and
/// what a capture job leaves for the loop. Moves to the job's thread and back.
struct Cameras<S: DepthSource> {
    sources: Vec<S>,
    frames: Vec<CapturedFrame>,
    perception: Perception,
    /// Per camera: whether it captures in the current job.
    due: Vec<bool>,
    /// The backend's scene at the capture time of the current pipelined job.
    scene: S::Scene,
    /// The job's results with the perception time of each, µs, in queue order.
    perceived: Vec<(PerceptionResult, f64)>,
    /// The job's candidate packages (one per result when per-cycle distances are on).
    staged: CandidateQueue,
    result: PerceptionResult,
}

impl<S: DepthSource> Cameras<S> {
    fn new(perception: Perception, sources: Vec<S>, scene: S::Scene) -> Self {
        let frames = sources
            .iter()
            .map(|s| CapturedFrame::new(s.camera()))
            .collect();
        Self {
            due: vec![false; sources.len()],
            perceived: Vec::with_capacity(sources.len()),
            sources,
            frames,
            perception,
            scene,
            staged: CandidateQueue::default(),
            result: PerceptionResult::default(),
        }
    }

    /// Captures and perceives the cameras marked due, in index order, at `t_ns` with the
    /// joints `q` there. `scene`: the backend's (`None`: the job's copy in `self.scene`);
    /// `history`: the joints for frames stamped before `t_ns` (`None`: every frame must be
    /// stamped at `t_ns`, as the pipelined job knows only `q`). Records each frame to
    /// `recorder` right after perceiving it.
    fn capture<R: RecordSink>(
        &mut self,
        (t_ns, q): (u64, &[f64; 7]),
        scene: Option<&S::Scene>,
        history: Option<&JointHistory>,
        mut recorder: Option<&mut R>,
    ) -> Result<()> {
        self.perceived.clear();
        let scene = scene.unwrap_or(&self.scene);
        for (k, (source, frame)) in self.sources.iter_mut().zip(&mut self.frames).enumerate() {
            if !self.due[k] || !source.capture(t_ns, scene, frame)? {
                continue;
            }
            let stamp = frame.stamp_ns;
            let q_capture = match history {
                Some(h) => h.at(stamp).unwrap_or(*q),
                None if stamp == t_ns => *q,
                None => bail!("camera {k}: frame stamped {stamp} ns at capture {t_ns} ns"),
            };
            let started = Instant::now();
            let result = &mut self.result;
            self.perception
                .process_camera(k, &frame.depth, stamp, &q_capture, result);
            let perception_us = started.elapsed().as_secs_f64() * 1e6;
            if let Some(r) = recorder.as_deref_mut() {
                r.camera_frame(k, frame, &self.perception, result);
            }
            self.perceived.push((*result, perception_us));
            self.staged.push_from(&mut self.perception);
        }
        Ok(())
    }
}

/// The loop's side: the control core, the backend and everything queued for them.
struct Driver<'a, B, R: RecordSink> {
    setup: &'a Setup,
    backend: &'a mut B,
    recorder: R,
    core: ControlCore<R>,
    events: Receiver<FaultEvent>,
    history: JointHistory,
    pending: VecDeque<PerceptionResult>,
    candidates: CandidateQueue,
    latency_ns: u64,
    /// Per camera: (frame period, next capture time), ns.
    clocks: Vec<(u64, u64)>,
    report: DriverReport,
    progress: Progress,
}

impl<'a, B: RobotBackend, R: RecordSink + Clone> Driver<'a, B, R> {
    fn new(
        setup: &'a Setup,
        backend: &'a mut B,
        recorder: R,
        options: &RunOptions,
    ) -> Result<Self> {
        let config = &setup.config;
        let (events_tx, events) = crossbeam_channel::bounded(64);
        let cameras = 1 + setup.extra_cameras.len();
        // The first frame is captured one period (plus the camera's phase) in, so no
        // capture time is 0 (0 means "no frame yet" in /ca/control_state, which replay
        // relies on).
        let clocks = (0..cameras).map(|k| setup.frame_clock(k)).collect();
        Ok(Self {
            core: setup.core(recorder.clone(), events_tx, false)?,
            setup,
            backend,
            recorder,
            events,
            history: JointHistory::new(4096),
            pending: VecDeque::with_capacity(16),
            candidates: CandidateQueue::default(),
            latency_ns: (config.perception.lockstep_latency_ms * 1e6) as u64,
            clocks,
            report: DriverReport {
                cameras: cameras as u64,
                ..DriverReport::default()
            },
            progress: Progress::new(options.progress, config.session.duration_s),
        })
    }

    /// The cycles of the session, up to its end or `stop`.
    fn run<S>(&mut self, cams: &mut Cameras<S>, stop: &AtomicBool, pipelined: bool) -> Result<()>
    where
        S: DepthSource<Scene = B::Scene> + Send,
    {
        let mut next = self.begin(0, stop);
        while let Some((k, q)) = next {
            let t = k * self.setup.period_ns;
            if !self.mark_captures(t, &mut cams.due) {
                self.finish(k, &q);
                next = self.begin(k + 1, stop);
            } else if pipelined && self.latency_ns > 0 {
                next = self.window(cams, (k, q), stop)?;
            } else {
                let scene = Some(self.backend.scene());
                cams.capture(
                    (t, &q),
                    scene,
                    Some(&self.history),
                    Some(&mut self.recorder),
                )?;
                self.queue(cams);
                self.finish(k, &q);
                next = self.begin(k + 1, stop);
            }
        }
        Ok(())
    }

    /// Step (1) of cycle `k`: its measured joints; `None` at the session's end or on `stop`.
    fn begin(&mut self, k: u64, stop: &AtomicBool) -> Option<(u64, [f64; 7])> {
        if k >= self.setup.cycles || stop.load(Ordering::Relaxed) {
            return None;
        }
        let t = k * self.setup.period_ns;
        let q = self.backend.measured_rad(t);
        self.history.push(t, &q);
        Some((k, q))
    }

    /// Marks the cameras that capture at `t_ns` (each on its own clock) and moves their
    /// clocks on; whether any does.
    fn mark_captures(&mut self, t_ns: u64, due: &mut [bool]) -> bool {
        let mut any = false;
        for ((period, next), due) in self.clocks.iter_mut().zip(due) {
            *due = t_ns >= *next;
            if *due {
                *next += *period;
                any = true;
            }
        }
        any
    }

    /// Whether some camera captures at `t_ns`.
    fn captures_at(&self, t_ns: u64) -> bool {
        self.clocks.iter().any(|&(_, next)| t_ns >= next)
    }

    /// The capture job of cycle `k` (cameras marked) on the pool while cycles k, k+1, …
    /// run here; joined before the first cycle that needs it (see the module doc), which
    /// it returns with its joints, after steps (1) only (`None`: the session ended first).
    fn window<S>(
        &mut self,
        cams: &mut Cameras<S>,
        (k, q): (u64, [f64; 7]),
        stop: &AtomicBool,
    ) -> Result<Option<(u64, [f64; 7])>>
    where
        S: DepthSource<Scene = B::Scene> + Send,
    {
        let t = k * self.setup.period_ns;
        cams.scene.copy_from(self.backend.scene());
        let (mut job, mut next) = (Ok(()), None);
        let job_side = (&mut *cams, &mut job);
        rayon::in_place_scope(|s| {
            s.spawn(move |_| *job_side.1 = job_side.0.capture::<R>((t, &q), None, None, None));
            self.finish(k, &q);
            next = self.run_until(k + 1, t + self.latency_ns, stop);
        });
        job?;
        self.queue(cams);
        Ok(next)
    }

    /// Runs cycles from `k` until one is at or past `due_ns` or captures; returns it after
    /// its step (1) (`None`: the session ended first).
    fn run_until(&mut self, mut k: u64, due_ns: u64, stop: &AtomicBool) -> Option<(u64, [f64; 7])> {
        loop {
            let (k_now, q) = self.begin(k, stop)?;
            let t = k_now * self.setup.period_ns;
            if t >= due_ns || self.captures_at(t) {
                return Some((k_now, q));
            }
            self.finish(k_now, &q);
            k += 1;
        }
    }

    /// Queues a finished job's results and candidate packages, in its order.
    fn queue<S: DepthSource>(&mut self, cams: &mut Cameras<S>) {
        for (result, perception_us) in cams.perceived.drain(..) {
            self.report.perception_time.record_us(perception_us);
            self.report.frames += 1;
            self.pending.push_back(result);
        }
        self.candidates.take_pending_from(&mut cams.staged);
    }

    /// Steps (3)–(5) of cycle `k` with the measured joints `q`.
    fn finish(&mut self, k: u64, q: &[f64; 7]) {
        let t = k * self.setup.period_ns;
        while self
            .pending
            .front()
            .is_some_and(|r| r.stamp_ns + self.latency_ns <= t)
        {
            if let Some(r) = self.pending.pop_front() {
                self.core.apply_result(&r, t);
                self.candidates.apply_next(&mut self.core);
            }
        }
        let timing = (t, self.setup.period_ns);
        crate::session::control_cycle(&mut self.core, self.backend, q, timing, &mut self.report);
        for e in self.events.try_iter() {
            e.log();
        }
        if k.is_multiple_of(64) {
            self.progress.tick(
                t as f64 * 1e-9,
                self.core.latest().min_distance_m(),
                self.report.frames,
                self.core.faults().counts().total,
            );
        }
    }
}
