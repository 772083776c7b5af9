//! The lockstep driver: simulated clock, everything on one thread in a fixed order, as fast
//! as the machine goes. Same config and seed → the same recorded bytes.
//!
//! Per control cycle k at t = k·T: (1) read the measured joints; (2) at frame times capture
//! and perceive (the result becomes usable `perception.lockstep_latency_ms` later, modelling
//! the pipeline delay); (3) apply due results; (4) the control cycle; (5) command the arm,
//! advance the scene to t + T, ground truth.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::records::Sink;
use anyhow::Result;
use ca_depth::DepthFrame;

use crate::history::JointHistory;
use crate::perception::{Perception, PerceptionResult};
use crate::plant::Plant;
use crate::progress::Progress;
use crate::sensor::{Capture, SimSensor};
use crate::session::{CoreOutcome, DriverReport, RunOptions, Setup};

/// Runs the session in lockstep.
pub fn run(
    setup: &Setup,
    mut perception: Perception,
    recorder: Option<Sink>,
    stop: &AtomicBool,
    options: &RunOptions,
) -> Result<(DriverReport, CoreOutcome)> {
    let config = &setup.config;
    let (events_tx, events) = crossbeam_channel::bounded(64);
    let mut core = setup.core(recorder.clone(), events_tx, false)?;
    let mut plant = Plant::new(config, setup.chain.clone())?;
    let mut sensor = SimSensor::new(config, &setup.camera, &setup.world_from_camera)?;
    let intrinsics = *setup.camera.intrinsics();
    let mut frame = DepthFrame::new(intrinsics.width, intrinsics.height);
    let mut history = JointHistory::new(4096);
    let mut pending: VecDeque<PerceptionResult> = VecDeque::with_capacity(16);
    let mut result = PerceptionResult::default();
    let latency_ns = (config.perception.lockstep_latency_ms * 1e6) as u64;
    let mut report = DriverReport::default();
    let mut progress = Progress::new(options.progress, config.session.duration_s);
    // The first frame is captured one period in, so no capture time is 0 (0 means "no frame
    // yet" in /ca/control_state, which replay relies on).
    let mut next_frame_ns = setup.frame_period_ns;
    let record_every = u64::from(config.record.every_n_cycles);

    for k in 0..setup.cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let t = k * setup.period_ns;
        let q = plant.measured_rad();
        history.push(t, &q);
        if t >= next_frame_ns {
            next_frame_ns += setup.frame_period_ns;
            let capture = sensor.capture(t, plant.world(), plant.robot_in_world(), &mut frame)?;
            if capture == Capture::Frame {
                let q_capture = history.at(t).unwrap_or(q);
                let started = Instant::now();
                perception.process(&frame, t, &q_capture, &mut result);
                report
                    .perception_time
                    .record_us(started.elapsed().as_secs_f64() * 1e6);
                report.frames += 1;
                if let Some(rec) = &recorder {
                    crate::records::send_frame(
                        rec,
                        &intrinsics,
                        sensor.last_mm(),
                        &perception,
                        &result,
                    );
                }
                pending.push_back(result);
            }
        }
        while pending
            .front()
            .is_some_and(|r| r.stamp_ns + latency_ns <= t)
        {
            if let Some(r) = pending.pop_front() {
                core.apply_result(&r, t);
            }
        }
        plant.cycle(
            &mut core,
            &q,
            (k, t, setup.period_ns),
            record_every,
            &mut report,
            recorder.as_ref(),
        );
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
