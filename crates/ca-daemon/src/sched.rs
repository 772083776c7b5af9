//! Real-time scheduling of a realtime session's pipeline: SCHED_FIFO priorities and CPU
//! affinity per thread role, and locked memory.
//!
//! The control thread runs highest, then the sensor, then perception and its worker pool, so
//! a busy machine (a build, a logger, a browser at normal priority) delays none of the
//! stages that decide how soon the arm reacts to a person. The recorder and the main thread
//! stay at normal priority: they only drain queues. What each thread was granted is logged
//! once and reported in the summary; where the system does not permit it (no root or
//! CAP_SYS_NICE, an RLIMIT_MEMLOCK too small), that is said once and the thread runs as it
//! would without the setting.

use std::collections::BTreeMap;

use serde::Serialize;

/// A thread role's scheduling request (from `[session]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request<'a> {
    /// Role name for logs and the summary (`control`, `sensor`, `perception`).
    pub role: &'static str,
    /// SCHED_FIFO priority 1–99; 0 = normal scheduling.
    pub priority: u8,
    /// CPUs the thread may run on; empty = any.
    pub cpus: &'a [usize],
}

/// What a thread was granted.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Granted {
    /// `SCHED_FIFO <priority>` or `normal`.
    pub policy: String,
    /// CPUs the thread is pinned to; empty = any.
    pub cpus: Vec<usize>,
    /// Why a request was not (fully) granted; empty when it was.
    pub note: String,
}

/// The session's scheduling outcome, as reported in the summary.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Scheduling {
    /// Per role (`control`, `sensor`, `perception-0`, …), what was granted.
    pub threads: BTreeMap<String, Granted>,
    /// Whether the process's memory is locked (`mlockall`).
    pub memory_locked: bool,
}

impl Scheduling {
    /// Logs the outcome in one line per role that was not granted what it asked for, and one
    /// line for the whole.
    pub fn log(&self) {
        let summary: Vec<String> = self
            .threads
            .iter()
            .map(|(role, g)| format!("{role} {}", g.policy))
            .collect();
        tracing::info!(
            memory_locked = self.memory_locked,
            "scheduling: {}",
            summary.join(", ")
        );
    }
}

/// Applies `request` to the calling thread and returns what was granted. Failures are not
/// errors: they are said once (by the caller's log of [`Scheduling`]) and the thread runs
/// under normal scheduling.
pub fn apply_to_current_thread(request: &Request<'_>) -> Granted {
    let mut notes = Vec::new();
    let cpus = match set_affinity(request.cpus) {
        Ok(()) => request.cpus.to_vec(),
        Err(e) => {
            notes.push(format!("affinity {:?} not set ({e})", request.cpus));
            Vec::new()
        }
    };
    let policy = if request.priority == 0 {
        "normal".to_string()
    } else {
        match set_fifo(request.priority) {
            Ok(()) => format!("SCHED_FIFO {}", request.priority),
            Err(e) => {
                notes.push(format!(
                    "SCHED_FIFO {} not permitted ({e}); normal priority",
                    request.priority
                ));
                "normal".to_string()
            }
        }
    };
    let note = notes.join("; ");
    if !note.is_empty() {
        tracing::warn!("{} thread: {note}", request.role);
    }
    Granted { policy, cpus, note }
}

fn set_fifo(priority: u8) -> Result<(), String> {
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
        ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    };
    let value = ThreadPriorityValue::try_from(priority).map_err(|e| format!("{e:?}"))?;
    let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        policy,
    )
    .map_err(|e| format!("{e:?}"))
}

fn set_affinity(cpus: &[usize]) -> Result<(), String> {
    if cpus.is_empty() {
        return Ok(());
    }
    let mut set = rustix::thread::CpuSet::new();
    for &cpu in cpus {
        if cpu >= rustix::thread::CpuSet::MAX_CPU {
            return Err(format!("CPU {cpu} out of range"));
        }
        set.set(cpu);
    }
    rustix::thread::sched_setaffinity(None, &set).map_err(|e| e.to_string())
}

/// Locks the process's current and future memory (`mlockall`) so that a page fault cannot
/// stall the control loop. Only tried where it cannot make later allocations fail: as root
/// or with an unlimited RLIMIT_MEMLOCK (with a small limit, locked future mappings would
/// make a later allocation fail mid-session). Returns whether memory is locked; says why not
/// once.
pub fn lock_memory(enabled: bool) -> bool {
    if !enabled {
        return false;
    }
    let limit = rustix::process::getrlimit(rustix::process::Resource::Memlock);
    let root = rustix::process::geteuid().is_root();
    if !root && limit.current.is_some() {
        tracing::warn!(
            "memory not locked: not root and RLIMIT_MEMLOCK is {} bytes (needs unlimited)",
            limit.current.unwrap_or(0)
        );
        return false;
    }
    let flags = rustix::mm::MlockAllFlags::CURRENT | rustix::mm::MlockAllFlags::FUTURE;
    match rustix::mm::mlockall(flags) {
        Ok(()) => true,
        Err(e) => {
            tracing::warn!("memory not locked: mlockall failed ({e})");
            false
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    /// Normal scheduling is always granted; a pin to CPU 0 is visible to the kernel's own
    /// view of the thread (sched_getaffinity), read back independently of what we stored.
    #[test]
    fn affinity_is_applied_and_reported() {
        std::thread::spawn(|| {
            let granted = apply_to_current_thread(&Request {
                role: "test",
                priority: 0,
                cpus: &[0],
            });
            assert_eq!(granted.policy, "normal");
            assert_eq!(granted.cpus, vec![0]);
            let set = rustix::thread::sched_getaffinity(None).unwrap();
            assert!(set.is_set(0));
            assert_eq!(set.count(), 1);
        })
        .join()
        .unwrap();
    }

    /// A FIFO request is either granted (root, CAP_SYS_NICE) and then visible in the
    /// thread's policy, or refused with a note; never silently claimed.
    #[test]
    fn fifo_is_granted_or_says_why_not() {
        std::thread::spawn(|| {
            let granted = apply_to_current_thread(&Request {
                role: "test",
                priority: 5,
                cpus: &[],
            });
            let policy = thread_priority::thread_schedule_policy().unwrap();
            let is_fifo = policy
                == thread_priority::ThreadSchedulePolicy::Realtime(
                    thread_priority::RealtimeThreadSchedulePolicy::Fifo,
                );
            if granted.policy == "SCHED_FIFO 5" {
                assert!(is_fifo && granted.note.is_empty());
            } else {
                assert!(!is_fifo && granted.note.contains("not permitted"));
            }
        })
        .join()
        .unwrap();
    }

    #[test]
    fn an_out_of_range_cpu_is_a_note_not_an_error() {
        std::thread::spawn(|| {
            let granted = apply_to_current_thread(&Request {
                role: "test",
                priority: 0,
                cpus: &[100_000],
            });
            assert!(granted.cpus.is_empty());
            assert!(granted.note.contains("affinity"), "{}", granted.note);
        })
        .join()
        .unwrap();
    }
}
