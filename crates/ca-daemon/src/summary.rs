//! End-of-session summary: latency histograms, the numbers of SPEC §7, a terminal table and
//! the `--summary-json` document.

use std::fmt::Write as _;

use ca_control::faults::FaultCounts;
use serde::Serialize;

/// Fixed-bin latency histogram (1 µs bins up to 100 ms, then one overflow bin). Recording a
/// sample never allocates, so it can sit on the control loop's per-cycle path.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Vec<u64>,
    count: u64,
    max_us: f64,
}

const HISTOGRAM_BINS: usize = 100_000;

impl Default for Histogram {
    /// Every page of the bins is written here: `vec![0; n]` gets zero pages mapped lazily,
    /// and the first sample in each page would take a page fault on the control thread.
    fn default() -> Self {
        let mut bins = vec![0; HISTOGRAM_BINS + 1];
        for bin in bins.iter_mut().step_by(4096 / std::mem::size_of::<u64>()) {
            // Opaque to the optimiser, which could otherwise drop a store of 0 into memory
            // it knows is zeroed.
            *std::hint::black_box(bin) = 0;
        }
        Self {
            bins,
            count: 0,
            max_us: 0.0,
        }
    }
}

impl Histogram {
    /// Adds one sample in microseconds (negative and NaN count as 0).
    pub fn record_us(&mut self, us: f64) {
        let us = if us.is_finite() { us.max(0.0) } else { 0.0 };
        // Truncation to the bin index is intended; the value is clamped to the bin range.
        let bin = (us as usize).min(HISTOGRAM_BINS);
        self.bins[bin] += 1;
        self.count += 1;
        self.max_us = self.max_us.max(us);
    }

    /// The q-quantile (0..=1) in µs, to the bin's upper edge; 0 with no samples.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return if i == HISTOGRAM_BINS {
                    self.max_us
                } else {
                    ((i + 1) as f64).min(self.max_us)
                };
            }
        }
        self.max_us
    }

    /// p50/p99/max.
    pub fn stats(&self) -> Percentiles {
        Percentiles {
            p50: self.quantile_us(0.5),
            p99: self.quantile_us(0.99),
            max: self.max_us,
        }
    }
}

/// Latency percentiles in microseconds.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Percentiles {
    /// Median, µs.
    pub p50: f64,
    /// 99th percentile, µs.
    pub p99: f64,
    /// Largest sample, µs.
    pub max: f64,
}

/// The session summary (keys of `--summary-json`, all always present).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Session time covered, seconds.
    pub duration_s: f64,
    /// Depth frames processed by perception.
    pub frames: u64,
    /// Control cycles run.
    pub cycles: u64,
    /// Cycles that started later than one period after the previous one (realtime only).
    pub deadline_misses: u64,
    /// Time between successive cycle starts, µs.
    pub loop_period_us: Percentiles,
    /// Time of one frame's perception (self-filter, kernel, repulsion), µs.
    pub perception_time_us: Percentiles,
    /// Smallest perceived control-point distance, metres (null: nothing within ρ).
    pub min_control_point_distance_m: Option<f64>,
    /// Smallest ground-truth robot–obstacle (human, ball) distance, metres (null: none).
    pub ground_truth_min_distance_m: Option<f64>,
    /// Control cycles that began a ground-truth contact (rising edges).
    pub collisions: u64,
    /// Faults raised, by kind.
    pub faults: FaultCounts,
    /// Records the recorder dropped because its queue was full.
    pub records_dropped: u64,
    /// Largest tool-point distance from its held pose, metres.
    pub max_tool_displacement_m: f64,
    /// Tool-point distance from its held pose at the end, metres.
    pub final_tool_position_error_m: f64,
    /// Largest speed of any control point, from the measured joint states by forward
    /// kinematics (differences over the control period), m/s.
    pub max_control_point_speed_m_s: f64,
    /// Simulated seconds per wall second.
    pub speed_factor: f64,
    /// Where the session was recorded, if it was.
    pub recording: Option<String>,
    /// Realtime only (null otherwise): each thread's granted scheduling policy and CPU
    /// affinity, and whether memory is locked.
    pub scheduling: Option<crate::sched::Scheduling>,
    /// Realtime with `session.count_allocations = true` (null otherwise): allocations made on
    /// the control thread after its first second; 0 is the contract.
    pub control_thread_allocations: Option<u64>,
    /// With the live view (`--live`; null otherwise): messages lost on the way to its
    /// clients (see `LiveView::dropped`).
    pub live_dropped: Option<u64>,
    /// Time speed and separation monitoring capped an approach (mode avoid), s.
    pub ssm_reduced_s: f64,
    /// Protective stops begun by speed and separation monitoring (mode stop).
    pub ssm_protective_stops: u64,
    /// Largest true speed of the arm toward the person in any cycle where their true
    /// distance was below 0.02 m, m/s (0 if never; `ssm_truth.rs`).
    pub contact_approach_speed_max_m_s: f64,
    /// Cycles where the true distance was below the protective separation distance computed
    /// with the true speeds while the arm approached and was not braking (`ssm_truth.rs`).
    pub ground_truth_ssm_violations: u64,
    /// Control cycles that evaluated distances at that cycle's measured pose (per-cycle
    /// distances, `perception.distance_rate_hz`; 0 when off): with one camera every control
    /// point, with several the points whose turn it was
    /// (`perception.multi_camera_distance_rate_hz`).
    pub distance_updates: u64,
    /// Per cycle: how old the arm pose behind the distances used is, µs (the frame's
    /// capture time without per-cycle distances).
    pub distance_pose_age_us: Percentiles,
    /// Largest joint jerk of the commands (acceleration change over one period), rad/s³.
    pub max_command_jerk_rad_s3: f64,
    /// Depth cameras of the session (issue 17); a set of one frame per camera costs about
    /// `cameras` × the perception time of one frame.
    pub cameras: u64,
    /// Of `collisions`, those the person began while the arm was not moving toward them
    /// (true approach ≤ 5 mm/s): the person walked into the arm (`ssm_truth.rs`).
    pub collisions_arm_not_approaching: u64,
}

impl Summary {
    /// The human-readable table printed at the end of a session.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let opt = |v: Option<f64>| v.map_or("none".to_string(), |d| format!("{d:.3} m"));
        let pct = |p: &Percentiles| format!("{:.0} / {:.0} / {:.0} µs", p.p50, p.p99, p.max);
        let rows: [(&str, String); 15] = [
            ("duration", format!("{:.2} s", self.duration_s)),
            ("speed", format!("{:.1}× real time", self.speed_factor)),
            ("frames", self.frames.to_string()),
            ("cycles", self.cycles.to_string()),
            ("deadline misses", self.deadline_misses.to_string()),
            ("loop period p50/p99/max", pct(&self.loop_period_us)),
            ("perception p50/p99/max", pct(&self.perception_time_us)),
            (
                "min control-point distance",
                opt(self.min_control_point_distance_m),
            ),
            (
                "ground-truth min distance",
                opt(self.ground_truth_min_distance_m),
            ),
            ("collisions", self.collisions.to_string()),
            (
                "faults (st/ov/nan/be/cmd/blind/late)",
                format!(
                    "{} ({}/{}/{}/{}/{}/{}/{})",
                    self.faults.total,
                    self.faults.stale_sensor,
                    self.faults.perception_overrun,
                    self.faults.nan,
                    self.faults.backend,
                    self.faults.nan_command,
                    self.faults.blind_window,
                    self.faults.late_cycles
                ),
            ),
            ("records dropped", self.records_dropped.to_string()),
            (
                "max tool displacement",
                format!("{:.4} m", self.max_tool_displacement_m),
            ),
            (
                "final tool error",
                format!("{:.4} m", self.final_tool_position_error_m),
            ),
            (
                "max control-point speed",
                format!("{:.3} m/s", self.max_control_point_speed_m_s),
            ),
        ];
        let _ = writeln!(
            s,
            "── session summary ─────────────────────────────────────"
        );
        for (k, v) in rows {
            let _ = writeln!(s, "  {k:<36} {v}");
        }
        if self.ssm_reduced_s > 0.0 || self.ssm_protective_stops > 0 {
            let _ = writeln!(
                s,
                "  {:<36} {:.2} s reduced, {} protective stops",
                "speed & separation monitoring", self.ssm_reduced_s, self.ssm_protective_stops
            );
        }
        let _ = writeln!(
            s,
            "  {:<36} {} violations, contact approach {:.3} m/s",
            "SSM ground truth",
            self.ground_truth_ssm_violations,
            self.contact_approach_speed_max_m_s
        );
        let _ = writeln!(
            s,
            "  {:<36} {} / {}",
            "distance updates / pose age p50/p99/max",
            self.distance_updates,
            pct(&self.distance_pose_age_us)
        );
        if self.cameras > 1 {
            let set_us = self.perception_time_us.p50 * self.cameras as f64;
            let _ = writeln!(
                s,
                "  {:<36} {} (a frame set ≈ {set_us:.0} µs at p50)",
                "cameras", self.cameras
            );
        }
        if self.collisions_arm_not_approaching > 0 {
            let _ = writeln!(
                s,
                "  {:<36} {}",
                "collisions, arm not approaching", self.collisions_arm_not_approaching
            );
        }
        if let Some(n) = self.control_thread_allocations {
            let _ = writeln!(s, "  {:<36} {n}", "control-thread allocations (after 1 s)");
        }
        if let Some(n) = self.live_dropped {
            let _ = writeln!(s, "  {:<36} {n}", "live view dropped");
        }
        if let Some(path) = &self.recording {
            let _ = writeln!(s, "  {:<36} {path}", "recording");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn quantiles_match_a_sorted_reference() {
        let mut h = Histogram::default();
        let mut samples: Vec<f64> = (0..1000)
            .map(|i| ((i * 7919) % 1000) as f64 + 0.5)
            .collect();
        for s in &samples {
            h.record_us(*s);
        }
        samples.sort_by(|a, b| a.partial_cmp(b).unwrap());
        // Reference: nearest-rank quantile, rounded up to the 1 µs bin edge.
        let p50 = samples[499].floor() + 1.0;
        let p99 = samples[989].floor() + 1.0;
        assert_eq!(h.quantile_us(0.5), p50);
        assert_eq!(h.quantile_us(0.99), p99);
        assert_eq!(h.stats().max, 999.5);
    }

    #[test]
    fn empty_histogram_is_zero() {
        assert_eq!(Histogram::default().stats().p99, 0.0);
    }
}
