//! The realtime driver: the control loop paced by the wall clock on its own thread, the
//! depth source and perception on theirs, bounded crossbeam channels between them.
//!
//! ```text
//!  control (1 kHz) ──snapshot @30 Hz──▶ sensor ──frame──▶ perception ──result──▶ control
//!        └──────────── joint states @1 kHz ───────────────▶ perception (history)
//! ```
//! The snapshot is the backend's [`Scene`] at the capture time (what a simulated camera
//! renders; `()` for real ones). The control thread only ever `try_recv`s and pushes to
//! wait-free single-producer rings (`rtrb`: snapshots, joint states, and its records through
//! its own [`RecordSink`]), which never take a lock or wake a thread; snapshot and frame
//! buffers are recycled through return channels, so it allocates nothing per cycle. Written
//! against `ca_control`'s traits only.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::Instant;

use anyhow::{anyhow, Context, Result};
use ca_control::FrameCandidates;
use ca_control::{CapturedFrame, DepthSource, RecordSink, RobotBackend, Scene, Settings};
use ca_control::{ControlCore, FaultEvent, JointHistory, Perception, PerceptionResult};
use crossbeam_channel::{bounded, Receiver, Sender};

use crate::pacer::Pacer;
use crate::progress::Progress;
use crate::session::{CoreOutcome, DriverReport, RunOptions, Setup};
use crate::summary::Histogram;

/// What the source needs to capture one frame: the backend's scene at capture time.
#[derive(Debug)]
struct Snapshot<W> {
    t_ns: u64,
    /// Which camera captures (index into the session's sources).
    camera: usize,
    scene: W,
}

/// Counters shared with the main thread for the progress line (atomics, no locks).
#[derive(Debug, Default)]
struct Shared {
    t_ns: AtomicU64,
    frames: AtomicU64,
    faults: AtomicU64,
    nearest_mm: AtomicU64,
    /// Set by the main thread when a sensor or perception thread ended early (an error or
    /// a panic): the control loop stops at its next cycle, like on a signal.
    abort: AtomicBool,
}

/// Runs the session against the wall clock; gives the backend back at the end. `recorder`
/// takes the perception thread's records, `core_recorder` the control thread's (the daemon
/// gives it a wait-free ring of its own). `sensors`: one source per camera (issue 17), each
/// on its own frame clock (`Setup::frame_clock`).
#[allow(clippy::too_many_arguments)] // the session, its boundaries and the run's flags
pub fn run<S, B, R>(
    setup: &Setup,
    perception: Perception,
    sensors: Vec<S>,
    plant: B,
    recorder: R,
    core_recorder: R,
    stop: &Arc<AtomicBool>,
    options: &RunOptions,
) -> Result<(DriverReport, CoreOutcome, B)>
where
    S: DepthSource + Send + 'static,
    B: RobotBackend<Scene = S::Scene> + Send + 'static,
    R: RecordSink + Clone + Send + 'static,
{
    let (events_tx, events) = bounded::<FaultEvent>(256);

    let n = sensors.len().max(1);
    let (snap_tx, snap_rx) = rtrb::RingBuffer::<Snapshot<S::Scene>>::new(2 * n);
    let (snap_pool_tx, snap_pool_rx) = bounded::<Snapshot<S::Scene>>(3 * n);
    for _ in 0..3 * n {
        let _ = snap_pool_tx.try_send(Snapshot {
            t_ns: 0,
            camera: 0,
            scene: plant.scene().clone(),
        });
    }
    let (frame_tx, frame_rx) = bounded::<(usize, CapturedFrame)>(2 * n);
    // Per camera, its own buffers (the cameras' sizes may differ).
    let (mut frame_pool_tx, mut frame_pool_rx) = (Vec::new(), Vec::new());
    for sensor in &sensors {
        let (tx, rx) = bounded::<CapturedFrame>(3);
        for _ in 0..3 {
            let _ = tx.try_send(CapturedFrame::new(sensor.camera()));
        }
        frame_pool_tx.push(tx);
        frame_pool_rx.push(rx);
    }
    let (joint_tx, joint_rx) = rtrb::RingBuffer::<(u64, [f64; 7])>::new(4096);
    let (result_tx, result_rx) = bounded::<PerceptionResult>(8);
    // Per-cycle candidates (issue 19): filled by perception, swapped into the core, the
    // core's previous package back through a wait-free ring; every buffer made here.
    let (candidates_tx, candidates_rx) = bounded::<FrameCandidates>(CANDIDATE_BUFFERS);
    let (mut candidates_back_tx, candidates_back_rx) =
        rtrb::RingBuffer::<FrameCandidates>::new(CANDIDATE_BUFFERS + 2);
    for buffer in (0..CANDIDATE_BUFFERS).filter_map(|_| perception.candidate_buffer()) {
        let _ = candidates_back_tx.push(buffer);
    }
    let (perf_tx, perf_rx) = bounded::<u64>(64);
    let shared = Arc::new(Shared::default());

    let session = &setup.config.session;
    let (granted_tx, granted_rx) = bounded::<(String, crate::sched::Granted)>(64);
    let sensor_sched = granted_tx.clone();
    let sensor_cpus = session.sensor_cpus.clone();
    let sensor_priority = session.sensor_priority;
    let frame_back = frame_pool_tx.clone();
    let sensor_thread = thread::Builder::new()
        .name("sensor".into())
        .spawn(move || {
            let request = crate::sched::Request {
                role: "sensor",
                priority: sensor_priority,
                cpus: &sensor_cpus,
            };
            let granted = crate::sched::apply_to_current_thread(&request);
            let _ = sensor_sched.try_send(("sensor".into(), granted));
            let pools = (frame_pool_rx, frame_back);
            sensor_loop(sensors, snap_rx, snap_pool_tx, pools, frame_tx)
        })
        .context("cannot spawn the sensor thread")?;
    let rec = recorder.clone();
    // Perception runs on a worker of its own rayon pool: its parallel kernel and self-filter
    // then queue their jobs on that worker's deque, where a thread outside any pool would go
    // through rayon's injector, which allocates a block every 63 calls.
    let pool_sched = granted_tx.clone();
    let (pool_cpus, pool_priority) = (session.perception_cpus.clone(), session.perception_priority);
    let perception_pool = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("perception-{i}"))
        .start_handler(move |i| {
            let request = crate::sched::Request {
                role: "perception",
                priority: pool_priority,
                cpus: &pool_cpus,
            };
            let granted = crate::sched::apply_to_current_thread(&request);
            let _ = pool_sched.try_send((format!("perception-{i}"), granted));
        })
        .build()
        .context("cannot start the perception thread pool")?;
    let perception_thread = thread::Builder::new()
        .name("perception".into())
        .spawn(move || {
            perception_pool.install(|| {
                perception_loop(
                    perception,
                    frame_rx,
                    frame_pool_tx,
                    joint_rx,
                    (result_tx, candidates_tx, candidates_back_rx),
                    perf_tx,
                    rec,
                )
            })
        })
        .context("cannot spawn the perception thread")?;

    let ctl = ControlThread {
        plant,
        snap_tx,
        snap_pool_rx,
        joint_tx,
        result_rx,
        candidates_rx,
        candidates_back_tx,
        shared: Arc::clone(&shared),
        stop: Arc::clone(stop),
    };
    let period_ns = setup.period_ns;
    let clocks: Vec<(u64, u64)> = (0..n).map(|k| setup.frame_clock(k)).collect();
    let cycles = setup.cycles;
    let (priority, control_cpus) = (session.realtime_priority, session.control_cpus.clone());
    let memory_locked = crate::sched::lock_memory(session.lock_memory);
    ca_testkit::set_counting(session.count_allocations);
    // The core is built on the control thread: Ruckig's handle is not `Send`.
    let core_setup = CoreSetup {
        settings: setup.settings.clone(),
        chain: setup.chain.clone(),
        recorder: core_recorder,
        events: events_tx,
    };
    let control_thread = thread::Builder::new()
        .name("control".into())
        .spawn(move || -> Result<(DriverReport, CoreOutcome, B)> {
            let request = crate::sched::Request {
                role: "control",
                priority,
                cpus: &control_cpus,
            };
            let granted = crate::sched::apply_to_current_thread(&request);
            let _ = granted_tx.try_send(("control".into(), granted));
            let core = core_setup.build()?;
            Ok(ctl.run(core, period_ns, &clocks, cycles))
        })
        .context("cannot spawn the control thread")?;

    let mut scheduling = crate::sched::Scheduling {
        memory_locked,
        ..Default::default()
    };
    let mut progress = Progress::new(options.progress, setup.config.session.duration_s);
    let mut perception_time = Histogram::default();
    // Until the control thread ends, however it ends (its loop done, a signal, an error
    // before or in the loop, a panic). A sensor or perception thread that ends first has
    // failed: the control loop is told to stop, and the error is reported after the joins.
    while !control_thread.is_finished() {
        thread::sleep(std::time::Duration::from_millis(20));
        if sensor_thread.is_finished() || perception_thread.is_finished() {
            shared.abort.store(true, Ordering::Relaxed);
        }
        for e in events.try_iter() {
            e.log();
        }
        if collect_granted(&granted_rx, &mut scheduling) {
            scheduling.log();
        }
        for ns in perf_rx.try_iter() {
            perception_time.record_us(ns as f64 * 1e-3);
        }
        let nearest = shared.nearest_mm.load(Ordering::Relaxed);
        progress.tick(
            shared.t_ns.load(Ordering::Relaxed) as f64 * 1e-9,
            (nearest != u64::MAX && nearest != 0).then_some(nearest as f64 * 1e-3 - 1.0),
            shared.frames.load(Ordering::Relaxed),
            shared.faults.load(Ordering::Relaxed),
        );
    }
    progress.finish();
    let control = control_thread
        .join()
        .map_err(|_| anyhow!("the control thread panicked"));
    for e in events.try_iter() {
        e.log();
    }
    // The control thread dropped its senders: the sensor and perception threads drain and end.
    sensor_thread
        .join()
        .map_err(|_| anyhow!("the sensor thread panicked"))??;
    let frames = perception_thread
        .join()
        .map_err(|_| anyhow!("the perception thread panicked"))?;
    for ns in perf_rx.try_iter() {
        perception_time.record_us(ns as f64 * 1e-3);
    }
    let (mut report, outcome, plant) = control??;
    collect_granted(&granted_rx, &mut scheduling);
    report.scheduling = Some(scheduling);
    report.frames = frames;
    report.perception_time = perception_time;
    report.cameras = n as u64;
    Ok((report, outcome, plant))
}

/// Moves the threads' scheduling outcomes that have arrived into `scheduling`; true when the
/// last expected one (the control thread's, sent after the sensor's and the pool's) came.
fn collect_granted(
    granted: &Receiver<(String, crate::sched::Granted)>,
    scheduling: &mut crate::sched::Scheduling,
) -> bool {
    let mut control_arrived = false;
    for (role, g) in granted.try_iter() {
        control_arrived |= role == "control";
        scheduling.threads.insert(role, g);
    }
    control_arrived
}

/// Nanoseconds from `start` to `now` on the monotonic clock.
fn session_ns(start: Instant, now: Instant) -> u64 {
    u64::try_from(now.saturating_duration_since(start).as_nanos()).unwrap_or(u64::MAX)
}

/// What the control thread needs to build its core.
struct CoreSetup<R> {
    settings: Settings,
    chain: ca_kin::Chain,
    recorder: R,
    events: Sender<FaultEvent>,
}

impl<R: RecordSink> CoreSetup<R> {
    fn build(self) -> Result<ControlCore<R>> {
        crate::session::core(&self.settings, self.chain, self.recorder, self.events, true)
    }
}

/// Per-cycle candidate packages in circulation besides the core's and perception's own.
const CANDIDATE_BUFFERS: usize = 3;

/// Where perception's outputs go: results, per-cycle candidates, and the candidate buffers
/// coming back from the control thread.
type PerceptionOutputs = (
    Sender<PerceptionResult>,
    Sender<FrameCandidates>,
    rtrb::Consumer<FrameCandidates>,
);

/// How long the sensor thread sleeps when no snapshot is waiting (the control thread's ring
/// wakes nobody).
const SNAPSHOT_POLL: std::time::Duration = std::time::Duration::from_micros(500);

fn sensor_loop<S: DepthSource>(
    mut sensors: Vec<S>,
    mut snapshots: rtrb::Consumer<Snapshot<S::Scene>>,
    snapshot_pool: Sender<Snapshot<S::Scene>>,
    (frame_pools, frame_backs): (Vec<Receiver<CapturedFrame>>, Vec<Sender<CapturedFrame>>),
    frames: Sender<(usize, CapturedFrame)>,
) -> Result<()> {
    loop {
        let snap = match snapshots.pop() {
            Ok(snap) => snap,
            Err(_) if snapshots.is_abandoned() => break,
            Err(_) => {
                thread::sleep(SNAPSHOT_POLL);
                continue;
            }
        };
        // No free frame buffer: perception is behind, the frame is dropped (the control
        // loop's staleness check sees it).
        let k = snap.camera;
        let source = sensors.get_mut(k).zip(frame_pools.get(k));
        if let Some((sensor, Ok(mut msg))) = source.map(|(s, pool)| (s, pool.try_recv())) {
            if sensor.capture(snap.t_ns, &snap.scene, &mut msg)? {
                let _ = frames.try_send((k, msg));
            } else {
                // No frame: the buffer goes back to the pool (dropped, three "no frame"
                // answers would leave the sensor without buffers for good).
                if let Some(back) = frame_backs.get(k) {
                    let _ = back.try_send(msg);
                }
            }
        }
        let _ = snapshot_pool.try_send(snap);
    }
    Ok(())
}

fn perception_loop<R: RecordSink>(
    mut perception: Perception,
    frames: Receiver<(usize, CapturedFrame)>,
    frame_pools: Vec<Sender<CapturedFrame>>,
    mut joints: rtrb::Consumer<(u64, [f64; 7])>,
    (results, candidates, mut candidates_back): PerceptionOutputs,
    perf: Sender<u64>,
    mut recorder: R,
) -> u64 {
    let mut spare: Option<FrameCandidates> = None;
    let mut history = JointHistory::new(4096);
    let mut result = PerceptionResult::default();
    let mut count = 0;
    for (k, msg) in frames.iter() {
        while let Ok((t, q)) = joints.pop() {
            history.push(t, &q);
        }
        let Some(frame_pool) = frame_pools.get(k) else {
            continue;
        };
        let Some(q) = history.at(msg.stamp_ns) else {
            let _ = frame_pool.try_send(msg);
            continue;
        };
        let started = Instant::now();
        perception.process_camera(k, &msg.depth, msg.stamp_ns, &q, &mut result);
        result.processing_ns = started.elapsed().as_nanos() as u64;
        let _ = perf.try_send(result.processing_ns);
        let _ = results.try_send(result);
        if let Some(mut buffer) = spare.take().or_else(|| candidates_back.pop().ok()) {
            perception.swap_candidates(&mut buffer);
            // Full (the control thread is behind): keep the buffer for the next frame.
            if let Err(e) = candidates.try_send(buffer) {
                spare = Some(e.into_inner());
            }
        }
        count += 1;
        recorder.camera_frame(k, &msg, &perception, &result);
        let _ = frame_pool.try_send(msg);
    }
    count
}

/// Timing of one realtime cycle.
#[derive(Debug, Clone, Copy)]
struct CycleClock<'a> {
    t: u64,
    period_ns: u64,
    /// Per camera: (frame period, first capture), ns.
    frame_clocks: &'a [(u64, u64)],
}

/// Session time after which the control thread's allocations are counted
/// (`session.count_allocations`): the first second holds start-up.
const ALLOCATION_WARM_UP_NS: u64 = 1_000_000_000;

/// The control thread's state.
struct ControlThread<B: RobotBackend> {
    plant: B,
    snap_tx: rtrb::Producer<Snapshot<B::Scene>>,
    snap_pool_rx: Receiver<Snapshot<B::Scene>>,
    joint_tx: rtrb::Producer<(u64, [f64; 7])>,
    result_rx: Receiver<PerceptionResult>,
    candidates_rx: Receiver<FrameCandidates>,
    candidates_back_tx: rtrb::Producer<FrameCandidates>,
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
}

impl<B: RobotBackend> ControlThread<B> {
    fn run<R: RecordSink>(
        mut self,
        mut core: ControlCore<R>,
        period_ns: u64,
        frame_clocks: &[(u64, u64)],
        cycles: u64,
    ) -> (DriverReport, CoreOutcome, B) {
        let mut report = DriverReport::default();
        let mut pacer = Pacer::new(period_ns);
        // First capture one period (plus the camera's phase) in: no capture time is 0 (see
        // lockstep.rs).
        let mut next_frame_ns: Vec<u64> = frame_clocks.iter().map(|c| c.1).collect();
        let session_start = Instant::now();
        let mut last_start = session_start;
        let end_ns = cycles.saturating_mul(period_ns);
        // Allocations on this thread once the first second (start-up, first frames) is over.
        let mut allocations_at_1s = None;
        for k in 0..cycles {
            if self.stop.load(Ordering::Relaxed) || self.shared.abort.load(Ordering::Relaxed) {
                break;
            }
            let late_ns = if k == 0 { 0 } else { pacer.wait_next() };
            let start = Instant::now();
            if k > 0 {
                report
                    .loop_period
                    .record_us((start - last_start).as_secs_f64() * 1e6);
            }
            last_start = start;
            // Session time is the monotonic clock, not the cycle count: a stalled thread
            // sees its depth results age (staleness) and the resume time pass.
            let t = session_ns(session_start, start);
            if t >= end_ns {
                break;
            }
            if allocations_at_1s.is_none() && t >= ALLOCATION_WARM_UP_NS {
                allocations_at_1s = Some(ca_testkit::allocations_this_thread());
            }
            let late = late_ns > period_ns / 2;
            report.deadline_misses += u64::from(late);
            core.cycle_timing(late, t);
            let clock = CycleClock {
                t,
                period_ns,
                frame_clocks,
            };
            self.cycle(&mut core, &clock, &mut next_frame_ns, &mut report);
        }
        if ca_testkit::counting() {
            report.control_thread_allocations =
                allocations_at_1s.map(|base| (ca_testkit::allocations_this_thread() - base) as u64);
        }
        (report, CoreOutcome::of(&core), self.plant)
    }

    fn cycle<R: RecordSink>(
        &mut self,
        core: &mut ControlCore<R>,
        clock: &CycleClock<'_>,
        next_frame_ns: &mut [u64],
        report: &mut DriverReport,
    ) {
        let (t, period_ns) = (clock.t, clock.period_ns);
        let q = self.plant.measured_rad(t);
        let _ = self.joint_tx.push((t, q));
        for (camera, (next, &(frame_period_ns, _))) in
            next_frame_ns.iter_mut().zip(clock.frame_clocks).enumerate()
        {
            if t < *next {
                continue;
            }
            // After a stall, the next capture is one frame period on, not a burst.
            *next = (*next + frame_period_ns).max(t + frame_period_ns / 2);
            if let Ok(mut snap) = self.snap_pool_rx.try_recv() {
                snap.t_ns = t;
                snap.camera = camera;
                snap.scene.copy_from(self.plant.scene());
                if let Err(rtrb::PushError::Full(snap)) = self.snap_tx.push(snap) {
                    drop(snap);
                }
            }
        }
        while let Ok(r) = self.result_rx.try_recv() {
            core.apply_result(&r, t);
        }
        while let Ok(mut c) = self.candidates_rx.try_recv() {
            core.apply_candidates(&mut c);
            // The ring holds every buffer there is: it is never full.
            let _ = self.candidates_back_tx.push(c);
        }
        crate::session::control_cycle(core, &mut self.plant, &q, (t, period_ns), report);
        let s = &self.shared;
        s.t_ns.store(t, Ordering::Relaxed);
        s.frames.store(core.stats().results, Ordering::Relaxed);
        s.faults
            .store(core.faults().counts().total, Ordering::Relaxed);
        let nearest = core
            .latest()
            .min_distance_m()
            .map_or(u64::MAX, |d| ((d + 1.0).max(0.0) * 1e3) as u64);
        s.nearest_mm.store(nearest, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;
    use std::time::Duration;

    /// Issue 20, reproduced 2: a realtime session whose control thread fails before its
    /// loop (here Ruckig rejecting a jerk limit of 0, as `--set
    /// 'trajectory.max_jerk_rad_s3=[0,60,70,70,100,100,100]'` did before the config loader
    /// checked it) hung for ever: the main thread waited for a flag that only the loop set.
    /// The limit is put into an already validated setup, past the loader's check.
    #[test]
    fn a_control_thread_error_ends_the_session_within_seconds() {
        let mut config = crate::config::Config::default();
        config.robot.urdf =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/lwr4.urdf");
        config.session.duration_s = 60.0;
        config.session.realtime_priority = 0;
        let mut setup = Setup::new(config).unwrap();
        // The core is built from the controller's settings (derived from the config).
        setup.settings.trajectory.max_jerk_rad_s3[0] = 0.0;
        let (tx, rx) = crossbeam_channel::bounded(1);
        let started = Instant::now();
        // On a thread of its own: a regression hangs, and the test then fails on the timeout.
        thread::spawn(move || {
            let perception = setup.perception().unwrap();
            let stop = Arc::new(AtomicBool::new(false));
            let options = RunOptions {
                record_path: None,
                progress: false,
            };
            let c = &setup.config;
            let sensor =
                crate::sensor::SimSensor::new(c, &setup.camera, &setup.world_from_camera).unwrap();
            let plant = crate::plant::Plant::new(c, setup.chain.clone(), None).unwrap();
            let none: Option<crate::records::Sink> = None;
            let result = run(
                &setup,
                perception,
                vec![sensor],
                plant,
                none.clone(),
                none,
                &stop,
                &options,
            )
            .map(|_| ());
            let _ = tx.send(result.err().map(|e| format!("{e:#}")));
        });
        let outcome = rx
            .recv_timeout(Duration::from_secs(20))
            .expect("the session did not end within 20 s of a control thread error");
        let err = outcome.expect("the session must end with an error");
        assert!(err.contains("jerk"), "{err}");
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "{:?}",
            started.elapsed()
        );
    }
}
