//! The lockstep driver: simulated clock, everything on one thread in a fixed order, as fast
//! as the machine goes. Same config and seed → the same recorded bytes.
//!
//! Per control cycle k at t = k·T: (1) read the measured joints; (2) at frame times capture
//! and perceive (the result becomes usable `perception.lockstep_latency_ms` later, modelling
//! the pipeline delay); (3) apply due results; (4) the control cycle; (5) command the arm,
//! advance the backend's world to t + T.
//!
//! Written against `ca_control`'s traits: any [`DepthSource`] whose scene the
//! [`RobotBackend`] shows it, any [`RecordSink`].

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Result;
use ca_control::{CandidateQueue, JointHistory, Perception, PerceptionResult};
use ca_control::{CapturedFrame, DepthSource, RecordSink, RobotBackend};

use crate::progress::Progress;
use crate::session::{CoreOutcome, DriverReport, RunOptions, Setup};

/// Runs the session in lockstep.
#[allow(clippy::too_many_arguments)] // the session, its three boundaries and the run's flags
pub fn run<S, B, R>(
    setup: &Setup,
    mut perception: Perception,
    mut sources: Vec<S>,
    backend: &mut B,
    mut recorder: R,
    stop: &AtomicBool,
    options: &RunOptions,
) -> Result<(DriverReport, CoreOutcome)>
where
    S: DepthSource,
    B: RobotBackend<Scene = S::Scene>,
    R: RecordSink + Clone,
{
    let config = &setup.config;
    let (events_tx, events) = crossbeam_channel::bounded(64);
    let mut core = setup.core(recorder.clone(), events_tx, false)?;
    let mut frames: Vec<CapturedFrame> = sources
        .iter()
        .map(|s| CapturedFrame::new(s.camera()))
        .collect();
    let mut history = JointHistory::new(4096);
    let mut pending: VecDeque<PerceptionResult> = VecDeque::with_capacity(16);
    let mut result = PerceptionResult::default();
    let mut candidates = CandidateQueue::default();
    let latency_ns = (config.perception.lockstep_latency_ms * 1e6) as u64;
    let mut report = DriverReport {
        cameras: sources.len() as u64,
        ..DriverReport::default()
    };
    let mut progress = Progress::new(options.progress, config.session.duration_s);
    // The first frame is captured one period (plus the camera's phase) in, so no capture
    // time is 0 (0 means "no frame yet" in /ca/control_state, which replay relies on).
    let clocks: Vec<(u64, u64)> = (0..sources.len()).map(|k| setup.frame_clock(k)).collect();
    let mut next_frame_ns: Vec<u64> = clocks.iter().map(|c| c.1).collect();

    for k in 0..setup.cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let t = k * setup.period_ns;
        let q = backend.measured_rad(t);
        history.push(t, &q);
        // Cameras in index order, each on its own clock.
        for (k, (source, frame)) in sources.iter_mut().zip(&mut frames).enumerate() {
            if t < next_frame_ns[k] {
                continue;
            }
            next_frame_ns[k] += clocks[k].0;
            if source.capture(t, backend.scene(), frame)? {
                let stamp = frame.stamp_ns;
                let q_capture = history.at(stamp).unwrap_or(q);
                let started = Instant::now();
                perception.process_camera(k, &frame.depth, stamp, &q_capture, &mut result);
                report
                    .perception_time
                    .record_us(started.elapsed().as_secs_f64() * 1e6);
                report.frames += 1;
                recorder.camera_frame(k, frame, &perception, &result);
                pending.push_back(result);
                candidates.push_from(&mut perception);
            }
        }
        while pending
            .front()
            .is_some_and(|r| r.stamp_ns + latency_ns <= t)
        {
            if let Some(r) = pending.pop_front() {
                core.apply_result(&r, t);
                candidates.apply_next(&mut core);
            }
        }
        crate::session::control_cycle(&mut core, backend, &q, (t, setup.period_ns), &mut report);
        for e in events.try_iter() {
            e.log();
        }
        if k % 64 == 0 {
            progress.tick(
                t as f64 * 1e-9,
                core.latest().min_distance_m(),
                report.frames,
                core.faults().counts().total,
            );
        }
    }
    progress.finish();
    Ok((report, CoreOutcome::of(&core)))
}
