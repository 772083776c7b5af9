//! Wall-clock pacing of the realtime control loop: sleep until shortly before the next
//! deadline, then spin. The only place the control loop reads the wall clock.

use std::time::{Duration, Instant};

/// Spin (instead of sleeping) for this last stretch before a deadline; OS sleeps overshoot.
const SPIN: Duration = Duration::from_micros(150);

/// Fixed-rate pacer.
#[derive(Debug)]
pub struct Pacer {
    period: Duration,
    start: Instant,
    cycle: u64,
}

impl Pacer {
    /// A pacer whose cycle 0 starts now.
    pub fn new(period_ns: u64) -> Self {
        Self {
            period: Duration::from_nanos(period_ns),
            start: Instant::now(),
            cycle: 0,
        }
    }

    /// Waits for the start of the next cycle; returns how late it started, ns. A cycle that
    /// is more than a whole period late does not try to catch up: the schedule slips.
    pub fn wait_next(&mut self) -> u64 {
        self.cycle += 1;
        let deadline = self.start + self.period.saturating_mul(self.cycle as u32);
        loop {
            let now = Instant::now();
            if now >= deadline {
                let late = now - deadline;
                if late > self.period {
                    // Re-anchor so a long stall gives one miss, not a burst of zero-wait cycles.
                    self.start = now - self.period.saturating_mul(self.cycle as u32);
                }
                return late.as_nanos() as u64;
            }
            let left = deadline - now;
            if left > SPIN {
                std::thread::sleep(left - SPIN);
            } else {
                std::hint::spin_loop();
            }
        }
    }
}
