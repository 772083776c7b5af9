//! The depth-space distance kernel and repulsive vectors (SPEC §3, paper §III).
//!
//! For a control sphere (centre P, radius r) and an obstacle pixel O = (u, v, d_O):
//! d_eff = max(d_O, d_P); O′ = back-project(u, v, d_eff); D = O′ − P; dist = ‖D‖ − r.
//! Only pixels with dist < ρ count. The kernel scans, row by row, the exact span of pixels
//! whose viewing ray meets the ball of radius r + ρ around P (see [`row_span`]); a pixel
//! outside it has every point of its ray farther than r + ρ from P, so it cannot be in
//! range whatever its depth.
//!
//! Inner loop: contiguous `f32` rows processed in lanes of [`LANES`] pixels with selects
//! instead of branches, so the compiler emits SIMD code. Two passes per sphere: the distance
//! pass (d², minimum, count) runs over every block of the span; the blocks holding a pixel in
//! range are set aside without a branch and weighed (square root, exponential, division)
//! [`PENDING`] at a time in a straight loop. Before the spheres' passes over a row, the row's
//! nearest depth per aligned segment of [`CULL_PX`] pixels is stored; a sphere skips, without
//! reading them, the segments lying wholly behind its ball (nearest depth > d_P + r + ρ),
//! typically the walls and floor.
//!
//! Parallel tasks are bands of [`BAND_ROWS`] image rows: a task finds its rows' segment
//! depths, then runs every sphere over them while they are in the core's cache. Each sphere
//! sums its bands in band order, so the result does not depend on the thread count.

use std::ops::Range;

use nalgebra::Point3;
use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::DepthError;
use crate::geometry::sphere_extent;

/// Pixels processed together in the inner loop (one or two SIMD registers).
const LANES: usize = 8;

/// Pixels per culling segment of a row (a multiple of `LANES`): a segment whose nearest
/// depth lies behind a sphere's ball is skipped. Coarser than a lane block, so the
/// per-frame pass that finds the nearest depths costs little more than reading the frame.
const CULL_PX: usize = 4 * LANES;

/// When the ball of radius r + ρ reaches this depth (metres, camera frame) the whole image
/// is scanned.
pub const NEAR_LIMIT_M: f64 = 0.05;

/// Safety pad, metres, added to r + ρ when computing the scanned spans, so `f32`/`f64`
/// rounding can never drop a pixel on the border.
const SPAN_PAD_M: f64 = 1e-4;

/// Repulsion parameters (SPEC §3, paper Fig. 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RepulsionParams {
    /// Surveillance distance ρ from the sphere surface, metres.
    pub rho_m: f32,
    /// Steepness α of the magnitude function (dimensionless).
    pub alpha: f32,
    /// Maximum repulsive speed, m/s.
    pub v_max_m_s: f32,
}

impl Default for RepulsionParams {
    /// ρ = 0.4 m, α = 6, v_max = 0.5 m/s.
    fn default() -> Self {
        RepulsionParams {
            rho_m: 0.4,
            alpha: 6.0,
            v_max_m_s: 0.5,
        }
    }
}

impl RepulsionParams {
    fn validate(&self) -> Result<(), DepthError> {
        let bad = |name: &'static str, value: f32| DepthError::InvalidParameter {
            name,
            value: f64::from(value),
        };
        if !(self.rho_m.is_finite() && self.rho_m > 0.0) {
            return Err(bad("rho_m", self.rho_m));
        }
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return Err(bad("alpha", self.alpha));
        }
        if !(self.v_max_m_s.is_finite() && self.v_max_m_s >= 0.0) {
            return Err(bad("v_max_m_s", self.v_max_m_s));
        }
        Ok(())
    }
}

/// A control sphere in the camera optical frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlSphere {
    /// Centre P, metres, camera optical frame.
    pub center_in_camera_m: [f32; 3],
    /// Radius r, metres.
    pub radius_m: f32,
}

/// Result for one control sphere.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointDistance {
    /// Minimum surface distance ‖D‖ − r over the in-range pixels, metres (negative =
    /// penetration); `None` when no valid pixel is within ρ.
    pub min_distance_m: Option<f32>,
    /// The closest obstacle point O′ (after the occlusion rule, i.e. at depth
    /// max(d_O, d_P)), metres, camera frame; zero when `min_distance_m` is `None`.
    pub closest_point_in_camera_m: [f32; 3],
    /// Repulsive velocity, m/s, camera frame: direction from the weighted sum of the
    /// in-range pixels, magnitude v(dist_min); zero when `min_distance_m` is `None`.
    pub repulsive_in_camera_m_s: [f32; 3],
    /// Number of valid pixels with dist < ρ.
    pub pixels_in_range: u32,
}

/// Magnitude function of the paper (Fig. 1), m/s:
/// v(d) = v_max / (1 + exp((d·2/ρ − 1)·α)), with d (metres) clamped at 0 (NaN counts as 0).
pub fn repulsive_magnitude(distance_m: f32, params: &RepulsionParams) -> f32 {
    let d = if distance_m > 0.0 { distance_m } else { 0.0 };
    params.v_max_m_s / (1.0 + ((d * 2.0 / params.rho_m - 1.0) * params.alpha).exp())
}

/// The distance kernel: validated camera and parameters; every call to
/// [`DistanceKernel::compute`] is allocation-free.
#[derive(Debug, Clone)]
pub struct DistanceKernel {
    camera: Camera,
    params: RepulsionParams,
    max_points: usize,
    /// Per row: the key ([`depth_key`]) of the row's smallest valid depth, then that of each
    /// aligned segment of `CULL_PX` pixels (`u32::MAX` if none). Rebuilt from each frame;
    /// lets a sphere skip segments lying wholly behind its ball (d > d_P + r + ρ ⇒ out of
    /// range) without reading their pixels.
    block_key: Vec<u32>,
    /// Per sphere of the current call: its constants, rows and spans.
    plans: Vec<SpherePlan>,
    /// Accumulators of the parallel tasks: per band of [`BAND_ROWS`] image rows, one per
    /// sphere (`max_points` apart).
    band_acc: Vec<LaneAcc>,
}

impl DistanceKernel {
    /// Builds a kernel for `camera` and up to `max_points` control spheres per call.
    pub fn new(
        camera: &Camera,
        params: RepulsionParams,
        max_points: usize,
    ) -> Result<DistanceKernel, DepthError> {
        params.validate()?;
        let blocks = ((camera.width() as usize).div_ceil(CULL_PX) + 1) * camera.height() as usize;
        Ok(DistanceKernel {
            camera: camera.clone(),
            params,
            max_points,
            block_key: vec![u32::MAX; blocks],
            plans: vec![SpherePlan::EMPTY; max_points],
            band_acc: vec![LaneAcc::new(); max_points * bands(camera)],
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RepulsionParams {
        &self.params
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Computes `out[i]` for every `spheres[i]` (parallel over bands of rows with rayon).
    ///
    /// Errors (nothing is written): the frame size differs from the camera's, more spheres
    /// than `max_points` or than `out` holds, a sphere with a non-finite centre or a negative
    /// radius, or a centre at or behind the camera plane (z ≤ 0) or absurdly far
    /// (z + r + ρ ≥ 5·10⁵ m). No allocation.
    pub fn compute(
        &mut self,
        frame: &DepthFrame,
        spheres: &[ControlSphere],
        out: &mut [PointDistance],
    ) -> Result<(), DepthError> {
        let (w, h) = (self.camera.width(), self.camera.height());
        if frame.width() != w || frame.height() != h {
            return Err(DepthError::FrameSize {
                frame_width: frame.width(),
                frame_height: frame.height(),
                camera_width: w,
                camera_height: h,
            });
        }
        if spheres.len() > self.max_points || spheres.len() > out.len() {
            return Err(DepthError::PointCount {
                count: spheres.len(),
                max: self.max_points,
                out_len: out.len(),
            });
        }
        for (index, s) in spheres.iter().enumerate() {
            let c = s.center_in_camera_m;
            if !(c.iter().all(|x| x.is_finite()) && s.radius_m.is_finite() && s.radius_m >= 0.0) {
                return Err(DepthError::InvalidPoint {
                    index,
                    radius_m: s.radius_m,
                });
            }
            if c[2] <= 0.0 {
                return Err(DepthError::PointBehindCamera { index, z_m: c[2] });
            }
            if c[2] + s.radius_m + self.params.rho_m >= 0.5 * FAR_M {
                return Err(DepthError::InvalidPoint {
                    index,
                    radius_m: s.radius_m,
                });
            }
        }
        let depth = frame.depth_m();
        let n = spheres.len();
        for (plan, s) in self.plans.iter_mut().zip(spheres) {
            *plan = SpherePlan::new(&self.camera, &self.params, s);
        }
        let (rows, segments) = self.read_region(spheres);
        let (w, mp) = (w as usize, self.max_points);
        let per_row = w.div_ceil(CULL_PX) + 1;
        let scan = BandScan {
            camera: &self.camera,
            plans: &self.plans[..n],
            rows,
            segments,
        };
        // One task per band of rows (see the module doc); the bands are merged in band order.
        self.block_key
            .par_chunks_mut(BAND_ROWS * per_row)
            .zip(depth.par_chunks(BAND_ROWS * w))
            .zip(self.band_acc.par_chunks_mut(mp))
            .with_max_len(1)
            .enumerate()
            .for_each(|(band, ((keys, depth), accs))| scan.band(band, keys, depth, accs));
        for (i, o) in out.iter_mut().enumerate().take(n) {
            let plan = &self.plans[i];
            let mut acc = LaneAcc::new();
            if let Some((v0, v1)) = plan.rows {
                for band in v0 / BAND_ROWS..=v1 / BAND_ROWS {
                    if let Some(b) = self.band_acc.get(band * mp + i) {
                        acc.merge(b);
                    }
                }
            }
            *o = self.finish(depth, &spheres[i], &acc);
        }
        Ok(())
    }

    /// The rows and culling segments any sphere's scan can read: the union of the balls'
    /// projected extents (radius r + ρ plus the span pad, one pixel of slack), clipped to
    /// the image. The culling keys elsewhere are left stale: no scan reads them.
    fn read_region(&self, spheres: &[ControlSphere]) -> (Range<usize>, Range<usize>) {
        let rho = f64::from(self.params.rho_m);
        let union = spheres
            .iter()
            .filter_map(|s| {
                let c = s.center_in_camera_m.map(f64::from);
                let reach = f64::from(s.radius_m) + rho + SPAN_PAD_M;
                sphere_extent(&self.camera, &Point3::from(c), reach, NEAR_LIMIT_M)
            })
            .reduce(|a, b| a.union(&b));
        let Some(e) = union else {
            return (0..0, 0..0);
        };
        let (w, h) = (self.camera.width() as f64, self.camera.height() as f64);
        let clip = |lo: f64, hi: f64, n: f64| {
            let lo = (lo - 1.0).floor().clamp(0.0, n);
            let hi = (hi + 2.0).floor().clamp(0.0, n);
            lo as usize..(hi as usize).max(lo as usize)
        };
        let rows = clip(e.v_lo, e.v_hi, h);
        let cols = clip(e.u_lo, e.u_hi, w);
        (rows, cols.start / CULL_PX..cols.end.div_ceil(CULL_PX))
    }

    /// Reduces the lane accumulators to the result.
    fn finish(&self, depth: &[f32], s: &ControlSphere, acc: &LaneAcc) -> PointDistance {
        let (ray_x, ray_y) = self.camera.ray_factors();
        let width = self.camera.width() as usize;
        let mut best = (f32::INFINITY, u32::MAX);
        let mut count = 0u32;
        let mut sum = [0.0f32; 3];
        for l in 0..LANES {
            let cand = (acc.min_d2[l], acc.min_idx[l]);
            if cand.0 < best.0 || (cand.0 == best.0 && cand.1 < best.1) {
                best = cand;
            }
            count += acc.count[l];
            sum[0] += acc.sx[l];
            sum[1] += acc.sy[l];
            sum[2] += acc.sz[l];
        }
        if !(best.0 < f32::INFINITY) {
            return PointDistance::default();
        }
        let idx = best.1 as usize;
        let (u, v) = (idx % width, idx / width);
        let p = s.center_in_camera_m;
        let de = fmax(depth[idx], p[2]);
        let o = [ray_x[u] * de, ray_y[v] * de, de];
        let d = [o[0] - p[0], o[1] - p[1], o[2] - p[2]];
        let norm_d = norm3(d);
        let dist = norm_d - s.radius_m;
        let norm_sum = norm3(sum);
        let dir = if norm_sum > 1e-6 {
            scale3(sum, 1.0 / norm_sum)
        } else if norm_d > 0.0 {
            scale3(d, -1.0 / norm_d)
        } else {
            // The obstacle point is the sphere centre itself: push towards the camera.
            let np = norm3(p);
            scale3(p, -1.0 / np)
        };
        let mag = repulsive_magnitude(dist, &self.params);
        PointDistance {
            min_distance_m: Some(dist),
            closest_point_in_camera_m: o,
            repulsive_in_camera_m_s: scale3(dir, mag),
            pixels_in_range: count,
        }
    }
}

use crate::frame::DepthFrame;

/// Image rows per parallel task.
const BAND_ROWS: usize = 16;

/// Bands of [`BAND_ROWS`] rows in the camera's image.
fn bands(camera: &Camera) -> usize {
    (camera.height() as usize).div_ceil(BAND_ROWS)
}

/// One validated sphere's scan: inner-loop constants, the rows its ball can reach and
/// their spans.
#[derive(Debug, Clone, Copy)]
struct SpherePlan {
    k: Consts,
    rows: Option<(usize, usize)>,
    spans: RowSpans,
}

impl SpherePlan {
    /// A placeholder (no rows), overwritten before use.
    const EMPTY: SpherePlan = SpherePlan {
        k: Consts::EMPTY,
        rows: None,
        spans: RowSpans::EMPTY,
    };

    fn new(camera: &Camera, params: &RepulsionParams, s: &ControlSphere) -> SpherePlan {
        let p = s.center_in_camera_m;
        let p64 = p.map(f64::from);
        let reach = f64::from(s.radius_m) + f64::from(params.rho_m) + SPAN_PAD_M;
        SpherePlan {
            k: Consts::new(p, s.radius_m, params.rho_m, params.alpha),
            rows: row_range(camera, p64, reach),
            spans: RowSpans::new(camera, p64, reach),
        }
    }
}

/// What every band task reads: the camera, the spheres' plans and the region whose culling
/// keys are needed.
struct BandScan<'a> {
    camera: &'a Camera,
    plans: &'a [SpherePlan],
    rows: Range<usize>,
    segments: Range<usize>,
}

impl BandScan<'_> {
    /// Band `band`: `keys` and `depth` are its rows' culling keys and depths, `accs` its
    /// accumulator per sphere. Fills the keys of the rows in the region, then scans every
    /// sphere's rows of the band.
    fn band(&self, band: usize, keys: &mut [u32], depth: &[f32], accs: &mut [LaneAcc]) {
        let width = self.camera.width() as usize;
        let per_row = width.div_ceil(CULL_PX) + 1;
        let first = band * BAND_ROWS;
        let keyed = self.rows.start.max(first)..self.rows.end.min(first + BAND_ROWS);
        for v in keyed {
            let local = v - first;
            block_mins(
                &depth[local * width..(local + 1) * width],
                &mut keys[local * per_row..(local + 1) * per_row],
                self.segments.clone(),
            );
        }
        let rows_here = first..first + depth.len() / width;
        for (plan, acc) in self.plans.iter().zip(accs.iter_mut()) {
            *acc = LaneAcc::new();
            if let Some((v0, v1)) = plan.rows {
                let rows = v0.max(rows_here.start)..(v1 + 1).min(rows_here.end);
                if !rows.is_empty() {
                    *acc = self.scan_rows(plan, rows, first, (keys, depth));
                }
            }
        }
    }

    /// One sphere over image rows `rows` of the band starting at row `first` (`band`: its
    /// culling keys and depths).
    fn scan_rows(
        &self,
        plan: &SpherePlan,
        rows: Range<usize>,
        first: usize,
        band: (&[u32], &[f32]),
    ) -> LaneAcc {
        let (keys, depth) = band;
        let (ray_x, ray_y) = self.camera.ray_factors();
        let width = self.camera.width() as usize;
        let per_row = width.div_ceil(CULL_PX) + 1;
        let k = &plan.k;
        let mut acc = LaneAcc::new();
        let mut held = Held::new();
        // The rows' spans in one branch-free batch.
        let mut bounds = [(1.0, 0.0); BAND_ROWS];
        for (b, v) in bounds.iter_mut().zip(rows.clone()) {
            *b = plan.spans.bounds(v as f64);
        }
        for (v, (u0, u1)) in rows.zip(bounds) {
            let local = v - first;
            // Slot 0: the row's nearest depth; then its segments'.
            let cull = &keys[local * per_row..(local + 1) * per_row];
            if cull[0] > k.far_cull_key || u0 > u1 {
                continue; // the whole row lies behind the ball, or misses it
            }
            let (u0, u1) = (u0 as usize, u1 as usize);
            let row = RowView {
                depth: &depth[local * width..(local + 1) * width],
                xs: ray_x,
                yf: ray_y[v],
                first_idx: (v * width) as u32,
                segment_keys: &cull[1..],
            };
            scan_row(&mut acc, &mut held, &row, (u0 / LANES, u1 / LANES), k);
        }
        held.flush(&mut acc, k);
        acc
    }
}

/// Into `cull[1 + i]` the nearest valid depth key ([`depth_key`]) of the aligned segment i
/// of [`CULL_PX`] pixels of `row` (`u32::MAX` if none), for i in `segments`; into `cull[0]`
/// the least of those. Integer minima are associative, so the compiler vectorises each
/// segment's reduction.
fn block_mins(row: &[f32], cull: &mut [u32], segments: Range<usize>) {
    let Some((row_min, mins)) = cull.split_first_mut() else {
        return;
    };
    let mut least = u32::MAX;
    let chunks = mins.iter_mut().zip(row.chunks(CULL_PX));
    for (m, segment) in chunks.skip(segments.start).take(segments.len()) {
        *m = segment
            .iter()
            .fold(u32::MAX, |acc, &d| acc.min(depth_key(d)));
        least = least.min(*m);
    }
    *row_min = least;
}

/// An order-preserving integer key of a depth for culling: for positive finite depths
/// a < b ⇔ key(a) < key(b) (IEEE bit patterns of positive floats are ordered like integers);
/// 0, negative depths and NaN map above every finite positive depth, +∞ to the key of
/// `f32::MAX`. So "no valid depth ≤ far" ⇔ min key > key(far), for any far > 0.
#[inline(always)]
fn depth_key(d: f32) -> u32 {
    d.to_bits().wrapping_sub(1)
}

fn norm3(a: [f32; 3]) -> f32 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn scale3(a: [f32; 3], k: f32) -> [f32; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// Depth, metres, given to invalid pixels inside the kernel: farther than any valid depth
/// (u16 millimetres top out at 65.5 m) and than any sphere the kernel can see in range.
const FAR_M: f32 = 1.0e6;

/// min without NaN handling (compiles to one SIMD instruction).
#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// max without NaN handling (compiles to one SIMD instruction).
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// Rows (inclusive) whose rays can meet the ball of radius `reach` around `p` (camera frame,
/// metres): the exact projected extent, or every row if the ball reaches the near limit.
pub(crate) fn row_range(camera: &Camera, p: [f64; 3], reach: f64) -> Option<(usize, usize)> {
    let center = Point3::new(p[0], p[1], p[2]);
    let e = sphere_extent(camera, &center, reach, NEAR_LIMIT_M)?;
    let h = f64::from(camera.height()) - 1.0;
    let v0 = e.v_lo.ceil().max(0.0);
    let v1 = e.v_hi.floor().min(h);
    (v0 <= v1).then_some((v0 as usize, v1 as usize))
}

/// Columns (inclusive) of row `v` whose rays meet the ball of radius `reach` around `p`
/// (see [`RowSpans`]).
#[cfg(test)]
pub(crate) fn row_span(
    camera: &Camera,
    p: [f64; 3],
    reach: f64,
    v: usize,
) -> Option<(usize, usize)> {
    RowSpans::new(camera, p, reach).span(v)
}

/// The columns of each row whose rays meet the ball of radius `reach` around `p` (camera
/// frame, metres), with the per-ball terms computed once.
///
/// For the ray direction d = (x, y_v, 1) (y_v = (v − cy)/fy), the line distance from P is
/// at most R iff (‖P‖² − R²)(x² + y_v² + 1) − (P·d)² ≤ 0, a quadratic a·x² + 2b·x + c ≤ 0
/// with a = P_y² + P_z² − R² > 0 while the ball is in front of the near limit (then only
/// the forward half of the line can meet it). Whole rows when the ball reaches the near limit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowSpans {
    whole_rows: bool,
    p: [f64; 3],
    /// ‖P‖² − R², m²; a = P_y² + P_z² − R² and 1/a.
    p2_minus_r2: f64,
    a: f64,
    inv_a: f64,
    fx: f64,
    cx: f64,
    cy: f64,
    inv_fy: f64,
    width: usize,
}

impl RowSpans {
    /// A placeholder, overwritten before use.
    const EMPTY: RowSpans = RowSpans {
        whole_rows: false,
        p: [0.0, 0.0, 1.0],
        p2_minus_r2: 1.0,
        a: 1.0,
        inv_a: 1.0,
        fx: 1.0,
        cx: 0.0,
        cy: 0.0,
        inv_fy: 1.0,
        width: 0,
    };

    pub(crate) fn new(camera: &Camera, p: [f64; 3], reach: f64) -> RowSpans {
        let k = camera.intrinsics();
        let r2 = reach * reach;
        let a = p[1] * p[1] + p[2] * p[2] - r2;
        RowSpans {
            whole_rows: p[2] - reach <= NEAR_LIMIT_M,
            p,
            p2_minus_r2: p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - r2,
            a,
            inv_a: 1.0 / a,
            fx: k.fx,
            cx: k.cx,
            cy: k.cy,
            inv_fy: 1.0 / k.fy,
            width: k.width as usize,
        }
    }

    /// Columns (inclusive) of row `v`; `None` if the row misses the ball.
    #[cfg(test)]
    pub(crate) fn span(&self, v: usize) -> Option<(usize, usize)> {
        let (u0, u1) = self.bounds(v as f64);
        (u0 <= u1).then_some((u0 as usize, u1 as usize))
    }

    /// The columns of row `v` as whole numbers in floating point, `u0 > u1` if the row
    /// misses the ball. Branch-free, so a batch of rows vectorises.
    #[inline(always)]
    fn bounds(&self, v: f64) -> (f64, f64) {
        let p = &self.p;
        let w_max = self.width as f64 - 1.0;
        let y = (v - self.cy) * self.inv_fy;
        let kk = p[1] * y + p[2];
        let b = -p[0] * kk;
        let c = self.p2_minus_r2 * (y * y + 1.0) - kk * kk;
        let disc = b * b - self.a * c;
        let sq = (if disc > 0.0 { disc } else { 0.0 }).sqrt();
        let x_lo = (-b - sq) * self.inv_a;
        let x_hi = (-b + sq) * self.inv_a;
        // Half a pixel of slack on each side against rounding; extra pixels are harmless.
        let u0 = (self.fx * x_lo + self.cx - 0.5).ceil();
        let u1 = (self.fx * x_hi + self.cx + 0.5).floor();
        let (u0, u1) = (
            if u0 > 0.0 { u0 } else { 0.0 },
            if u1 < w_max { u1 } else { w_max },
        );
        match (self.whole_rows, disc >= 0.0) {
            (true, _) => (0.0, w_max),
            (false, true) => (u0, u1),
            (false, false) => (1.0, 0.0),
        }
    }
}

/// Per-sphere constants of the inner loop.
#[derive(Debug, Clone, Copy)]
struct Consts {
    px: f32,
    py: f32,
    pz: f32,
    reach2: f32,
    /// The exponent (2·dist/ρ − 1)·α of the weight, pre-multiplied by log2 e, as a function
    /// of ‖D‖ with dist = max(‖D‖ − r, 0): max(‖D‖·e_slope + e_at_centre, e_floor), where
    /// e_floor is its value at dist = 0, floored at −126 (the range of `exp2_approx`).
    e_slope: f32,
    e_at_centre: f32,
    e_floor: f32,
    /// Key ([`depth_key`]) of d_P + r + ρ: segments whose nearest depth exceeds it are skipped.
    far_cull_key: u32,
}

impl Consts {
    /// A placeholder, overwritten before use.
    const EMPTY: Consts = Consts {
        px: 0.0,
        py: 0.0,
        pz: 1.0,
        reach2: 0.0,
        e_slope: 0.0,
        e_at_centre: 0.0,
        e_floor: 0.0,
        far_cull_key: 0,
    };

    fn new(p: [f32; 3], r: f32, rho: f32, alpha: f32) -> Consts {
        let reach = r + rho;
        let e_slope = 2.0 * alpha / rho * std::f32::consts::LOG2_E;
        let e_offset = -alpha * std::f32::consts::LOG2_E;
        Consts {
            px: p[0],
            py: p[1],
            pz: p[2],
            reach2: reach * reach,
            e_slope,
            e_at_centre: e_offset - r * e_slope,
            e_floor: fmax(e_offset, -126.0),
            far_cull_key: depth_key(p[2] + reach),
        }
    }
}

/// Per-lane running state; reduced once per sphere.
#[derive(Debug, Clone, Copy)]
struct LaneAcc {
    min_d2: [f32; LANES],
    min_idx: [u32; LANES],
    sx: [f32; LANES],
    sy: [f32; LANES],
    sz: [f32; LANES],
    count: [u32; LANES],
}

impl LaneAcc {
    fn new() -> LaneAcc {
        LaneAcc {
            min_d2: [f32::INFINITY; LANES],
            min_idx: [u32::MAX; LANES],
            sx: [0.0; LANES],
            sy: [0.0; LANES],
            sz: [0.0; LANES],
            count: [0; LANES],
        }
    }

    /// Folds `other` in, lane by lane (minimum with the lower index on ties, sums).
    fn merge(&mut self, other: &LaneAcc) {
        for l in 0..LANES {
            let (d, i) = (other.min_d2[l], other.min_idx[l]);
            if d < self.min_d2[l] || (d == self.min_d2[l] && i < self.min_idx[l]) {
                self.min_d2[l] = d;
                self.min_idx[l] = i;
            }
            self.sx[l] += other.sx[l];
            self.sy[l] += other.sy[l];
            self.sz[l] += other.sz[l];
            self.count[l] += other.count[l];
        }
    }
}

/// 2^t for t ≥ −126 (the caller keeps it there), relative error < 5e-6; above 126 (also
/// +∞) it is clamped to 126. Branch-free and vectorisable.
#[inline(always)]
fn exp2_approx(t: f32) -> f32 {
    let t = if t < 126.0 { t } else { 126.0 };
    // Round to nearest with the 1.5·2²³ trick: the integer lands in the low mantissa bits,
    // so no (scalar, saturating) float-to-int cast is needed.
    const MAGIC: f32 = 12_582_912.0;
    let y = t + MAGIC;
    let n = y - MAGIC; // round(t), exactly
    let n_bits = y.to_bits().wrapping_sub(MAGIC.to_bits()); // round(t) as two's complement
                                                            // 2^f by a degree-4 polynomial fitted for least relative error on [−1/2, 1/2]: < 2.7e-6
                                                            // in f32 (only weights of the direction sum use it; the magnitude uses `f32::exp`).
    let f = t - n; // |f| ≤ 1/2
    let p = 0.999_999_3
        + f * (0.693_121_8 + f * (0.240_247_44 + f * (0.055_917_86 + f * 0.009_570_101)));
    p * f32::from_bits(n_bits.wrapping_add(127) << 23)
}

/// Blocks held back for the weight pass (a power of two): filled branch-free by the
/// distance pass, weighed `PENDING` at a time in one straight loop, so the long
/// sqrt–exp–division chains of successive blocks overlap instead of waiting on a
/// data-dependent branch per block.
const PENDING: usize = 16;

/// Lane blocks per culling segment.
const SEGMENT_BLOCKS: usize = CULL_PX / LANES;

/// A lane block with at least one pixel in range: D per lane and d² (∞ out of range).
#[derive(Debug, Clone, Copy)]
struct InRange {
    dx: [f32; LANES],
    dy: [f32; LANES],
    dz: [f32; LANES],
    d2m: [f32; LANES],
}

/// The blocks awaiting their weights, in scan order.
struct Held {
    blocks: [InRange; PENDING],
    len: usize,
}

impl Held {
    fn new() -> Held {
        let zero = [0.0; LANES];
        Held {
            blocks: [InRange {
                dx: zero,
                dy: zero,
                dz: zero,
                d2m: [f32::INFINITY; LANES],
            }; PENDING],
            len: 0,
        }
    }

    /// Writes `block` into the next slot and keeps it if `keep`; weighs the whole buffer
    /// into `acc` once it is full.
    #[inline(always)]
    fn push(&mut self, block: InRange, keep: bool, acc: &mut LaneAcc, k: &Consts) {
        self.blocks[self.len % PENDING] = block;
        self.len += usize::from(keep);
        if self.len == PENDING {
            weigh_blocks(acc, &self.blocks, k);
            self.len = 0;
        }
    }

    /// Weighs the blocks still held into `acc`.
    fn flush(&mut self, acc: &mut LaneAcc, k: &Consts) {
        weigh_blocks(acc, &self.blocks[..self.len.min(PENDING)], k);
        self.len = 0;
    }
}

/// One image row as the scan sees it: its depths and ray factors, the linear index of its
/// first pixel and the nearest-depth keys of its segments.
struct RowView<'a> {
    depth: &'a [f32],
    xs: &'a [f32],
    yf: f32,
    first_idx: u32,
    segment_keys: &'a [u32],
}

/// Scans lane blocks `blocks.0..=blocks.1` of `row` (the span's pixels lie in them; the
/// other pixels of those blocks are outside the span, hence out of range: harmless).
/// Segments lying wholly behind the ball are skipped with one comparison each. A block
/// running past the row's end is padded with invalid pixels (depth 0), never counted.
#[inline(always)]
fn scan_row(acc: &mut LaneAcc, held: &mut Held, row: &RowView, blocks: (usize, usize), k: &Consts) {
    let (mut b, last) = blocks;
    let n = row.depth.len().min(row.xs.len());
    while b <= last {
        let segment = b / SEGMENT_BLOCKS;
        let end = ((segment + 1) * SEGMENT_BLOCKS).min(last + 1);
        let nearest = row.segment_keys.get(segment).copied().unwrap_or(0);
        if nearest <= k.far_cull_key {
            let (start, stop) = ((b * LANES).min(n), (end * LANES).min(n));
            let (ds, xs) = (&row.depth[start..stop], &row.xs[start..stop]);
            let (mut ds, mut xs) = (ds.chunks_exact(LANES), xs.chunks_exact(LANES));
            let mut idx = row.first_idx.wrapping_add(start as u32);
            for (d, x) in (&mut ds).zip(&mut xs) {
                let (Ok(d), Ok(x)) = (d.try_into(), x.try_into()) else {
                    continue; // unreachable: exact chunks of LANES
                };
                scan_block(acc, held, (d, x, row.yf), idx, k);
                idx = idx.wrapping_add(LANES as u32);
            }
            let (d_tail, x_tail) = (ds.remainder(), xs.remainder());
            if !d_tail.is_empty() {
                let (d, x) = (padded(d_tail), padded(x_tail));
                scan_block(acc, held, (&d, &x, row.yf), idx, k);
            }
        }
        b = end;
    }
}

/// The distance pass over one lane block (depths, x ray factors, the row's y ray factor;
/// its first pixel at linear index `idx`): minimum, its index and the count, then the
/// block joins the held ones if any pixel is in range.
#[inline(always)]
fn scan_block(
    acc: &mut LaneAcc,
    held: &mut Held,
    pixels: (&[f32; LANES], &[f32; LANES], f32),
    idx: u32,
    k: &Consts,
) {
    let (d, x, yf) = pixels;
    let mut dx = [0.0f32; LANES];
    let mut dy = [0.0f32; LANES];
    let mut dz = [0.0f32; LANES];
    let mut d2m = [f32::INFINITY; LANES];
    let mut inside = [false; LANES];
    // Selects rather than branches, so this loop vectorises. Invalid pixels (0, negative,
    // NaN, ±inf) are moved to a finite far depth, where they are out of range for any
    // sphere the kernel accepts, so no separate validity mask is needed.
    for l in 0..LANES {
        let d = fmin(if d[l] > 0.0 { d[l] } else { FAR_M }, FAR_M);
        let de = fmax(d, k.pz); // the occlusion rule
        dx[l] = x[l] * de - k.px;
        dy[l] = yf * de - k.py;
        dz[l] = de - k.pz;
        let d2 = dx[l] * dx[l] + dy[l] * dy[l] + dz[l] * dz[l];
        inside[l] = d2 < k.reach2;
        d2m[l] = if inside[l] { d2 } else { f32::INFINITY };
    }
    for (l, &d2) in d2m.iter().enumerate() {
        acc.count[l] = acc.count[l].wrapping_add(u32::from(inside[l]));
        let better = d2 < acc.min_d2[l];
        acc.min_d2[l] = fmin(d2, acc.min_d2[l]);
        acc.min_idx[l] = if better {
            idx.wrapping_add(l as u32)
        } else {
            acc.min_idx[l]
        };
    }
    // An OR over the lanes' flags: one mask test, no shuffles.
    let keep = inside.iter().fold(false, |any, &i| any | i);
    held.push(InRange { dx, dy, dz, d2m }, keep, acc, k);
}

/// Up to `LANES` values padded with zeros to `LANES`.
fn padded(values: &[f32]) -> [f32; LANES] {
    let mut out = [0.0; LANES];
    let n = values.len().min(LANES);
    out[..n].copy_from_slice(&values[..n]);
    out
}

/// The weight pass: adds each in-range pixel's unit direction −D/‖D‖ weighted by
/// v(dist)/v_max = 1/(1 + e^…), with one division and no selects: out-of-range lanes carry
/// d² = ∞, so n = ∞ and their weight is 1/∞ = 0 (D is finite); D = 0 gives n = 1e-20 and
/// contributes 0.
#[inline(always)]
fn weigh_blocks(acc: &mut LaneAcc, blocks: &[InRange], k: &Consts) {
    for b in blocks {
        for l in 0..LANES {
            let n = fmax(b.d2m[l].sqrt(), 1e-20);
            let e = fmax(n * k.e_slope + k.e_at_centre, k.e_floor);
            let wn = 1.0 / ((1.0 + exp2_approx(e)) * n);
            acc.sx[l] -= wn * b.dx[l];
            acc.sy[l] -= wn * b.dy[l];
            acc.sz[l] -= wn * b.dz[l];
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::camera::CameraIntrinsics;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// The rows and per-row spans the kernel scans hold every pixel whose ray passes
        /// within r + ρ of the centre (brute force over the whole image).
        #[test]
        fn scanned_spans_cover_every_pixel_within_rho(
            u in -80.0..720.0f64, v in -80.0..560.0f64, z in 0.2..4.0f64, reach in 0.05..0.8f64,
        ) {
            let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
            let c = cam.back_project(u, v, z);
            let p = [c.x, c.y, c.z];
            let rows = row_range(&cam, p, reach);
            let k = *cam.intrinsics();
            for pv in 0..480usize {
                let span = rows
                    .filter(|&(v0, v1)| (v0..=v1).contains(&pv))
                    .and_then(|_| row_span(&cam, p, reach, pv));
                for pu in 0..640usize {
                    let d = nalgebra::Vector3::new(
                        (pu as f64 - k.cx) / k.fx, (pv as f64 - k.cy) / k.fy, 1.0);
                    let t = (c.coords.dot(&d) / d.norm_squared()).max(0.0);
                    if (c.coords - d * t).norm() < reach {
                        let (u0, u1) = span.expect("row not scanned");
                        prop_assert!((u0..=u1).contains(&pu), "({pu}, {pv}) outside {u0}..={u1}");
                    }
                }
            }
        }
    }

    #[test]
    fn exp2_approx_is_accurate() {
        for i in -2000..=2000 {
            let t = i as f32 * 0.01;
            let want = f64::from(t).exp2();
            let got = f64::from(exp2_approx(t));
            assert!(((got - want) / want).abs() < 5e-6, "2^{t}: {got} vs {want}");
        }
        assert!(exp2_approx(-126.0) > 0.0);
        assert!(exp2_approx(1e9).is_finite() && exp2_approx(f32::INFINITY).is_finite());
    }
}
