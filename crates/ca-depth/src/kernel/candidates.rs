//! Per-cycle distances against the latest frame (issue 19): once per frame, the obstacle
//! pixels a control point can come within ρ of while it moves at most a margin δ from where
//! it was at capture time; then, every control cycle, the kernel's own per-pixel evaluation
//! ([`scan_slots`], the kernel's distance and weight passes) over those pixels only, for the
//! point where it is now.
//!
//! Why the extraction keeps every pixel that matters: the kernel evaluates a pixel O at
//! O′ = a·max(d_O, z_P′) (a = (x_u, y_v, 1) its ray factors), a point of the pixel's
//! *shadow ray* {a·t : t ≥ d_O}. If the current centre P′ is within δ of the capture centre
//! P, then ‖O′ − P′‖ ≥ dist(P′, shadow ray) ≥ dist(P, shadow ray) − δ, so a pixel whose
//! shadow ray stays r + ρ + δ away from P is out of range at every such P′. The extraction
//! keeps, pixel by pixel, those whose shadow ray comes nearer (plus a pad against rounding).
//!
//! Layout: per band of [`BAND_ROWS`] rows, the kept pixels of each lane (column mod 8) in
//! scan order, packed into blocks of 8 slots (slot l: lane l's j-th pixel), struct of
//! arrays: depth, x and y ray factors per slot (what the per-pixel pass reads, 96 bytes a
//! block), the pixel indices apart (read once per evaluation).
//!
//! Why the result is the kernel's, bit for bit: each lane accumulator sees the same pixels
//! with the same arithmetic in the same order as in the kernel's scan (the kernel's pixel u
//! is in lane u mod 8; its out-of-reach pixels add exactly nothing), band sums are merged
//! in band order as the kernel does, and the minimum keeps the first pixel in scan order
//! per lane (block ordinals grow with each lane's pixel indices, mapped back before the
//! reduction's tie-break by index). The window and blind counts come from the kernel's
//! per-segment blind masks. The result equals
//! [`DistanceKernel::compute`](super::DistanceKernel::compute) at the current centre
//! (tested on random poses against the kernel, and shown to differ with a cut margin).
//!
//! Several cameras: [`MultiCandidateSet`] keeps one `CandidateSet` per camera, each
//! extracted from its own filtered frame, and evaluates the clearing rule per cycle.

mod multi_camera;
pub use multi_camera::MultiCandidateSet;

use super::lanes::{
    blind_in_span, blind_masks, block_mins, depth_key, scan_slots, BlindSegment, Held, LaneAcc,
    Slots, CULL_PX, FAR_M, LANES,
};
use super::spans::{ball_extent, extent_rows, RowSpans};
use super::{ControlSphere, DistanceKernel, PointDistance};
use super::{RepulsionParams, SpherePlan, BAND_ROWS, SPAN_PAD_M};
use crate::camera::Camera;
use crate::error::DepthError;
use crate::frame::DepthFrame;

/// Extra pad, metres, on the extraction radius r + ρ + δ: a superset is harmless, a pixel
/// lost to rounding is not.
const EXTRACT_PAD_M: f64 = 2e-3;

/// Slack, metres, on the move a block needs before it is evaluated (against the `f32`
/// rounding of its distance; evaluating more blocks is harmless).
const SKIP_SLACK_M: f64 = 1e-3;

/// How [`CandidateSet::evaluate`] answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coverage {
    /// The result is the kernel's at the given centre.
    Exact,
    /// The centre moved farther than the margin from its capture position (or the radius
    /// changed): nothing was written; use a full kernel run or an older result.
    OutsideMargin,
    /// The extraction ran out of its preallocated blocks for this point, or the point was
    /// not extracted, or (for [`CandidateSet::evaluate`]) the set keeps no window counts
    /// ([`CandidateSet::set_window_counts`]): nothing was written.
    Incomplete,
    /// The sphere is one the kernel rejects (non-finite, behind the camera, too far):
    /// nothing was written.
    Invalid,
}

/// Eight candidate pixels of one band of [`BAND_ROWS`] rows, packed by lane: slot l holds
/// the j-th candidate (in scan order) of the band's pixels whose column is ≡ l (mod 8), for
/// the block's j. Lane l's sums then see the same pixels in the same order as in the
/// kernel's scan (bit for bit), without the kernel's out-of-reach pixels.
/// The pixels themselves are in `CandidateSet::slots` (what the per-pixel pass reads), their
/// indices in `CandidateSet::pixel_idx` (read once per evaluation).
#[derive(Debug, Clone, Copy)]
struct Block {
    /// How far, metres, the centre must move from its capture position before a pixel of
    /// the block can be in range: min over its pixels of dist(P, shadow ray) − (r + ρ).
    needs_move_m: f32,
    band: u32,
}

/// Per-lane candidate lists of the band being extracted (scratch, sized once).
#[derive(Debug, Clone)]
struct LaneLists {
    /// Lane l's entries at `l·cap..`: pixel index and the move its pixel needs.
    idx: Vec<u32>,
    needs_m: Vec<f32>,
    len: [usize; LANES],
    cap: usize,
}

/// One control point's extraction.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Extracted {
    at_capture: ControlSphere,
    margin_m: f64,
    blocks: (usize, usize),
    complete: bool,
}

/// The candidate pixels of one camera's latest filtered frame for every control point, and
/// the per-cycle evaluation over them. All buffers are sized in [`CandidateSet::new`];
/// [`CandidateSet::extract`] and [`CandidateSet::evaluate`] allocate nothing (a clone
/// gets the full block capacity too).
#[derive(Debug)]
pub struct CandidateSet {
    /// The kernel's checks and final reduction (its scan buffers are not used).
    kernel: DistanceKernel,
    camera: Camera,
    params: RepulsionParams,
    stamp_ns: u64,
    points: Vec<Extracted>,
    count: usize,
    blocks: Blocks,
    max_blocks: usize,
    /// Per row v in `prefix_rows`: the kernel's blind-pixel masks and running counts of its
    /// culling segments (no depth reading: 0, negative, NaN), `segments_per_row` a row, so
    /// a span's blind count is O(1) from a table that stays in cache (8 bytes per 32 pixels).
    blind: Vec<BlindSegment>,
    segments_per_row: usize,
    /// Per row in `prefix_rows`: the kernel's culling keys ([`block_mins`]), the row's
    /// nearest valid depth then each segment's, `segments_per_row + 1` a row.
    keys: Vec<u32>,
    prefix_rows: (usize, usize),
    /// Whether the extraction fills `blind` (for [`CandidateSet::evaluate`]'s counts).
    window_counts: bool,
    lanes: LaneLists,
}

impl Clone for CandidateSet {
    /// A copy with room for `max_blocks` blocks, like the original (a derived clone would
    /// size the block buffer to the blocks held, and the next extraction would allocate).
    fn clone(&self) -> Self {
        let blocks = self.blocks.clone_with_capacity(self.max_blocks);
        CandidateSet {
            kernel: self.kernel.clone(),
            camera: self.camera.clone(),
            params: self.params,
            stamp_ns: self.stamp_ns,
            points: self.points.clone(),
            count: self.count,
            blocks,
            max_blocks: self.max_blocks,
            blind: self.blind.clone(),
            segments_per_row: self.segments_per_row,
            keys: self.keys.clone(),
            prefix_rows: self.prefix_rows,
            window_counts: self.window_counts,
            lanes: self.lanes.clone(),
        }
    }
}

impl CandidateSet {
    /// A set for `camera`, up to `max_points` control points and `max_blocks` packed blocks
    /// over all points (8 pixels each, 136 bytes).
    pub fn new(
        camera: &Camera,
        params: RepulsionParams,
        max_points: usize,
        max_blocks: usize,
    ) -> Result<CandidateSet, DepthError> {
        // The kernel's own parameter check.
        let kernel = DistanceKernel::new(camera, params, max_points)?;
        let (w, h) = (camera.width() as usize, camera.height() as usize);
        if w > usize::from(u16::MAX) || h > usize::from(u16::MAX) {
            return Err(DepthError::InvalidParameter {
                name: "camera width/height for candidate sets",
                value: w.max(h) as f64,
            });
        }
        Ok(CandidateSet {
            kernel,
            camera: camera.clone(),
            params,
            stamp_ns: 0,
            points: vec![Extracted::default(); max_points],
            count: 0,
            blocks: Blocks::with_capacity(max_blocks),
            max_blocks,
            blind: vec![BlindSegment::default(); w.div_ceil(CULL_PX) * h],
            segments_per_row: w.div_ceil(CULL_PX),
            keys: vec![0; (w.div_ceil(CULL_PX) + 1) * h],
            prefix_rows: (1, 0),
            window_counts: true,
            lanes: LaneLists {
                idx: vec![0; BAND_ROWS * w.div_ceil(LANES) * LANES],
                needs_m: vec![0.0; BAND_ROWS * w.div_ceil(LANES) * LANES],
                len: [0; LANES],
                cap: BAND_ROWS * w.div_ceil(LANES),
            },
        })
    }

    /// Whether the extraction keeps what [`CandidateSet::evaluate`]'s window and blind
    /// counts need (on after [`CandidateSet::new`]). Off, each extraction skips that pass
    /// over the rows (the control loop, which calls [`CandidateSet::evaluate_distance`],
    /// needs no counts) and `evaluate` answers [`Coverage::Incomplete`];
    /// `evaluate_distance` answers the same either way. Applies from the next extraction.
    pub fn set_window_counts(&mut self, on: bool) {
        self.window_counts = on;
        self.count = 0;
    }

    /// Capture time of the frame the set was extracted from, ns.
    pub fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }

    /// Control points extracted.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether no point was extracted.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Packed blocks kept over all points (8 pixel slots each).
    pub fn blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Extracts, from `frame` (captured at `stamp_ns`, filtered as the kernel gets it), the
    /// pixels each `spheres[i]` (at capture time) can come within ρ of while its centre stays
    /// within `margins_m[i]` metres of where it is. Errors as the kernel's `compute` (and a
    /// margin that is negative or not finite, or fewer margins than spheres); a point whose
    /// blocks do not fit is marked incomplete ([`Coverage::Incomplete`]).
    pub fn extract(
        &mut self,
        frame: &DepthFrame,
        stamp_ns: u64,
        spheres: &[ControlSphere],
        margins_m: &[f64],
    ) -> Result<(), DepthError> {
        self.extract_with_cut(frame, stamp_ns, spheres, margins_m, 1.0)
    }

    /// [`CandidateSet::extract`] keeping only the pixels within r + ρ + `cut`·δ while
    /// trusting the full margin δ: for the test that shows a cut bound gives wrong results.
    #[doc(hidden)]
    pub fn extract_with_cut(
        &mut self,
        frame: &DepthFrame,
        stamp_ns: u64,
        spheres: &[ControlSphere],
        margins_m: &[f64],
        cut: f64,
    ) -> Result<(), DepthError> {
        self.count = 0;
        self.blocks.clear();
        self.kernel
            .check_query(frame, spheres, self.points.len(), spheres.len())?;
        if let Some((index, &m)) = margins_m
            .iter()
            .enumerate()
            .find(|(_, m)| !(m.is_finite() && **m >= 0.0))
        {
            return Err(DepthError::InvalidParameter {
                name: "candidate margin_m",
                value: if index < spheres.len() { m } else { f64::NAN },
            });
        }
        if margins_m.len() < spheres.len() {
            return Err(DepthError::InvalidParameter {
                name: "candidate margins (fewer than spheres)",
                value: margins_m.len() as f64,
            });
        }
        self.stamp_ns = stamp_ns;
        let mut rows = (usize::MAX, 0usize);
        for (s, &margin_m) in spheres.iter().zip(margins_m) {
            // The blind counts cover the full margin's window, whatever the cut.
            let p = s.center_in_camera_m.map(f64::from);
            let full = self.reach_m(s, margin_m * cut.max(1.0)) + SPAN_PAD_M;
            if let Some((v0, v1)) =
                ball_extent(&self.camera, p, full).and_then(|e| extent_rows(&self.camera, &e))
            {
                rows = (rows.0.min(v0), rows.1.max(v1));
            }
        }
        self.fill_blind_prefix(frame, rows);
        for (i, (s, &margin_m)) in spheres.iter().zip(margins_m).enumerate() {
            let start = self.blocks.len();
            let reach = self.reach_m(s, margin_m * cut);
            let complete = self.extract_point(frame, s, reach);
            self.points[i] = Extracted {
                at_capture: *s,
                margin_m,
                blocks: (start, self.blocks.len()),
                complete,
            };
        }
        self.count = spheres.len();
        Ok(())
    }

    /// The extraction radius r + ρ + δ (+ pad), metres.
    fn reach_m(&self, s: &ControlSphere, margin_m: f64) -> f64 {
        f64::from(s.radius_m) + f64::from(self.params.rho_m) + margin_m + EXTRACT_PAD_M
    }

    /// One point's blocks, band by band in scan order. False if the blocks did not fit.
    fn extract_point(&mut self, frame: &DepthFrame, s: &ControlSphere, reach_m: f64) -> bool {
        let p = s.center_in_camera_m.map(f64::from);
        let Some((v0, v1)) = ball_extent(&self.camera, p, reach_m + SPAN_PAD_M)
            .and_then(|e| extent_rows(&self.camera, &e))
        else {
            return true;
        };
        let spans = RowSpans::new(&self.camera, p, reach_m + SPAN_PAD_M);
        let (ray_x, ray_y) = self.camera.ray_factors();
        let width = self.camera.width() as usize;
        let depth = frame.depth_m();
        let pf = s.center_in_camera_m;
        let reach = reach_m as f32;
        let reach2 = reach * reach;
        let in_range_m = s.radius_m + self.params.rho_m;
        // A pixel deeper than the ball's far side has its whole shadow ray beyond it.
        let far = pf[2] + reach;
        let far_key = depth_key(far);
        let n = self.segments_per_row;
        self.lanes.len = [0; LANES];
        let mut band = v0 / BAND_ROWS;
        for v in v0..=v1 {
            if v / BAND_ROWS != band {
                if !emit_band(
                    &mut self.blocks,
                    self.max_blocks,
                    &mut self.lanes,
                    &self.camera,
                    band,
                    depth,
                ) {
                    return false;
                }
                band = v / BAND_ROWS;
            }
            // Rows and segments with no valid depth nearer than `far` hold no candidate
            // (the row's key first: it is cheaper than the row's span).
            let keys = &self.keys[v * (n + 1)..(v + 1) * (n + 1)];
            if keys[0] > far_key {
                continue;
            }
            let (u0, u1) = spans.bounds(v as f64);
            if u0 > u1 {
                continue;
            }
            let (b0, b1) = (u0 as usize / LANES, u1 as usize / LANES);
            let row = &depth[v * width..(v + 1) * width];
            let y = ray_y[v];
            for b in b0..=b1 {
                if keys
                    .get(1 + b * LANES / CULL_PX)
                    .is_some_and(|&k| k > far_key)
                {
                    continue;
                }
                let lo = (b * LANES).min(width);
                let hi = (lo + LANES).min(width);
                // A whole block straight from the row (a copy to the stack first stalled
                // the vector loads); past the row's end padded with invalid pixels, as in
                // the kernel.
                let whole = <&[f32; LANES]>::try_from(&row[lo..hi]);
                let (block, xs) = match (whole, <&[f32; LANES]>::try_from(&ray_x[lo..hi])) {
                    (Ok(d), Ok(x)) => (*d, *x),
                    _ => (padded(&row[lo..hi]), padded(&ray_x[lo..hi])),
                };
                let q2 = lane_distance2(pf, &xs, y, &block, far);
                if q2.iter().all(|&q| !(q < reach2)) {
                    continue;
                }
                for (l, &q) in q2.iter().enumerate() {
                    if q < reach2 {
                        self.lanes
                            .push(l, (v * width + lo + l) as u32, q.sqrt() - in_range_m);
                    }
                }
            }
        }
        emit_band(
            &mut self.blocks,
            self.max_blocks,
            &mut self.lanes,
            &self.camera,
            band,
            depth,
        )
    }

    /// Blind-pixel prefix counts of rows `rows.0..=rows.1`.
    fn fill_blind_prefix(&mut self, frame: &DepthFrame, rows: (usize, usize)) {
        self.prefix_rows = rows;
        if rows.0 > rows.1 {
            return;
        }
        let width = self.camera.width() as usize;
        let n = self.segments_per_row;
        let depth = frame.depth_m();
        for v in rows.0..=rows.1 {
            let row = &depth[v * width..(v + 1) * width];
            if self.window_counts {
                blind_masks(row, &mut self.blind[v * n..(v + 1) * n], 0..n);
            }
            block_mins(row, &mut self.keys[v * (n + 1)..(v + 1) * (n + 1)], 0..n);
        }
    }

    /// Point `index`'s distance, closest point and repulsion with its centre at `current`
    /// (camera frame), against the extracted frame: exactly the kernel's result there when
    /// [`Coverage::Exact`] (else `out` is left as it was).
    pub fn evaluate(
        &self,
        index: usize,
        current: &ControlSphere,
        out: &mut PointDistance,
    ) -> Coverage {
        self.evaluate_with(index, current, out, true)
    }

    /// [`CandidateSet::evaluate`] without the window and blind pixel counts (left 0): what
    /// the control loop needs each cycle (its blind-window fault stays per frame); every
    /// other field is the kernel's, bit for bit. Skips a pass over the window's rows.
    pub fn evaluate_distance(
        &self,
        index: usize,
        current: &ControlSphere,
        out: &mut PointDistance,
    ) -> Coverage {
        self.evaluate_with(index, current, out, false)
    }

    fn evaluate_with(
        &self,
        index: usize,
        current: &ControlSphere,
        out: &mut PointDistance,
        counts: bool,
    ) -> Coverage {
        if counts && !self.window_counts {
            return Coverage::Incomplete;
        }
        let (e, moved2) = match self.covered(index, current) {
            Ok(covered) => covered,
            Err(coverage) => return coverage,
        };
        let plan = SpherePlan::new(&self.camera, &self.params, current);
        let counted = if counts {
            self.window_counts(&plan)
        } else {
            Some((0, 0))
        };
        let Some((window, blind)) = counted else {
            return Coverage::OutsideMargin;
        };
        let mut acc = self.scan_point(e, &plan, moved2);
        acc.window = window;
        acc.blind = blind;
        *out = self.finish_point(e, current, &acc);
        Coverage::Exact
    }

    /// Point `index`'s extraction if `current` is one it covers, with the squared move of
    /// its centre from capture, m²; else how [`CandidateSet::evaluate`] answers.
    pub(super) fn covered(
        &self,
        index: usize,
        current: &ControlSphere,
    ) -> Result<(&Extracted, f64), Coverage> {
        let Some(e) = self.points[..self.count].get(index) else {
            return Err(Coverage::Incomplete);
        };
        if !e.complete {
            return Err(Coverage::Incomplete);
        }
        let c = current.center_in_camera_m;
        let valid = c.iter().all(|x| x.is_finite())
            && current.radius_m.is_finite()
            && current.radius_m >= 0.0
            && c[2] > 0.0
            && c[2] + current.radius_m + self.params.rho_m < 0.5 * FAR_M;
        if !valid {
            return Err(Coverage::Invalid);
        }
        let p0 = e.at_capture.center_in_camera_m;
        let moved2: f64 = (0..3)
            .map(|k| (f64::from(c[k]) - f64::from(p0[k])).powi(2))
            .sum();
        if current.radius_m != e.at_capture.radius_m || moved2 > e.margin_m * e.margin_m {
            return Err(Coverage::OutsideMargin);
        }
        Ok((e, moved2))
    }

    /// The kernel's per-pixel passes over `e`'s blocks for `plan` (its centre moved
    /// `moved2.sqrt()` from capture), the lanes' minima mapped back to pixel indices.
    pub(super) fn scan_point(&self, e: &Extracted, plan: &SpherePlan, moved2: f64) -> LaneAcc {
        let range = e.blocks.0..e.blocks.1;
        let (slots, meta) = (
            &self.blocks.slots[range.clone()],
            &self.blocks.meta[range.clone()],
        );
        let pixel_idx = &self.blocks.pixel_idx[range];
        let mut acc = scan(slots, meta, plan, (moved2.sqrt() + SKIP_SLACK_M) as f32);
        // Block ordinals back to pixel indices (before the reduction's tie-break by index).
        for l in 0..LANES {
            if let Some(ix) = pixel_idx.get(acc.min_idx[l] as usize) {
                acc.min_idx[l] = ix[l];
            }
        }
        acc
    }

    /// The kernel's final reduction of `acc` (from [`CandidateSet::scan_point`] over `e`)
    /// for `current`.
    pub(super) fn finish_point(
        &self,
        e: &Extracted,
        current: &ControlSphere,
        acc: &LaneAcc,
    ) -> PointDistance {
        let range = e.blocks.0..e.blocks.1;
        let slots = &self.blocks.slots[range.clone()];
        let pixel_idx = &self.blocks.pixel_idx[range];
        let width = self.camera.width() as usize;
        let depth_at = |idx: usize| {
            // Lane l's indices never decrease over the point's blocks (see `emit_band`).
            let l = idx % width % LANES;
            let at = pixel_idx.partition_point(|ix| (ix[l] as usize) < idx);
            pixel_idx
                .get(at)
                .filter(|ix| ix[l] as usize == idx)
                .and(slots.get(at))
                .map_or(0.0, |b| b.depth[l])
        };
        self.kernel.finish(depth_at, current, acc)
    }

    /// The kernel's window and blind counts for `plan`; `None` if a row of its window has
    /// no prefix counts (the point is outside what was extracted).
    fn window_counts(&self, plan: &SpherePlan) -> Option<(u32, u32)> {
        let Some((v0, v1)) = plan.rows else {
            return Some((0, 0));
        };
        if v0 < self.prefix_rows.0 || v1 > self.prefix_rows.1 {
            return None;
        }
        let n = self.segments_per_row;
        let (mut window, mut blind) = (0u32, 0u32);
        // Rows' spans in batches (branch-free, so a batch vectorises), then their counts.
        const BATCH: usize = 8;
        let mut v = v0;
        while v <= v1 {
            let rows = (v1 + 1 - v).min(BATCH);
            let mut spans = [(1.0f64, 0.0f64); BATCH];
            for (i, span) in spans.iter_mut().enumerate() {
                *span = plan.spans.bounds((v + i) as f64);
            }
            for (i, &(u0, u1)) in spans[..rows].iter().enumerate() {
                if u0 > u1 {
                    continue;
                }
                let (u0, u1) = (u0 as usize, u1 as usize);
                let segments = &self.blind[(v + i) * n..(v + i + 1) * n];
                window = window.wrapping_add((u1 - u0 + 1) as u32);
                blind = blind.wrapping_add(blind_in_span(segments, u0, u1));
            }
            v += rows;
        }
        Some((window, blind))
    }
}

/// The kernel's distance and weight passes over a point's blocks, per band of rows, bands
/// merged in order (see the module doc); minima indexed by block ordinal.
/// Blocks that need a larger move than `moved_m` are skipped: all their pixels are out
/// of range, they would add exactly nothing.
fn scan(slots: &[Slots], meta: &[Block], plan: &SpherePlan, moved_m: f32) -> LaneAcc {
    // Slots hold depths in (0, FAR_M], so a floor ≤ 0 selects nothing (NaN keeps the select).
    if !(plan.k.depth_floor <= 0.0) {
        scan_bands::<true>(slots, meta, plan, moved_m)
    } else {
        scan_bands::<false>(slots, meta, plan, moved_m)
    }
}

/// [`scan`], with (`FLOORED`) or without the depth floor's select ([`scan_slots`]).
fn scan_bands<const FLOORED: bool>(
    slots: &[Slots],
    meta: &[Block],
    plan: &SpherePlan,
    moved_m: f32,
) -> LaneAcc {
    let k = &plan.k;
    let mut total = LaneAcc::new();
    let mut band_acc = LaneAcc::new();
    let mut held = Held::new();
    let mut band = u32::MAX;
    for (j, (s, b)) in slots.iter().zip(meta).enumerate() {
        if !(b.needs_move_m < moved_m) {
            continue;
        }
        if b.band != band {
            held.flush(&mut band_acc, k);
            total.merge(&band_acc);
            band_acc = LaneAcc::new();
            band = b.band;
        }
        scan_slots::<FLOORED>(&mut band_acc, &mut held, s, j as u32, k);
    }
    held.flush(&mut band_acc, k);
    total.merge(&band_acc);
    total
}

/// A set's packed blocks, struct of arrays: the pixels the per-pixel pass reads, the
/// per-block skip data, and the pixel indices (read once per evaluation).
#[derive(Debug)]
struct Blocks {
    slots: Vec<Slots>,
    meta: Vec<Block>,
    pixel_idx: Vec<[u32; LANES]>,
}

impl Blocks {
    fn with_capacity(n: usize) -> Blocks {
        Blocks {
            slots: Vec::with_capacity(n),
            meta: Vec::with_capacity(n),
            pixel_idx: Vec::with_capacity(n),
        }
    }

    /// A copy with room for `n` blocks.
    fn clone_with_capacity(&self, n: usize) -> Blocks {
        let mut copy = Blocks::with_capacity(n.max(self.len()));
        copy.slots.extend_from_slice(&self.slots);
        copy.meta.extend_from_slice(&self.meta);
        copy.pixel_idx.extend_from_slice(&self.pixel_idx);
        copy
    }

    fn len(&self) -> usize {
        self.slots.len()
    }

    fn clear(&mut self) {
        self.slots.clear();
        self.meta.clear();
        self.pixel_idx.clear();
    }
}

/// Packs the lane lists of `band` into blocks (emptying the lists). False if they did
/// not fit.
fn emit_band(
    blocks: &mut Blocks,
    max_blocks: usize,
    lanes: &mut LaneLists,
    camera: &Camera,
    band: usize,
    depth: &[f32],
) -> bool {
    let n = lanes.len.iter().copied().max().unwrap_or(0);
    if blocks.len() + n > max_blocks {
        return false;
    }
    let (ray_x, ray_y) = camera.ray_factors();
    let width = camera.width() as usize;
    // Empty slots: an index at least every candidate's of the band (and below the next
    // band's), so each lane's indices never decrease over a point's blocks.
    let band_last = ((band + 1) * BAND_ROWS * width - 1) as u32;
    for j in 0..n {
        let mut slots = Slots {
            depth: [FAR_M; LANES],
            x: [0.0; LANES],
            y: [0.0; LANES],
        };
        let mut pixel_idx = [band_last; LANES];
        let mut needs = f32::INFINITY;
        // Lane l of four arrays at once.
        #[allow(clippy::needless_range_loop)]
        for l in 0..LANES {
            if j >= lanes.len[l] {
                continue;
            }
            let at = l * lanes.cap + j;
            let idx = lanes.idx[at];
            let i = idx as usize;
            slots.depth[l] = depth[i];
            slots.x[l] = ray_x[i % width];
            slots.y[l] = ray_y[i / width];
            pixel_idx[l] = idx;
            needs = needs.min(lanes.needs_m[at]);
        }
        blocks.slots.push(slots);
        blocks.pixel_idx.push(pixel_idx);
        blocks.meta.push(Block {
            needs_move_m: needs,
            band: band as u32,
        });
    }
    lanes.len = [0; LANES];
    true
}

impl LaneLists {
    /// Appends a candidate to lane `l`'s list (the list has room for every pixel of a band's
    /// lane, so it never overflows).
    fn push(&mut self, l: usize, idx: u32, needs_m: f32) {
        let n = self.len[l];
        if n < self.cap {
            self.idx[l * self.cap + n] = idx;
            self.needs_m[l * self.cap + n] = needs_m;
            self.len[l] = n + 1;
        }
    }
}

/// Up to `LANES` values, padded with zeros (invalid pixels) to `LANES`.
fn padded(values: &[f32]) -> [f32; LANES] {
    let mut out = [0.0; LANES];
    let n = values.len().min(LANES);
    out[..n].copy_from_slice(&values[..n]);
    out
}

/// Per lane, the squared distance from `p` (camera frame, metres) to the shadow ray
/// {a·t : t ≥ d} of a lane block's pixel (x ray factors `xs`, the row's y factor `y`,
/// depths `depth`), `f32` (the extraction pad and the evaluation's slack cover its
/// rounding); +∞ if the pixel is not valid or not nearer than `far` (a shadow ray starting
/// beyond the ball's far side misses it; the kernel puts invalid and removed pixels at
/// 10⁶ m). Branch-free over the lanes, so it vectorises.
fn lane_distance2(
    p: [f32; 3],
    xs: &[f32; LANES],
    y: f32,
    depth: &[f32; LANES],
    far: f32,
) -> [f32; LANES] {
    let mut q2 = [f32::INFINITY; LANES];
    for l in 0..LANES {
        let (x, d) = (xs[l], depth[l]);
        let aa = x * x + y * y + 1.0;
        let t = (p[0] * x + p[1] * y + p[2]) / aa;
        let t = if t > d { t } else { d };
        let q = [x * t - p[0], y * t - p[1], t - p[2]];
        let dist2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        // `&`, not `&&`: short-circuit tests branch per lane and kept this loop scalar
        // (the extraction took 1.4 ms a frame instead of 1.0 ms in the bench).
        let valid = (d > 0.0) & (d <= far) & (d < FAR_M);
        q2[l] = if valid { dist2 } else { f32::INFINITY };
    }
    q2
}
