//! The progress line on stderr while a session runs (at most a few times per second).

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Throttled progress printer.
#[derive(Debug)]
pub struct Progress {
    enabled: bool,
    tty: bool,
    last: Instant,
    total_s: f64,
}

impl Progress {
    /// A printer for a session of `total_s` seconds.
    pub fn new(enabled: bool, total_s: f64) -> Self {
        Self {
            enabled,
            tty: std::io::stderr().is_terminal(),
            last: Instant::now(),
            total_s,
        }
    }

    /// Prints a line if enough wall time passed (every 0.25 s on a terminal, 2 s otherwise).
    pub fn tick(&mut self, t_s: f64, min_distance_m: Option<f64>, frames: u64, faults: u64) {
        if !self.enabled {
            return;
        }
        let every = if self.tty { 250 } else { 2000 };
        if self.last.elapsed() < Duration::from_millis(every) {
            return;
        }
        self.last = Instant::now();
        let d = min_distance_m.map_or("  —  ".to_string(), |d| format!("{d:.3}"));
        let line = format!(
            "t = {t_s:6.2} / {:.1} s   frames {frames:5}   nearest {d} m   faults {faults}",
            self.total_s
        );
        let mut err = std::io::stderr().lock();
        let _ = if self.tty {
            write!(err, "\r{line}   ")
        } else {
            writeln!(err, "{line}")
        };
    }

    /// Ends the progress line.
    pub fn finish(&self) {
        if self.enabled && self.tty {
            let _ = writeln!(std::io::stderr());
        }
    }
}
