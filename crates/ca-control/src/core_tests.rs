//! Fault policy of the control core against the lab arm (no sensor, no recorder): results
//! are handed in by the test, a speed-limited arm (below) executes the commands.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::*;
use ca_kin::Chain;

const MS: u64 = 1_000_000;

/// The lab's settings.
struct Lab {
    config: Settings,
}

fn lab(resume_after_ms: f64) -> (Lab, ControlCore<()>) {
    let mut config = Settings::default();
    config.faults.resume_after_ms = resume_after_ms;
    let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
    let chain = Chain::from_urdf_path(urdf.as_ref()).unwrap();
    // The receiver is dropped: fault events are not logged here.
    let (events, _) = crossbeam_channel::bounded(64);
    let controller = Controller::new(&config, chain).unwrap();
    let core = ControlCore::new(&config, controller, (), events, false);
    (Lab { config }, core)
}

/// A position-controlled arm like the simulated LWR (ca-sim): a set-point stepping faster
/// than `max_velocity_rad_s` from the last accepted one is rejected and the arm holds the
/// last accepted one; measured = the accepted set-point one cycle late.
struct SlowArm {
    max_velocity_rad_s: f64,
    accepted: [f64; 7],
    measured: [f64; 7],
}

impl SlowArm {
    fn new(q: [f64; 7], max_velocity_rad_s: f64) -> Self {
        Self {
            max_velocity_rad_s,
            accepted: q,
            measured: q,
        }
    }

    fn measured_rad(&self) -> [f64; 7] {
        self.measured
    }

    fn command(&mut self, q: &[f64; 7], period_ns: u64) -> Result<(), ()> {
        let period_s = period_ns as f64 * 1e-9;
        let ok = q
            .iter()
            .zip(&self.accepted)
            .all(|(c, a)| (c - a).abs() / period_s <= self.max_velocity_rad_s * (1.0 + 1e-6));
        self.measured = self.accepted;
        if ok {
            self.accepted = *q;
        }
        if ok {
            Ok(())
        } else {
            Err(())
        }
    }
}

/// A fresh result whose tool point is pushed sideways at 0.2 m/s.
fn pushing(stamp_ns: u64) -> PerceptionResult {
    let mut r = PerceptionResult {
        stamp_ns,
        count: 1,
        ..PerceptionResult::default()
    };
    r.points[0].min_distance_m = Some(0.2);
    r.points[0].repulsive_in_world_m_s = Vector3::new(0.0, 0.2, 0.0);
    r
}

/// Regression: the command check (every cycle) shared the NaN slot with the frame check and
/// cleared a blind frame's fault in the cycle that raised it, so with
/// `faults.resume_after_ms = 0` the arm moved on at the next cycle, blind.
#[test]
fn a_blind_frame_holds_until_a_good_frame_also_with_an_immediate_resume() {
    let (setup, mut core) = lab(0.0);
    let q = setup.config.start_q_rad;
    let blind = PerceptionResult {
        stamp_ns: MS,
        invalid: true,
        ..PerceptionResult::default()
    };
    core.apply_result(&blind, MS);
    for k in 1..100 {
        let _ = core.cycle(k * MS, &q);
        assert!(core.faults().must_hold(k * MS), "moving again at cycle {k}");
    }
    core.apply_result(&pushing(100 * MS), 100 * MS);
    let _ = core.cycle(100 * MS, &q);
    assert!(!core.faults().must_hold(100 * MS));
    assert_eq!(core.faults().counts().nan, 1);
    assert_eq!(core.faults().counts().total, 1);
}

/// Regression: after the backend rejected a command, the trajectory stage went on from its
/// own state while the arm held its last accepted set-point, so every later command was
/// rejected too (one rejection latched the backend fault for ever). Here the arm's speed
/// limit (0.1 rad/s) is below the stage's, so the stage's own commands get rejected.
#[test]
fn the_stage_resyncs_after_a_rejected_command_and_motion_resumes() {
    let (setup, mut core) = lab(50.0);
    let mut arm = SlowArm::new(setup.config.start_q_rad, 0.1);
    let mut rejected = Vec::new();
    for k in 0..3000u64 {
        let t = k * MS;
        if k % 33 == 0 {
            core.apply_result(&pushing(t), t);
        }
        let q = arm.measured_rad();
        let (out, _) = core.cycle(t, &q);
        let verdict = arm.command(&out.command.position_rad, MS);
        rejected.push(verdict.is_err());
        core.backend_fault(verdict.is_err(), t);
    }
    // Runs of consecutive rejections: (first cycle, length).
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for (k, r) in rejected.iter().enumerate() {
        match runs.last_mut() {
            Some((start, len)) if *r && *start + *len == k => *len += 1,
            _ if *r => runs.push((k, 1)),
            _ => {}
        }
    }
    assert!(!runs.is_empty(), "the arm never rejected a command");
    // Every rejection is followed by an accepted command within two cycles …
    for (start, len) in &runs {
        assert!(*len <= 2, "{len} rejections in a row from cycle {start}");
    }
    // … and the arm moves again after the resume time: it resumed, sped up past the arm's
    // limit and was stopped again.
    assert!(runs.len() >= 2, "{runs:?}");
    assert_eq!(core.faults().counts().backend as usize, runs.len());
}

/// `faults.max_late_cycles` (10 in the lab config) late cycles in a row stop the arm; one on
/// time clears the cause (then the resume time runs).
#[test]
fn consecutive_late_cycles_are_a_fault() {
    let (setup, mut core) = lab(0.0);
    let q = setup.config.start_q_rad;
    core.apply_result(&pushing(0), 0);
    for k in 0..9 {
        core.cycle_timing(true, k * MS);
        let _ = core.cycle(k * MS, &q);
        assert!(!core.faults().must_hold(k * MS), "held at late cycle {k}");
    }
    core.cycle_timing(true, 9 * MS);
    assert!(core.faults().must_hold(9 * MS));
    core.cycle_timing(false, 10 * MS);
    assert!(!core.faults().must_hold(10 * MS));
    assert_eq!(core.faults().counts().late_cycles, 1);
}
