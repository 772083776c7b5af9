//! Per-row silhouette spans of spheres and capsules: which columns of one image row can see
//! the solid at all, so the renderer ray-tests only those instead of the whole bounding box.
//!
//! The rays (xf, yf, 1) of one row all lie in the plane through the camera origin with unit
//! normal n = (0, 1, −yf)/q, q = √(1 + yf²). It is spanned by x̂ and e₂ = (0, yf, 1)/q, and its
//! point s·x̂ + w·e₂ lies on the ray xf = q·s/w. A capsule (core segment a–b, radius r) meets
//! the plane only where its core is within r of it; each ball of the core cuts a disc of
//! radius ≤ r_row = √(r² − d_min²) (d_min: the core's least distance to the plane) centred at
//! the projected core point. The slice therefore lies in the 2-D capsule of radius r_row
//! around the projected clipped core, and since s/w is linear-fractional its extremes over
//! that convex hull are at the two end discs: the tangents from the origin to a disc
//! (s₀, w₀, ρ) have s/w = (s₀w₀ ± ρ·√(s₀² + w₀² − ρ²)) / (w₀² − ρ²).
//!
//! Spans are widened by a pixel on each side and the distances by a slack far above rounding
//! error, so a pixel outside a span is a certain miss: the rendered bytes do not change.

use ca_depth::Primitive;
use nalgebra::Point3;

use crate::shapes::segment_of;

/// Pixels added on each side of a span.
const MARGIN_PX: f64 = 1.0;

/// cos(iπ/8), i = 0..=8: where the core is cut into pieces.
const COS_CUTS: [f64; 9] = [
    1.0,
    0.923_879_532_511_286_7,
    std::f64::consts::FRAC_1_SQRT_2,
    0.382_683_432_365_089_8,
    0.0,
    -0.382_683_432_365_089_8,
    -std::f64::consts::FRAC_1_SQRT_2,
    -0.923_879_532_511_286_7,
    -1.0,
];

/// Slack on distances, m (rounding in the ray tests is ~1e-15 m at these scales).
const SLACK_M: f64 = 1e-9;

/// Columns of a row (real-valued, margins included) whose rays can hit `p` (camera frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum RowSpan {
    /// No ray of this row hits the solid.
    Empty,
    /// Only columns u with lo ≤ u ≤ hi can hit it.
    Columns { lo: f64, hi: f64 },
    /// The solid reaches the camera plane here: no bound, use the whole window.
    Unbounded,
}

/// The span of row `yf` (its ray factor (v − cy)/fy) for `p` in the camera frame, with the
/// camera's `fx`, `cx` (pixels).
pub(crate) fn row_span(p: &Primitive, yf: f64, fx: f64, cx: f64) -> RowSpan {
    let (a, b, r) = segment_of(p);
    let q = (1.0 + yf * yf).sqrt();
    // Reciprocals instead of divisions: their rounding (~1e-16 relative) is far inside the
    // slack and the pixel margin.
    let inv_q = 1.0 / q;
    let dist = |p: &Point3<f64>| (p.y - yf * p.z) * inv_q;
    let (da, db) = (dist(&a), dist(&b));
    let reach = r + SLACK_M;
    let d_min = if da * db <= 0.0 {
        0.0
    } else {
        da.abs().min(db.abs())
    };
    if !(d_min <= reach) {
        return if d_min > reach {
            RowSpan::Empty
        } else {
            RowSpan::Unbounded
        };
    }
    // The core's part within `reach` of the plane, |d(t)| ≤ reach with d(t) = da + t·slope,
    // cut where d = reach·cos θ for θ = 0, π/8, …, π: each piece's slice lies in the 2-D
    // capsule of its own largest disc, which is small near the clipped ends.
    let slope = db - da;
    let pieces = if slope.abs() > 1e-12 {
        COS_CUTS.len() - 1
    } else {
        1
    };
    let sphere = a == b;
    let inv_slope = 1.0 / slope;
    let cut = |i: usize| {
        if sphere {
            0.0
        } else if pieces == 1 {
            i as f64
        } else {
            ((reach * COS_CUTS[i] - da) * inv_slope).clamp(0.0, 1.0)
        }
    };
    // Each piece's end discs bound its slice; neighbouring pieces share an end, which is
    // tested once with the larger of their radii (a superset of both discs), and a
    // zero-length piece (cuts clamped together) only raises its end's radius.
    let (mut k_lo, mut k_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut tangents = |t: f64, rho: f64| {
        let c = a + (b - a) * t;
        let (s0, w0) = (c.x, (yf * c.y + c.z) * inv_q);
        // Both tangents exist and lie in front of the camera only if the disc does.
        if !(w0 > rho * (1.0 + 1e-6) + 1e-6) {
            return false;
        }
        let denom = w0 * w0 - rho * rho;
        let root = rho * (s0 * s0 + denom).sqrt();
        let inv_denom = 1.0 / denom;
        k_lo = k_lo.min((s0 * w0 - root) * inv_denom);
        k_hi = k_hi.max((s0 * w0 + root) * inv_denom);
        true
    };
    let (mut t_end, mut rho_end) = (cut(0), 0.0_f64);
    let mut dt_a = da + t_end * slope;
    for i in 0..pieces {
        let tb = cut(i + 1);
        let dt_b = da + tb * slope;
        let d_near = if dt_a * dt_b <= 0.0 {
            0.0
        } else {
            dt_a.abs().min(dt_b.abs())
        };
        let rho = (r * r - d_near * d_near).max(0.0).sqrt() + SLACK_M;
        rho_end = rho_end.max(rho);
        if tb != t_end {
            if !tangents(t_end, rho_end) {
                return RowSpan::Unbounded;
            }
            (t_end, rho_end) = (tb, rho);
        }
        dt_a = dt_b;
    }
    if !tangents(t_end, rho_end) {
        return RowSpan::Unbounded;
    }
    RowSpan::Columns {
        lo: fx * q * k_lo + cx - MARGIN_PX,
        hi: fx * q * k_hi + cx + MARGIN_PX,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use ca_depth::{Capsule, Sphere};
    use proptest::prelude::*;

    const FX: f64 = 575.8;
    const CX: f64 = 314.5;

    /// Brute force over one row: (every hit column inside the span, columns hit, span width).
    fn check_row(p: &Primitive, v: u32) -> (bool, usize, f64) {
        let yf = (f64::from(v) - 235.5) / FX;
        let span = row_span(p, yf, FX, CX);
        let mut hits = 0;
        let mut inside = true;
        for u in 0..640 {
            let xf = (f64::from(u) - CX) / FX;
            if p.ray_hit_depth(xf, yf).is_some() {
                hits += 1;
                inside &= match span {
                    RowSpan::Empty => false,
                    RowSpan::Unbounded => true,
                    RowSpan::Columns { lo, hi } => lo <= f64::from(u) && f64::from(u) <= hi,
                };
            }
        }
        let width = match span {
            RowSpan::Empty => 0.0,
            RowSpan::Unbounded => 640.0,
            RowSpan::Columns { lo, hi } => (hi.min(639.0) - lo.max(0.0) + 1.0).max(0.0),
        };
        (inside, hits, width)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn span_covers_every_pixel_the_ray_test_hits(
            a in (-1.5..1.5_f64, -1.2..1.2_f64, 0.05..3.5_f64),
            b in (-1.5..1.5_f64, -1.2..1.2_f64, 0.05..3.5_f64),
            r in 0.01..0.4_f64,
            sphere in any::<bool>(),
        ) {
            let (a, b) = (Point3::new(a.0, a.1, a.2), Point3::new(b.0, b.1, b.2));
            let p = if sphere {
                Primitive::Sphere(Sphere { center: a, radius_m: r })
            } else {
                Primitive::Capsule(Capsule { a, b, radius_m: r })
            };
            for v in (0..480).step_by(7) {
                let (inside, _, _) = check_row(&p, v);
                prop_assert!(inside, "row {v}: a hit outside the span of {p:?}");
            }
        }
    }

    #[test]
    fn span_of_a_diagonal_capsule_is_close_to_its_hits() {
        // A forearm-like capsule across the image at 2 m: the span is about 5 px wider than
        // the hit run on each side (the end pieces' discs), far narrower than the bounding
        // box (~300 px).
        let p = Primitive::Capsule(Capsule {
            a: Point3::new(-0.5, -0.4, 2.0),
            b: Point3::new(0.5, 0.4, 2.2),
            radius_m: 0.05,
        });
        let (inside, hits, width) = check_row(&p, 240);
        assert!(inside);
        assert!(hits > 10, "{hits}");
        assert!(width <= hits as f64 + 14.0, "span {width} px, hits {hits}");
    }
}
