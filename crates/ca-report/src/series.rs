//! Small helpers on (time s, value) series: NaN gaps, decimation, intervals, ranges.

/// Points per drawn line at most (per finite run); min and max of each bucket are kept, so
/// a short dip (the closest approach) survives.
pub const MAX_POINTS: usize = 4000;

/// Splits `points` into runs of finite values: a NaN (no value) breaks the line.
pub fn finite_runs(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for &(t, v) in points {
        if v.is_finite() && t.is_finite() {
            run.push((t, v));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs.into_iter().map(|r| decimate(&r, MAX_POINTS)).collect()
}

/// At most about `max` points: per bucket of consecutive points its min and max, in time order.
pub fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let buckets = (max / 2).max(1);
    if points.len() <= max {
        return points.to_vec();
    }
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in points.chunks(per) {
        let lo = chunk
            .iter()
            .copied()
            .fold(chunk[0], |a, b| if b.1 < a.1 { b } else { a });
        let hi = chunk
            .iter()
            .copied()
            .fold(chunk[0], |a, b| if b.1 > a.1 { b } else { a });
        if lo.0 <= hi.0 {
            out.extend([lo, hi]);
        } else {
            out.extend([hi, lo]);
        }
    }
    out
}

/// Time intervals `[start, end]` over which `on` holds, from samples in time order.
pub fn intervals(samples: impl Iterator<Item = (f64, bool)>) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start: Option<f64> = None;
    let mut last = 0.0;
    for (t, on) in samples {
        match (on, start) {
            (true, None) => start = Some(t),
            (false, Some(s)) => {
                out.push((s, t));
                start = None;
            }
            _ => {}
        }
        last = t;
    }
    if let Some(s) = start {
        out.push((s, last));
    }
    out
}

/// (min, max) of the finite values, if any.
pub fn finite_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// The sample with the smallest finite value.
pub fn argmin(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    points
        .iter()
        .copied()
        .filter(|p| p.1.is_finite())
        .fold(None, |best: Option<(f64, f64)>, p| match best {
            Some(b) if b.1 <= p.1 => Some(b),
            _ => Some(p),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_the_extremes_and_the_order() {
        let points: Vec<(f64, f64)> = (0..100_000)
            .map(|i| (i as f64, if i == 61_234 { -5.0 } else { (i as f64).sin() }))
            .collect();
        let d = decimate(&points, 1000);
        assert!(d.len() <= 1000);
        assert!(d.contains(&(61_234.0, -5.0)), "the dip survives");
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
        let (lo, hi) = finite_range(d.iter().map(|p| p.1)).unwrap_or((0.0, 0.0));
        assert_eq!(lo, -5.0);
        assert!(hi > 0.999);
    }

    #[test]
    fn nan_breaks_runs_and_intervals_close_at_the_end() {
        let p = [(0.0, 1.0), (1.0, f64::NAN), (2.0, 2.0), (3.0, 3.0)];
        assert_eq!(
            finite_runs(&p),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
        let s = [
            (0.0, false),
            (1.0, true),
            (2.0, false),
            (3.0, true),
            (4.0, true),
        ];
        assert_eq!(intervals(s.into_iter()), vec![(1.0, 2.0), (3.0, 4.0)]);
        assert_eq!(argmin(&p), Some((0.0, 1.0)));
    }
}
