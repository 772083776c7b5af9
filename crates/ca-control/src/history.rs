//! Joint-state history for the self-filter: perception needs the arm where it was when the
//! frame was captured, not where it is when the frame is processed (SPEC §3).

/// Fixed-capacity ring buffer of stamped joint positions, oldest overwritten first.
#[derive(Debug, Clone)]
pub struct JointHistory {
    stamps_ns: Vec<u64>,
    positions: Vec<[f64; 7]>,
    head: usize,
    len: usize,
}

impl JointHistory {
    /// A history holding the last `capacity` samples (at least 2).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self {
            stamps_ns: vec![0; capacity],
            positions: vec![[0.0; 7]; capacity],
            head: 0,
            len: 0,
        }
    }

    /// Appends a sample; samples older than the newest are ignored (time never runs back).
    pub fn push(&mut self, stamp_ns: u64, q_rad: &[f64; 7]) {
        if self.len > 0 && stamp_ns < self.stamps_ns[self.newest()] {
            return;
        }
        self.stamps_ns[self.head] = stamp_ns;
        self.positions[self.head] = *q_rad;
        self.head = (self.head + 1) % self.stamps_ns.len();
        self.len = (self.len + 1).min(self.stamps_ns.len());
    }

    fn newest(&self) -> usize {
        (self.head + self.stamps_ns.len() - 1) % self.stamps_ns.len()
    }

    fn index(&self, i: usize) -> usize {
        // i = 0 is the oldest sample held.
        (self.head + self.stamps_ns.len() - self.len + i) % self.stamps_ns.len()
    }

    /// Joint positions at `stamp_ns`, linearly interpolated between the two samples around it;
    /// clamped to the oldest/newest sample outside the held span; `None` when empty.
    pub fn at(&self, stamp_ns: u64) -> Option<[f64; 7]> {
        if self.len == 0 {
            return None;
        }
        let newest = self.newest();
        if stamp_ns >= self.stamps_ns[newest] {
            return Some(self.positions[newest]);
        }
        let oldest = self.index(0);
        if stamp_ns <= self.stamps_ns[oldest] {
            return Some(self.positions[oldest]);
        }
        // Binary search over the logical order for the first sample later than stamp_ns.
        let (mut lo, mut hi) = (0, self.len - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.stamps_ns[self.index(mid)] <= stamp_ns {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.index(lo), self.index(hi));
        let (ta, tb) = (self.stamps_ns[a], self.stamps_ns[b]);
        let w = if tb > ta {
            (stamp_ns - ta) as f64 / (tb - ta) as f64
        } else {
            1.0
        };
        let mut q = [0.0; 7];
        for (j, qj) in q.iter_mut().enumerate() {
            *qj = self.positions[a][j] + w * (self.positions[b][j] - self.positions[a][j]);
        }
        Some(q)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn interpolates_between_samples_and_wraps() {
        let mut h = JointHistory::new(4);
        assert!(h.at(0).is_none());
        for k in 0..10u64 {
            h.push(k * 10, &[k as f64; 7]);
        }
        // Holds samples 6..=9 (stamps 60..=90).
        assert_eq!(h.at(75).unwrap()[0], 7.5);
        assert_eq!(h.at(0).unwrap()[3], 6.0);
        assert_eq!(h.at(1000).unwrap()[6], 9.0);
        assert_eq!(h.at(80).unwrap()[0], 8.0);
    }
}
