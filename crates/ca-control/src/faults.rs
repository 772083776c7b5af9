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
    /// NaN or infinity in a perception result or in the command.
    Nan,
    /// The robot backend rejected a command.
    Backend,
}

impl FaultKind {
    const ALL: [FaultKind; 4] = [
        FaultKind::StaleSensor,
        FaultKind::PerceptionOverrun,
        FaultKind::Nan,
        FaultKind::Backend,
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
    active: [bool; 4],
    raised: [u64; 4],
    last_clear_ns: Option<u64>,
    resume_after_ns: Option<u64>,
}

impl FaultMonitor {
    /// `resume_after_ns`: how long every cause must have been clear before motion resumes;
    /// `None` = never resume once a fault happened.
    pub fn new(resume_after_ns: Option<u64>) -> Self {
        Self {
            active: [false; 4],
            raised: [0; 4],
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
    /// layout of `ca_msgs/ControlState.fault_bits`).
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
    /// A NaN or infinite value in a frame result or the command.
    pub nan: u64,
    /// The robot backend rejected a command.
    pub backend: u64,
    /// Sum of all kinds.
    pub total: u64,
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
    fn never_resumes_when_configured_so() {
        let mut m = FaultMonitor::new(None);
        m.set(FaultKind::Backend, true, 0);
        m.set(FaultKind::Backend, false, 1);
        assert!(m.must_hold(u64::MAX));
    }
}
