//! Fault bookkeeping of SPEC §5 step 6: which causes are active, when they cleared, whether
//! the arm must hold. Pure state, no I/O, no allocation: the control loop asks it every cycle.

use serde::Serialize;

/// A cause that stops the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    /// No fresh depth result within the staleness bound (sensor stall, dropped frames).
    StaleSensor,
    /// Perception took longer than one frame period.
    PerceptionOverrun,
    /// NaN or infinity in a perception result, or a blind frame (too few valid pixels).
    Nan,
    /// The robot backend rejected a command.
    Backend,
    /// NaN or infinity in the command or in the measured joints. Its own slot: the command
    /// check runs every cycle and must not clear a frame fault raised in the same cycle.
    NanCommand,
    /// A control point's window (the pixels whose rays meet its ball of radius r + ρ) holds
    /// too many pixels without a depth reading: the point cannot see its surroundings.
    BlindWindow,
    /// Too many consecutive control cycles started late (realtime).
    LateCycles,
}

/// Number of fault kinds.
const KINDS: usize = 7;

impl FaultKind {
    const ALL: [FaultKind; KINDS] = [
        FaultKind::StaleSensor,
        FaultKind::PerceptionOverrun,
        FaultKind::Nan,
        FaultKind::Backend,
        FaultKind::NanCommand,
        FaultKind::BlindWindow,
        FaultKind::LateCycles,
    ];

    fn index(self) -> usize {
        self as usize
    }

    /// Stable lower-case name used in logs and recordings.
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::StaleSensor => "stale_sensor",
            FaultKind::PerceptionOverrun => "perception_overrun",
            FaultKind::Nan => "nan",
            FaultKind::Backend => "backend",
            FaultKind::NanCommand => "nan_command",
            FaultKind::BlindWindow => "blind_window",
            FaultKind::LateCycles => "late_cycles",
        }
    }
}

/// A change of one fault's state, for the log and the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultEdge {
    /// Which fault.
    pub kind: FaultKind,
    /// `true` when it was raised, `false` when it cleared.
    pub active: bool,
}

/// Tracks active faults and decides when the arm may move again.
#[derive(Debug, Clone)]
pub struct FaultMonitor {
    active: [bool; KINDS],
    raised: [u64; KINDS],
    last_clear_ns: Option<u64>,
    resume_after_ns: Option<u64>,
}

impl FaultMonitor {
    /// `resume_after_ns`: how long every cause must have been clear before motion resumes;
    /// `None` = never resume once a fault happened.
    pub fn new(resume_after_ns: Option<u64>) -> Self {
        Self {
            active: [false; KINDS],
            raised: [0; KINDS],
            last_clear_ns: None,
            resume_after_ns,
        }
    }

    /// Sets the state of one cause; returns the edge if it changed.
    pub fn set(&mut self, kind: FaultKind, active: bool, now_ns: u64) -> Option<FaultEdge> {
        let i = kind.index();
        if self.active[i] == active {
            return None;
        }
        self.active[i] = active;
        if active {
            self.raised[i] += 1;
        } else {
            self.last_clear_ns = Some(now_ns);
        }
        Some(FaultEdge { kind, active })
    }

    /// Active causes as bits: 0 stale sensor, 1 perception overrun, 2 NaN, 3 backend (the
    /// layout of `ca_msgs/ControlState.fault_bits`), then 4 NaN command, 5 blind window,
    /// 6 late cycles (bits the message schema does not name yet).
    pub fn active_bits(&self) -> u32 {
        self.active
            .iter()
            .enumerate()
            .filter(|(_, a)| **a)
            .fold(0, |bits, (i, _)| bits | (1 << i))
    }

    /// Whether any cause is active now.
    pub fn any_active(&self) -> bool {
        self.active.iter().any(|a| *a)
    }

    /// Whether the arm must stop and hold at `now_ns`.
    pub fn must_hold(&self, now_ns: u64) -> bool {
        if self.any_active() {
            return true;
        }
        match (self.last_clear_ns, self.resume_after_ns) {
            (None, _) => false,
            (Some(_), None) => true,
            (Some(t), Some(wait)) => now_ns < t.saturating_add(wait),
        }
    }

    /// Counts of raised faults by kind.
    pub fn counts(&self) -> FaultCounts {
        let n = |k: FaultKind| self.raised[k.index()];
        FaultCounts {
            stale_sensor: n(FaultKind::StaleSensor),
            perception_overrun: n(FaultKind::PerceptionOverrun),
            nan: n(FaultKind::Nan),
            backend: n(FaultKind::Backend),
            nan_command: n(FaultKind::NanCommand),
            blind_window: n(FaultKind::BlindWindow),
            late_cycles: n(FaultKind::LateCycles),
            total: FaultKind::ALL.iter().map(|k| n(*k)).sum(),
        }
    }
}

/// Fault counts by kind.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct FaultCounts {
    /// No fresh depth result within the staleness bound.
    pub stale_sensor: u64,
    /// Perception took longer than a frame period.
    pub perception_overrun: u64,
    /// A NaN or infinite value in a frame result, or a blind frame.
    pub nan: u64,
    /// The robot backend rejected a command.
    pub backend: u64,
    /// A NaN or infinite value in the command or the measured joints.
    pub nan_command: u64,
    /// A control point's window held too many pixels without a depth reading.
    pub blind_window: u64,
    /// Too many consecutive late control cycles.
    pub late_cycles: u64,
    /// Sum of all kinds.
    pub total: u64,
}

/// Counts consecutive late control cycles: a fault once `limit` cycles in a row started
/// late, cleared by the first cycle on time (`limit` = 0: never).
#[derive(Debug, Clone, Copy)]
pub struct LateCycles {
    limit: u32,
    run: u32,
}

impl LateCycles {
    /// A counter raising at `limit` consecutive late cycles.
    pub fn new(limit: u32) -> Self {
        Self { limit, run: 0 }
    }

    /// Adds one cycle; returns whether the fault is active.
    pub fn update(&mut self, late: bool) -> bool {
        self.run = if late { self.run.saturating_add(1) } else { 0 };
        self.limit > 0 && self.run >= self.limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_until_clear_for_the_resume_time() {
        let mut m = FaultMonitor::new(Some(100));
        assert!(!m.must_hold(0));
        assert!(m.set(FaultKind::StaleSensor, true, 10).is_some());
        assert!(m.set(FaultKind::StaleSensor, true, 11).is_none());
        assert!(m.must_hold(50));
        m.set(FaultKind::StaleSensor, false, 60);
        assert!(m.must_hold(159));
        assert!(!m.must_hold(160));
        assert_eq!(m.counts().stale_sensor, 1);
        assert_eq!(m.counts().total, 1);
    }

    #[test]
    fn late_cycles_raise_at_the_limit_in_a_row_and_clear_on_time() {
        let mut late = LateCycles::new(3);
        assert!(!late.update(true) && !late.update(true));
        assert!(!late.update(false), "an on-time cycle restarts the count");
        assert!(!late.update(true) && !late.update(true));
        assert!(late.update(true) && late.update(true));
        assert!(!late.update(false));
        let mut off = LateCycles::new(0);
        assert!((0..100).all(|_| !off.update(true)));
    }

    #[test]
    fn never_resumes_when_configured_so() {
        let mut m = FaultMonitor::new(None);
        m.set(FaultKind::Backend, true, 0);
        m.set(FaultKind::Backend, false, 1);
        assert!(m.must_hold(u64::MAX));
    }
}
