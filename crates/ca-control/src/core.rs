//! One control cycle around the control law: perception results in, fault policy, the
//! controller, statistics. Shared by the lockstep, realtime and replay drivers so they run
//! the very same per-cycle code.
//!
//! Per cycle: no allocation, no I/O, no lock, no panic (records go to the [`RecordSink`],
//! in the daemon's realtime driver the core's own wait-free ring; fault events to a bounded
//! channel with `try_send`).

use ca_traj::Status;
use nalgebra::Vector3;

use crate::controller::{ControlInput, ControlOutput, Controller};
use crate::faults::{FaultEdge, FaultKind, FaultMonitor, LateCycles};
use crate::io::{CycleRecord, RecordSink};
use crate::per_cycle::{FrameCandidates, PerCycle};
use crate::perception::{PerceptionResult, PointResult, MAX_POINTS};
use crate::settings::Settings;
use crate::ssm::SafetyState;

/// Statistics the summary is made of, updated per cycle.
#[derive(Debug, Clone, Copy, Default)]
pub struct CoreStats {
    /// Control cycles run.
    pub cycles: u64,
    /// Perception results applied.
    pub results: u64,
    /// Smallest perceived control-point distance, metres.
    pub min_control_point_distance_m: Option<f64>,
    /// Largest tool-point distance from its held pose, metres.
    pub max_tool_displacement_m: f64,
    /// Tool-point distance from its held pose in the last cycle, metres.
    pub last_tool_displacement_m: f64,
    /// Largest control-point speed from the measured joint states, m/s.
    pub max_control_point_speed_m_s: f64,
    /// Time speed and separation monitoring capped an approach (mode avoid), s.
    pub ssm_reduced_s: f64,
    /// Protective stops begun by speed and separation monitoring (mode stop).
    pub ssm_protective_stops: u64,
    /// Cycles whose control-point distances were all evaluated at that cycle's measured
    /// pose (per-cycle distances, issue 19).
    pub distance_updates: u64,
    /// Largest joint jerk of the commands, |Δ acceleration| over one period, rad/s³.
    pub max_command_jerk_rad_s3: f64,
}

/// The control core, recording to `R`.
#[derive(Debug)]
pub struct ControlCore<R: RecordSink> {
    controller: Controller,
    faults: FaultMonitor,
    latest: PerceptionResult,
    stale_ns: u64,
    frame_period_ns: u64,
    measure_overrun: bool,
    input: ControlInput,
    out: ControlOutput,
    stats: CoreStats,
    recorder: R,
    record_every: u64,
    events: crossbeam_channel::Sender<FaultEvent>,
    first_cycle_ns: Option<u64>,
    /// The backend rejected the last command: restart the trajectory stage at the measured
    /// joints before the next command.
    resync: bool,
    late: LateCycles,
    per_cycle: PerCycle,
    /// The previous command's acceleration, for the jerk statistic.
    last_acceleration_rad_s2: Option<[f64; 7]>,
    period_s: f64,
}

/// A fault edge for the log, sent through a bounded channel so the control thread never
/// writes to the terminal itself.
#[derive(Debug, Clone, Copy)]
pub struct FaultEvent {
    /// Session time, ns.
    pub t_ns: u64,
    /// Which fault and whether it was raised or cleared.
    pub edge: FaultEdge,
    /// Why.
    pub why: &'static str,
}

impl FaultEvent {
    /// Logs the event (call from a thread that may do I/O).
    pub fn log(&self) {
        let t_s = self.t_ns as f64 * 1e-9;
        let fault = self.edge.kind.name();
        if self.edge.active {
            tracing::warn!(t_s, fault, "fault raised: {}; stopping the arm", self.why);
        } else {
            tracing::info!(t_s, fault, "fault cleared");
        }
    }
}

impl<R: RecordSink> ControlCore<R> {
    /// `measure_overrun`: raise perception-overrun faults from measured processing time
    /// (realtime only; lockstep and replay results carry no wall time).
    pub fn new(
        config: &Settings,
        controller: Controller,
        recorder: R,
        events: crossbeam_channel::Sender<FaultEvent>,
        measure_overrun: bool,
    ) -> Self {
        let resume = config.faults.resume_after_ms;
        let q0 = config.start_q_rad;
        let per_cycle = PerCycle::new(config, controller.chain(), controller.control_points());
        Self {
            per_cycle,
            last_acceleration_rad_s2: None,
            period_s: config.period_ns as f64 * 1e-9,
            controller,
            faults: FaultMonitor::new((resume >= 0.0).then_some((resume * 1e6) as u64)),
            latest: PerceptionResult::default(),
            stale_ns: (config.faults.stale_frame_ms * 1e6) as u64,
            frame_period_ns: config.frame_period_ns,
            measure_overrun,
            input: ControlInput {
                q_measured_rad: q0,
                repulsive_ee_in_world_m_s: Vector3::zeros(),
                repulsive_in_world_m_s: [Vector3::zeros(); MAX_POINTS],
                hold: false,
                now_ns: 0,
                obstacles: [PointResult::default(); MAX_POINTS],
            },
            out: ControlOutput::default(),
            stats: CoreStats::default(),
            recorder,
            record_every: u64::from(config.record_every_n_cycles.max(1)),
            events,
            first_cycle_ns: None,
            resync: false,
            late: LateCycles::new(config.faults.max_late_cycles),
        }
    }

    /// Statistics so far.
    pub fn stats(&self) -> &CoreStats {
        &self.stats
    }

    /// Fault monitor (counts for the summary).
    pub fn faults(&self) -> &FaultMonitor {
        &self.faults
    }

    /// The latest applied perception result.
    pub fn latest(&self) -> &PerceptionResult {
        &self.latest
    }

    /// Hands a new perception result to the loop at `now_ns`.
    pub fn apply_result(&mut self, result: &PerceptionResult, now_ns: u64) {
        if result.stamp_ns < self.latest.stamp_ns && self.stats.results > 0 {
            return; // out of order: keep the newer one
        }
        self.latest = *result;
        self.per_cycle.frame_applied(result);
        self.stats.results += 1;
        self.set_fault(
            FaultKind::Nan,
            result.invalid,
            now_ns,
            "non-finite or blind frame",
        );
        self.set_fault(
            FaultKind::BlindWindow,
            result.blind,
            now_ns,
            "a control point cannot see: too many pixels without depth in its window",
        );
        let overrun = self.measure_overrun && result.processing_ns > self.frame_period_ns;
        self.set_fault(
            FaultKind::PerceptionOverrun,
            overrun,
            now_ns,
            "perception took longer than a frame period",
        );
        if !result.invalid {
            if let Some(d) = result.min_distance_m() {
                let m = self
                    .stats
                    .min_control_point_distance_m
                    .map_or(d, |m| m.min(d));
                self.stats.min_control_point_distance_m = Some(m);
            }
        }
    }

    /// Hands the per-cycle candidates of the latest applied result to the loop (call right
    /// after [`ControlCore::apply_result`] with the same frame's package): a swap, so
    /// `candidates` comes back holding the previous package's buffers for reuse. A package
    /// of another frame is left where it is.
    pub fn apply_candidates(&mut self, candidates: &mut FrameCandidates) {
        self.per_cycle.accept(candidates, &self.latest);
    }

    /// How old, ns, the arm pose behind the distances of the last cycle at `now_ns` is (the
    /// capture time of the frame without per-cycle distances); `None` before the first
    /// result (no distances used yet).
    pub fn distance_pose_age_ns(&self, now_ns: u64) -> Option<u64> {
        (self.stats.results > 0).then(|| self.per_cycle.pose_age_ns(now_ns, &self.latest))
    }

    /// Reports a backend verdict on the previous command. A rejection also resynchronises
    /// the trajectory stage with the measured joints in the next cycle.
    pub fn backend_fault(&mut self, active: bool, now_ns: u64) {
        self.resync |= active;
        self.set_fault(
            FaultKind::Backend,
            active,
            now_ns,
            "robot backend rejected a command",
        );
    }

    /// Reports whether the cycle starting at `now_ns` started late (realtime: more than half
    /// a period after its deadline); too many in a row are a fault.
    pub fn cycle_timing(&mut self, late: bool, now_ns: u64) {
        let active = self.late.update(late);
        self.set_fault(
            FaultKind::LateCycles,
            active,
            now_ns,
            "control cycles keep starting late (faults.max_late_cycles in a row)",
        );
    }

    /// One control cycle at `now_ns` with the measured joints; returns the command.
    pub fn cycle(&mut self, now_ns: u64, q_measured_rad: &[f64; 7]) -> (&ControlOutput, Status) {
        // Before the first result, staleness counts from the first cycle (recordings of
        // other systems start at their own epoch, not at 0).
        let first = *self.first_cycle_ns.get_or_insert(now_ns);
        let since = if self.stats.results > 0 {
            self.latest.stamp_ns
        } else {
            first
        };
        let age_ns = now_ns.saturating_sub(since);
        self.set_fault(
            FaultKind::StaleSensor,
            age_ns > self.stale_ns,
            now_ns,
            "no fresh depth frame within the staleness bound",
        );
        let q_ok = q_measured_rad.iter().all(|q| q.is_finite());
        if q_ok {
            self.input.q_measured_rad = *q_measured_rad;
            if self
                .per_cycle
                .update(now_ns, q_measured_rad, &mut self.latest)
            {
                self.stats.distance_updates += 1;
                if let Some(d) = self.latest.min_distance_m() {
                    let m = self
                        .stats
                        .min_control_point_distance_m
                        .map_or(d, |m| m.min(d));
                    self.stats.min_control_point_distance_m = Some(m);
                }
            }
        }
        let ee = &self.latest.points[0];
        let usable = !self.latest.invalid && self.latest.count > 0;
        self.input.repulsive_ee_in_world_m_s = if usable {
            ee.repulsive_in_world_m_s
        } else {
            Vector3::zeros()
        };
        for (slot, p) in self
            .input
            .repulsive_in_world_m_s
            .iter_mut()
            .zip(&self.latest.points)
        {
            *slot = if usable {
                p.repulsive_in_world_m_s
            } else {
                Vector3::zeros()
            };
        }
        for (slot, p) in self.input.obstacles.iter_mut().zip(&self.latest.points) {
            *slot = if usable { *p } else { PointResult::default() };
        }
        self.input.now_ns = now_ns;
        self.input.hold = !q_ok || self.faults.must_hold(now_ns);
        if self.resync && q_ok {
            self.controller.resync(&self.input.q_measured_rad);
            self.resync = false;
        }
        let status = self.controller.update(&self.input, &mut self.out);
        let command_ok = self.out.command.position_rad.iter().all(|q| q.is_finite());
        self.set_fault(
            FaultKind::NanCommand,
            !command_ok || !q_ok,
            now_ns,
            "non-finite command or state",
        );
        self.stats.cycles += 1;
        self.command_jerk(command_ok);
        self.stats.last_tool_displacement_m = self.out.tool_displacement_m;
        self.stats.max_tool_displacement_m = self
            .stats
            .max_tool_displacement_m
            .max(self.out.tool_displacement_m);
        self.stats.max_control_point_speed_m_s = self
            .stats
            .max_control_point_speed_m_s
            .max(self.out.control_point_speed_m_s);
        if self.out.safety_state == SafetyState::Reduced {
            self.stats.ssm_reduced_s += self.period_s;
        }
        self.stats.ssm_protective_stops = self.controller.ssm().protective_stops();
        if self.stats.cycles.is_multiple_of(self.record_every) {
            self.record_cycle(now_ns);
            if self.controller.ssm().enabled() {
                self.recorder.safety(&self.controller.ssm().record(now_ns));
            }
        }
        (&self.out, status)
    }

    /// Updates the largest command jerk from this cycle's command acceleration.
    fn command_jerk(&mut self, command_ok: bool) {
        let a = self.out.command.acceleration_rad_s2;
        if let (Some(prev), true) = (
            self.last_acceleration_rad_s2,
            command_ok && self.period_s > 0.0,
        ) {
            for (now, before) in a.iter().zip(&prev) {
                let jerk = (now - before).abs() / self.period_s;
                if jerk.is_finite() && jerk > self.stats.max_command_jerk_rad_s3 {
                    self.stats.max_command_jerk_rad_s3 = jerk;
                }
            }
        }
        self.last_acceleration_rad_s2 = Some(a);
    }

    fn record_cycle(&mut self, now_ns: u64) {
        self.recorder.cycle(&CycleRecord {
            stamp_ns: now_ns,
            q_measured_rad: self.input.q_measured_rad,
            command: self.out.command,
            frame_stamp_ns: if self.stats.results > 0 {
                self.latest.stamp_ns
            } else {
                0
            },
            hold: self.input.hold,
            fault_bits: self.faults.active_bits(),
            repulsive_ee_in_world_m_s: self.input.repulsive_ee_in_world_m_s,
            tool_in_world: self.out.tool_in_world,
            tool_displacement_m: self.out.tool_displacement_m,
            desired_velocity_rad_s: self.out.desired_velocity_rad_s,
        });
    }

    fn set_fault(&mut self, kind: FaultKind, active: bool, now_ns: u64, why: &'static str) {
        let Some(edge) = self.faults.set(kind, active, now_ns) else {
            return;
        };
        let event = FaultEvent {
            t_ns: now_ns,
            edge,
            why,
        };
        let _ = self.events.try_send(event);
        self.recorder.fault(&event);
    }
}

#[cfg(test)]
#[path = "core_tests.rs"]
mod tests;
