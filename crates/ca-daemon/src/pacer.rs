//! Wall-clock pacing of the realtime control loop: sleep until shortly before the next
//! deadline, then spin. The only place the control loop reads the wall clock.

use std::time::{Duration, Instant};

/// Spin (instead of sleeping) for this last stretch before a deadline; OS sleeps overshoot.
const SPIN: Duration = Duration::from_micros(150);

/// Fixed-rate pacer.
#[derive(Debug)]
pub struct Pacer {
    period: Duration,
    deadline: Instant,
}

impl Pacer {
    /// A pacer whose cycle 0 starts now.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period: Duration::from_nanos(period_ns),
            deadline: Instant::now(),
        }
    }

    /// Waits for the start of the next cycle; returns how late it started, ns. A cycle that
    /// is more than a whole period late does not try to catch up: the schedule slips (one
    /// miss for a long stall, not a burst of zero-wait cycles). No arithmetic here can
    /// overflow or panic, however long the session runs.
    pub fn wait_next(&mut self) -> u64 {
        self.deadline += self.period;
        loop {
            let now = Instant::now();
            if now >= self.deadline {
                let late = now - self.deadline;
                if late > self.period {
                    self.deadline = now;
                }
                return u64::try_from(late.as_nanos()).unwrap_or(u64::MAX);
            }
            let left = self.deadline - now;
            if left > SPIN {
                std::thread::sleep(left - SPIN);
            } else {
                std::hint::spin_loop();
            }
        }
    }
}
