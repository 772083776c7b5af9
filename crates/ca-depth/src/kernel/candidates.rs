//! Per-cycle distances against the latest frame (issue 19): once per frame, the obstacle
//! pixels a control point can come within ρ of while it moves at most a margin δ from where
//! it was at capture time; then, every control cycle, the kernel's own per-pixel evaluation
//! ([`scan_block`] and the kernel's reduction) over those pixels only, for the point where it is now.
//!
//! Why the extraction keeps every pixel that matters: the kernel evaluates a pixel O at
//! O′ = a·max(d_O, z_P′) (a = (x_u, y_v, 1) its ray factors), a point of the pixel's
//! *shadow ray* {a·t : t ≥ d_O}. If the current centre P′ is within δ of the capture centre
//! P, then ‖O′ − P′‖ ≥ dist(P′, shadow ray) ≥ dist(P, shadow ray) − δ, so a pixel whose
//! shadow ray stays r + ρ + δ away from P is out of range at every such P′. The extraction
//! keeps the kernel's lane blocks (8 aligned pixels of a row) holding any pixel whose shadow
//! ray comes nearer (plus a pad against rounding), in scan order.
//!
//! Why the result is the kernel's, bit for bit: the evaluation runs the kernel's distance
//! and weight passes on the same lane blocks (same lanes, same pixel indices) and sums them
//! per band of [`BAND_ROWS`] rows, bands in order, as the kernel does; the extra blocks
//! outside the current window hold only out-of-range pixels, which add exactly nothing. The
//! window and blind counts come from per-row prefix counts of blind pixels. The result
//! equals [`DistanceKernel::compute`](super::DistanceKernel::compute) at the current centre
//! (tested on random poses against the kernel, and shown to differ with a cut margin).
//!
//! Several cameras: one `CandidateSet` per camera (a perception stage keeps a `Vec` of
//! them); each is extracted from its own filtered frame.

use super::lanes::{scan_block, Held, LaneAcc, FAR_M, LANES};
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
    /// not extracted: nothing was written.
    Incomplete,
    /// The sphere is one the kernel rejects (non-finite, behind the camera, too far):
    /// nothing was written.
    Invalid,
}

/// One lane block of a row: the kernel's 8 aligned pixels (padded with invalid pixels past
/// the row's end).
#[derive(Debug, Clone, Copy)]
struct Block {
    u: u16,
    v: u16,
    /// How far, metres, the centre must move from its capture position before a pixel of
    /// the block can be in range: min over its pixels of dist(P, shadow ray) − (r + ρ).
    needs_move_m: f32,
    depth_m: [f32; LANES],
}

/// One control point's extraction.
#[derive(Debug, Clone, Copy, Default)]
struct Extracted {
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
    blocks: Vec<Block>,
    max_blocks: usize,
    /// Per row v in `prefix_rows`: (w + 1) running counts of blind pixels (no depth reading:
    /// 0, negative, NaN), `blind_prefix[v·(w+1) + u]` = blind pixels of columns < u.
    blind_prefix: Vec<u32>,
    prefix_rows: (usize, usize),
}

impl Clone for CandidateSet {
    /// A copy with room for `max_blocks` blocks, like the original (a derived clone would
    /// size the block buffer to the blocks held, and the next extraction would allocate).
    fn clone(&self) -> Self {
        let mut blocks = Vec::with_capacity(self.max_blocks);
        blocks.extend_from_slice(&self.blocks);
        CandidateSet {
            kernel: self.kernel.clone(),
            camera: self.camera.clone(),
            params: self.params,
            stamp_ns: self.stamp_ns,
            points: self.points.clone(),
            count: self.count,
            blocks,
            max_blocks: self.max_blocks,
            blind_prefix: self.blind_prefix.clone(),
            prefix_rows: self.prefix_rows,
        }
    }
}

impl CandidateSet {
    /// A set for `camera`, up to `max_points` control points and `max_blocks` lane blocks
    /// over all points (8 pixels each, 36 bytes).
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
            blocks: Vec::with_capacity(max_blocks),
            max_blocks,
            blind_prefix: vec![0; (w + 1) * h],
            prefix_rows: (1, 0),
        })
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

    /// Lane blocks kept over all points (8 pixels each).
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
        for (i, (s, &margin_m)) in spheres.iter().zip(margins_m).enumerate() {
            let start = self.blocks.len();
            // The blind counts cover the full margin's window, whatever the cut.
            let p = s.center_in_camera_m.map(f64::from);
            let full = self.reach_m(s, margin_m) + SPAN_PAD_M;
            if let Some((v0, v1)) =
                ball_extent(&self.camera, p, full).and_then(|e| extent_rows(&self.camera, &e))
            {
                rows = (rows.0.min(v0), rows.1.max(v1));
            }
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
        self.fill_blind_prefix(frame, rows);
        Ok(())
    }

    /// The extraction radius r + ρ + δ (+ pad), metres.
    fn reach_m(&self, s: &ControlSphere, margin_m: f64) -> f64 {
        f64::from(s.radius_m) + f64::from(self.params.rho_m) + margin_m + EXTRACT_PAD_M
    }

    /// One point's blocks, in scan order. False if the blocks did not fit.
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
        for v in v0..=v1 {
            let (u0, u1) = spans.bounds(v as f64);
            if u0 > u1 {
                continue;
            }
            let (b0, b1) = (u0 as usize / LANES, u1 as usize / LANES);
            let row = &depth[v * width..(v + 1) * width];
            let y = ray_y[v];
            for b in b0..=b1 {
                let lo = (b * LANES).min(width);
                let hi = (lo + LANES).min(width);
                // Padded past the row's end with invalid pixels, as in the kernel.
                let mut block = [0.0f32; LANES];
                let mut xs = [0.0f32; LANES];
                block[..hi - lo].copy_from_slice(&row[lo..hi]);
                xs[..hi - lo].copy_from_slice(&ray_x[lo..hi]);
                let nearest2 = block_distance2(pf, &xs, y, &block, far);
                if nearest2 < reach2 {
                    if self.blocks.len() == self.max_blocks {
                        return false;
                    }
                    self.blocks.push(Block {
                        u: lo as u16,
                        v: v as u16,
                        needs_move_m: nearest2.sqrt() - in_range_m,
                        depth_m: block,
                    });
                }
            }
        }
        true
    }

    /// Blind-pixel prefix counts of rows `rows.0..=rows.1`.
    fn fill_blind_prefix(&mut self, frame: &DepthFrame, rows: (usize, usize)) {
        self.prefix_rows = rows;
        if rows.0 > rows.1 {
            return;
        }
        let width = self.camera.width() as usize;
        let depth = frame.depth_m();
        for v in rows.0..=rows.1 {
            let prefix = &mut self.blind_prefix[v * (width + 1)..(v + 1) * (width + 1)];
            let mut n = 0u32;
            prefix[0] = 0;
            for (slot, &d) in prefix[1..]
                .iter_mut()
                .zip(&depth[v * width..(v + 1) * width])
            {
                n += u32::from(!(d > 0.0));
                *slot = n;
            }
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
        let Some(e) = self.points[..self.count].get(index) else {
            return Coverage::Incomplete;
        };
        if !e.complete {
            return Coverage::Incomplete;
        }
        let c = current.center_in_camera_m;
        let valid = c.iter().all(|x| x.is_finite())
            && current.radius_m.is_finite()
            && current.radius_m >= 0.0
            && c[2] > 0.0
            && c[2] + current.radius_m + self.params.rho_m < 0.5 * FAR_M;
        if !valid {
            return Coverage::Invalid;
        }
        let p0 = e.at_capture.center_in_camera_m;
        let moved2: f64 = (0..3)
            .map(|k| (f64::from(c[k]) - f64::from(p0[k])).powi(2))
            .sum();
        if current.radius_m != e.at_capture.radius_m || moved2 > e.margin_m * e.margin_m {
            return Coverage::OutsideMargin;
        }
        let plan = SpherePlan::new(&self.camera, &self.params, current);
        let Some((window, blind)) = self.window_counts(&plan) else {
            return Coverage::OutsideMargin;
        };
        let blocks = &self.blocks[e.blocks.0..e.blocks.1];
        let mut acc = self.scan(blocks, &plan, (moved2.sqrt() + SKIP_SLACK_M) as f32);
        acc.window = window;
        acc.blind = blind;
        let width = self.camera.width() as usize;
        let depth_at = |idx: usize| {
            let (u, v) = ((idx % width) as u16, (idx / width) as u16);
            let at = blocks.partition_point(|b| (b.v, b.u) <= (v, u));
            at.checked_sub(1)
                .and_then(|i| blocks.get(i))
                .and_then(|b| b.depth_m.get(usize::from(u - b.u)).copied())
                .unwrap_or(0.0)
        };
        *out = self.kernel.finish(depth_at, current, &acc);
        Coverage::Exact
    }

    /// The kernel's distance and weight passes over `blocks`, per band of rows, bands merged
    /// in order (see the module doc).
    /// Blocks that need a larger move than `moved_m` are skipped: all their pixels are out
    /// of range, they would add exactly nothing.
    fn scan(&self, blocks: &[Block], plan: &SpherePlan, moved_m: f32) -> LaneAcc {
        let (ray_x, ray_y) = self.camera.ray_factors();
        let width = self.camera.width() as usize;
        let k = &plan.k;
        let mut total = LaneAcc::new();
        let mut band_acc = LaneAcc::new();
        let mut held = Held::new();
        let mut band = usize::MAX;
        for b in blocks.iter().filter(|b| b.needs_move_m < moved_m) {
            let (u, v) = (usize::from(b.u), usize::from(b.v));
            if v / BAND_ROWS != band {
                held.flush(&mut band_acc, k);
                total.merge(&band_acc);
                band_acc = LaneAcc::new();
                band = v / BAND_ROWS;
            }
            let idx = (v * width + u) as u32;
            let y = ray_y.get(v).copied().unwrap_or(0.0);
            match ray_x
                .get(u..u + LANES)
                .and_then(|x| <&[f32; LANES]>::try_from(x).ok())
            {
                Some(x) => scan_block(&mut band_acc, &mut held, (&b.depth_m, x, y), idx, k),
                None => {
                    // The row's last block, past its end: padded as in the kernel.
                    let mut x = [0.0f32; LANES];
                    let xs = ray_x.get(u..).unwrap_or(&[]);
                    let n = xs.len().min(LANES);
                    x[..n].copy_from_slice(&xs[..n]);
                    scan_block(&mut band_acc, &mut held, (&b.depth_m, &x, y), idx, k);
                }
            }
        }
        held.flush(&mut band_acc, k);
        total.merge(&band_acc);
        total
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
        let width = self.camera.width() as usize;
        let (mut window, mut blind) = (0u32, 0u32);
        for v in v0..=v1 {
            let (u0, u1) = plan.spans.bounds(v as f64);
            if u0 > u1 {
                continue;
            }
            let (u0, u1) = (u0 as usize, u1 as usize);
            let prefix = &self.blind_prefix[v * (width + 1)..(v + 1) * (width + 1)];
            window = window.wrapping_add((u1 - u0 + 1) as u32);
            blind = blind.wrapping_add(prefix[u1 + 1] - prefix[u0]);
        }
        Some((window, blind))
    }
}

/// The least squared distance from `p` (camera frame, metres) to the shadow rays
/// {a·t : t ≥ d} of a lane block's pixels (x ray factors `xs`, the row's y factor `y`,
/// depths `depth`), `f32` (the extraction pad and the evaluation's slack cover its
/// rounding); +∞ if no pixel is valid and nearer than `far` (a shadow ray starting beyond
/// the ball's far side misses it; the kernel puts invalid and removed pixels at 10⁶ m).
/// Branch-free over the lanes, so it vectorises.
fn block_distance2(p: [f32; 3], xs: &[f32; LANES], y: f32, depth: &[f32; LANES], far: f32) -> f32 {
    let mut q2 = [f32::INFINITY; LANES];
    for l in 0..LANES {
        let (x, d) = (xs[l], depth[l]);
        let aa = x * x + y * y + 1.0;
        let t = (p[0] * x + p[1] * y + p[2]) / aa;
        let t = if t > d { t } else { d };
        let q = [x * t - p[0], y * t - p[1], t - p[2]];
        let dist2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        let valid = d > 0.0 && d <= far && d < FAR_M;
        q2[l] = if valid { dist2 } else { f32::INFINITY };
    }
    q2.iter()
        .fold(f32::INFINITY, |m, &v| if v < m { v } else { m })
}
