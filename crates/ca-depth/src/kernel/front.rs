//! The accumulators of the several-camera kernel's front pass ([`super::multi`]): the pixels
//! in front of a control point P, each contributing its measured point O (cleared) or the
//! assumed point O′ (not), summed lane by lane over aligned segments of [`CHUNK`] pixels
//! with the single-camera kernel's weight arithmetic (`lanes::exp2_approx`), so the pass
//! vectorises; one [`FrontPart`] per sphere and band of rows, merged in band order (the
//! result does not depend on the thread count).

use super::clearing::ClearingContext;
use super::lanes::{exp2_approx, fmax, Consts, CULL_PX, LANES};
use super::multi::dist2;
use super::spans::{ball_extent, extent_rows, RowSpans};
use super::{ControlSphere, RepulsionParams, SPAN_PAD_M};
use crate::camera::Camera;

/// Pixels per lane block of the front pass: one aligned culling segment of the behind
/// pass's keys.
pub(super) const CHUNK: usize = CULL_PX;

/// Image rows per parallel task of the front pass.
pub(super) const FRONT_BAND_ROWS: usize = 16;

/// One sphere's scan of the front pass: the inner-loop constants (camera k frame), the rows
/// its ball of radius r + ρ (plus the span pad) reaches and their spans.
#[derive(Debug, Clone, Copy)]
pub(super) struct FrontPlan {
    pub(super) k: Consts,
    pub(super) rows: Option<(usize, usize)>,
    pub(super) spans: RowSpans,
    /// The sphere (camera k frame), for the clearing rule's amendment.
    pub(super) sphere: ControlSphere,
}

impl FrontPlan {
    /// A placeholder (no rows), overwritten before use.
    pub(super) const EMPTY: FrontPlan = FrontPlan {
        k: Consts::EMPTY,
        rows: None,
        spans: RowSpans::EMPTY,
        sphere: ControlSphere {
            center_in_camera_m: [0.0; 3],
            radius_m: 0.0,
        },
    };

    pub(super) fn new(camera: &Camera, params: &RepulsionParams, s: &ControlSphere) -> Self {
        let p = s.center_in_camera_m;
        let p64 = p.map(f64::from);
        let reach = f64::from(s.radius_m) + f64::from(params.rho_m) + SPAN_PAD_M;
        FrontPlan {
            k: Consts::new(p, s.radius_m, params.rho_m, params.alpha),
            rows: ball_extent(camera, p64, reach).and_then(|e| extent_rows(camera, &e)),
            spans: RowSpans::new(camera, p64, reach),
            sphere: *s,
        }
    }
}

/// One sphere's front-pass result over some rows: the in-range contributions' count, the
/// closest one (squared distance to P, pixel index, point, camera frame) and the direction
/// sum Σ v(dist)/v_max·(−D/‖D‖).
#[derive(Debug, Clone, Copy)]
pub(super) struct FrontPart {
    pub(super) best_d2: f32,
    pub(super) best_idx: u32,
    pub(super) best: [f32; 3],
    pub(super) count: u32,
    pub(super) sum: [f32; 3],
}

impl Default for FrontPart {
    fn default() -> Self {
        FrontPart {
            best_d2: f32::INFINITY,
            best_idx: u32::MAX,
            best: [0.0; 3],
            count: 0,
            sum: [0.0; 3],
        }
    }
}

impl FrontPart {
    /// Folds `other` (later rows) in: counts and sums added, the closest kept (the lower
    /// pixel index on a tie, as a scan in pixel order finds it).
    pub(super) fn merge(&mut self, other: &FrontPart) {
        if other.best_d2 < self.best_d2
            || (other.best_d2 == self.best_d2 && other.best_idx < self.best_idx)
        {
            self.best_d2 = other.best_d2;
            self.best_idx = other.best_idx;
            self.best = other.best;
        }
        self.count += other.count;
        for a in 0..3 {
            self.sum[a] += other.sum[a];
        }
    }
}

/// One lane block of the front pass as its caller classified it: per lane the depth d_O and
/// x ray factor, the row's y ray factor, whether the lane is a candidate (valid, in front
/// of P, O or O′ within reach), whether its O′ is cleared, ‖O − P‖² and ‖O′ − P‖², and the
/// pixel index of lane 0.
pub(super) struct FrontBlock<'a> {
    pub(super) ds: &'a [f32; CHUNK],
    pub(super) xs: &'a [f32; CHUNK],
    pub(super) y: f32,
    pub(super) keep: &'a [bool; CHUNK],
    pub(super) cleared: &'a [bool; CHUNK],
    pub(super) n_o: &'a [f32; CHUNK],
    pub(super) n_a: &'a [f32; CHUNK],
    pub(super) first_idx: u32,
}

/// Per-lane running state of one sphere's front pass over a band.
pub(super) struct FrontLanes {
    min_d2: [f32; CHUNK],
    min_idx: [u32; CHUNK],
    min_pt: [[f32; CHUNK]; 3],
    count: [u32; CHUNK],
    sum: [[f32; CHUNK]; 3],
}

impl FrontLanes {
    pub(super) fn new() -> FrontLanes {
        FrontLanes {
            min_d2: [f32::INFINITY; CHUNK],
            min_idx: [u32::MAX; CHUNK],
            min_pt: [[0.0; CHUNK]; 3],
            count: [0; CHUNK],
            sum: [[0.0; CHUNK]; 3],
        }
    }

    /// Adds the in-range contributions of block `b` (O where cleared, else O′ at depth d_P):
    /// count, per-lane minimum (the earlier pixel on a tie) and weight v(dist)/v_max/‖D‖ as
    /// the single-camera kernel computes it; branch-free within each run of [`LANES`] lanes
    /// (one vector), a run without a candidate skipped.
    #[inline(always)]
    pub(super) fn add(&mut self, b: &FrontBlock<'_>, k: &Consts) {
        for run in 0..CHUNK / LANES {
            let lanes = run * LANES..(run + 1) * LANES;
            if !b.keep[lanes.clone()].iter().fold(false, |a, &x| a | x) {
                continue;
            }
            self.add_lanes(b, k, lanes);
        }
    }

    #[inline(always)]
    fn add_lanes(&mut self, b: &FrontBlock<'_>, k: &Consts, lanes: std::ops::Range<usize>) {
        for l in lanes {
            let cleared = b.cleared[l];
            let z = if cleared { b.ds[l] } else { k.pz };
            let c = [b.xs[l] * z, b.y * z, z];
            let d2 = if cleared { b.n_o[l] } else { b.n_a[l] };
            let inside = b.keep[l] & (d2 < k.reach2);
            self.count[l] += u32::from(inside);
            let better = inside & (d2 < self.min_d2[l]);
            self.min_d2[l] = if better { d2 } else { self.min_d2[l] };
            self.min_idx[l] = if better {
                b.first_idx.wrapping_add(l as u32)
            } else {
                self.min_idx[l]
            };
            for (a, ca) in c.into_iter().enumerate() {
                self.min_pt[a][l] = if better { ca } else { self.min_pt[a][l] };
            }
            let n = fmax(d2.sqrt(), 1e-20);
            let e = fmax(n * k.e_slope + k.e_at_centre, k.e_floor);
            let w = 1.0 / ((1.0 + exp2_approx(e)) * n);
            let w = if inside { w } else { 0.0 };
            let dv = [c[0] - k.px, c[1] - k.py, c[2] - k.pz];
            for (a, da) in dv.into_iter().enumerate() {
                self.sum[a][l] -= w * da;
            }
        }
    }

    /// The lanes reduced in lane order.
    pub(super) fn reduce(&self) -> FrontPart {
        let mut out = FrontPart::default();
        for l in 0..CHUNK {
            let (d2, idx) = (self.min_d2[l], self.min_idx[l]);
            if d2 < out.best_d2 || (d2 == out.best_d2 && idx < out.best_idx) {
                out.best_d2 = d2;
                out.best_idx = idx;
                out.best = [self.min_pt[0][l], self.min_pt[1][l], self.min_pt[2][l]];
            }
            out.count += self.count[l];
            for a in 0..3 {
                out.sum[a] += self.sum[a][l];
            }
        }
        out
    }
}

/// Adds one aligned segment of camera k's row to `acc`, sphere `plan`'s front pass over it:
/// `ds`, `xs` the segment's depths and x ray factors (0 depth in lanes that cannot count:
/// outside the span, or not among a caller's candidates), `y` the row's ray factor,
/// `first_idx` lane 0's pixel index. Branch-free candidates (valid, in front of P, O or O′
/// within reach) over the fixed-size segment, so it vectorises; the clearing test only when
/// some lane is a candidate. The several-camera kernel's front pass and the per-cycle one
/// ([`crate::MultiCandidateSet`]) both add through here, so their sums are the same.
#[inline(always)]
pub(super) fn add_segment(
    acc: &mut FrontLanes,
    ctx: &ClearingContext<'_>,
    k: usize,
    plan: &FrontPlan,
    (ds, xs, y): (&[f32; CHUNK], &[f32; CHUNK], f32),
    first_idx: u32,
) {
    let c = &plan.k;
    let p = [c.px, c.py, c.pz];
    let mut keep = [false; CHUNK];
    let (mut n_o, mut n_a) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
    for l in 0..CHUNK {
        let (d, x) = (ds[l], xs[l]);
        let front = (d > 0.0) & (d < p[2]);
        n_o[l] = dist2([x * d, y * d, d], p);
        n_a[l] = dist2([x * p[2], y * p[2], p[2]], p);
        keep[l] = front & ((n_o[l] < c.reach2) | (n_a[l] < c.reach2));
    }
    if !keep.iter().fold(false, |a, &b| a | b) {
        return;
    }
    let mut cleared = [false; CHUNK];
    ctx.clear_lanes(k, (xs, y, p[2]), &plan.sphere, &keep, &mut cleared);
    let block = FrontBlock {
        ds,
        xs,
        y,
        keep: &keep,
        cleared: &cleared,
        n_o: &n_o,
        n_a: &n_a,
        first_idx,
    };
    acc.add(&block, c);
}
