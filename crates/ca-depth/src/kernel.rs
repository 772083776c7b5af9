//! The depth-space distance kernel and repulsive vectors (SPEC §3, paper §III).
//!
//! For a control sphere (centre P, radius r) and an obstacle pixel O = (u, v, d_O):
//! d_eff = max(d_O, d_P); O′ = back-project(u, v, d_eff); D = O′ − P; dist = ‖D‖ − r.
//! Only pixels with dist < ρ count. The kernel scans, row by row, the exact span of pixels
//! whose viewing ray meets the ball of radius r + ρ around P (see [`spans`]); a pixel
//! outside it has every point of its ray farther than r + ρ from P, so it cannot be in
//! range whatever its depth.
//!
//! Inner loop ([`lanes`]): contiguous `f32` rows processed in lanes of [`LANES`] pixels with selects
//! instead of branches, so the compiler emits SIMD code. Two passes per sphere: the distance
//! pass (d², minimum, count) runs over every block of the span; the blocks holding a pixel in
//! range are set aside without a branch and weighed (square root, exponential, division)
//! a few at a time in a straight loop. Before the spheres' passes over a row, the row's
//! nearest depth per aligned segment of [`CULL_PX`] pixels is stored; a sphere skips, without
//! reading them, the segments lying wholly behind its ball (nearest depth > d_P + r + ρ),
//! typically the walls and floor.
//!
//! Parallel tasks are bands of [`BAND_ROWS`] image rows: a task finds its rows' segment
//! depths, then runs every sphere over them while they are in the core's cache. Each sphere
//! sums its bands in band order, so the result does not depend on the thread count.

use std::ops::Range;

use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::DepthError;
use crate::frame::DepthFrame;
use crate::geometry::Extent;

mod candidates;
mod clearing;
mod front;
mod lanes;
mod multi;
mod spans;

pub use candidates::{CandidateSet, Coverage, MultiCandidateSet};
pub use clearing::{CameraRig, ClearingContext, ClearingFrame};
pub use multi::{CameraInput, MultiCameraKernel, MultiPointDistance, WorldSphere, MAX_CAMERAS};

use lanes::{
    blind_in_span, blind_masks, block_mins, fmax, scan_row, BlindSegment, Consts, Held, LaneAcc,
    RowView, CULL_PX, FAR_M, LANES,
};
use spans::{ball_extent, extent_rows, RowSpans};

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
    /// Pixels of the sphere's window: those whose rays pass within r + ρ of the centre
    /// (with half a pixel of slack at each end of a row), clipped to the image.
    pub window_pixels: u32,
    /// Pixels of the window without a depth reading (0, negative or NaN: too near or too far
    /// for the sensor, or dropped), which can hide an obstacle. A pixel a filter removed
    /// ([`crate::REMOVED_M`], +∞) is not counted.
    pub blind_pixels: u32,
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
    /// Per row: the key ([`lanes::depth_key`]) of the row's smallest valid depth, then that of each
    /// aligned segment of `CULL_PX` pixels (`u32::MAX` if none). Rebuilt from each frame;
    /// lets a sphere skip segments lying wholly behind its ball (d > d_P + r + ρ ⇒ out of
    /// range) without reading their pixels.
    block_key: Vec<u32>,
    /// Per row: the blind pixels of each culling segment ([`BlindSegment`]); rebuilt from
    /// each frame over the same region as `block_key`.
    block_blind: Vec<BlindSegment>,
    /// Per sphere of the current call: its constants, rows and spans.
    plans: Vec<SpherePlan>,
    /// Accumulators of the parallel tasks: per band of [`BAND_ROWS`] image rows, one per
    /// sphere (`max_points` apart).
    band_acc: Vec<LaneAcc>,
    /// Count only the pixels behind each sphere (d_O ≥ d_P; see [`MultiCameraKernel`]);
    /// `false` outside [`DistanceKernel::compute_behind_with_sums`].
    behind_only: bool,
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
            block_blind: vec![
                BlindSegment::default();
                (camera.width() as usize).div_ceil(CULL_PX) * camera.height() as usize
            ],
            plans: vec![SpherePlan::EMPTY; max_points],
            band_acc: vec![LaneAcc::new(); max_points * bands(camera)],
            behind_only: false,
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
        self.compute_with_sums(frame, spheres, out, &mut [])
    }

    /// [`DistanceKernel::compute`], also writing into `sums[i]` (when `sums` is that long)
    /// sphere i's unnormalised direction sum Σ v(dist)/v_max·(−D/‖D‖), camera frame, which
    /// several cameras add up (see [`MultiCameraKernel`]).
    pub(crate) fn compute_with_sums(
        &mut self,
        frame: &DepthFrame,
        spheres: &[ControlSphere],
        out: &mut [PointDistance],
        sums: &mut [[f32; 3]],
    ) -> Result<(), DepthError> {
        self.check_query(frame, spheres, self.max_points, out.len())?;
        let w = self.camera.width();
        let depth = frame.depth_m();
        let n = spheres.len();
        for (plan, s) in self.plans.iter_mut().zip(spheres) {
            *plan = SpherePlan::new(&self.camera, &self.params, s);
            if self.behind_only {
                // The largest f32 below d_P > 0: d > it ⇔ d ≥ d_P.
                plan.k.depth_floor = f32::from_bits(s.center_in_camera_m[2].to_bits() - 1);
            }
        }
        let (rows, segments) = self.read_region(&self.plans[..n]);
        let (w, mp) = (w as usize, self.max_points);
        let per_row = w.div_ceil(CULL_PX) + 1;
        let segments_per_row = w.div_ceil(CULL_PX);
        let scan = BandScan {
            camera: &self.camera,
            plans: &self.plans[..n],
            rows,
            segments,
        };
        // One task per band of rows (see the module doc); the bands are merged in band order.
        self.block_key
            .par_chunks_mut(BAND_ROWS * per_row)
            .zip(
                self.block_blind
                    .par_chunks_mut(BAND_ROWS * segments_per_row),
            )
            .zip(depth.par_chunks(BAND_ROWS * w))
            .zip(self.band_acc.par_chunks_mut(mp))
            .with_max_len(1)
            .enumerate()
            .for_each(|(band, (((keys, blind), depth), accs))| {
                scan.band(band, (keys, blind), depth, accs);
            });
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
            *o = self.finish(|idx| depth[idx], &spheres[i], &acc);
            if let Some(sum) = sums.get_mut(i) {
                *sum = acc.direction_sum();
            }
        }
        Ok(())
    }

    /// The checks of [`DistanceKernel::compute`] on a query (see its errors), for up to
    /// `max_points` spheres and `out_len` outputs; shared with the candidate extraction.
    fn check_query(
        &self,
        frame: &DepthFrame,
        spheres: &[ControlSphere],
        max_points: usize,
        out_len: usize,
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
        if spheres.len() > max_points || spheres.len() > out_len {
            return Err(DepthError::PointCount {
                count: spheres.len(),
                max: max_points,
                out_len,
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
        Ok(())
    }

    /// [`DistanceKernel::compute_with_sums`] over the pixels behind each sphere only
    /// (d_O ≥ d_P, whose contribution is their measured point whatever other cameras see);
    /// the window and blind counts are the whole window's.
    pub(crate) fn compute_behind_with_sums(
        &mut self,
        frame: &DepthFrame,
        spheres: &[ControlSphere],
        out: &mut [PointDistance],
        sums: &mut [[f32; 3]],
    ) -> Result<(), DepthError> {
        self.behind_only = true;
        let result = self.compute_with_sums(frame, spheres, out, sums);
        self.behind_only = false;
        result
    }

    /// The culling keys of the last call (see `block_key`): row v's at
    /// `v · (width.div_ceil(CULL_PX) + 1)`, the least first, then its segments'. Valid for
    /// the rows and segments any of that call's spheres' windows reads.
    pub(crate) fn culling_keys(&self) -> &[u32] {
        &self.block_key
    }

    /// The rows and culling segments any sphere's scan can read: the union of the balls'
    /// projected extents (radius r + ρ plus the span pad, one pixel of slack), clipped to
    /// the image. The culling keys elsewhere are left stale: no scan reads them.
    fn read_region(&self, plans: &[SpherePlan]) -> (Range<usize>, Range<usize>) {
        let union = plans
            .iter()
            .filter_map(|p| p.extent)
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

    /// Reduces the lane accumulators to the result; `depth_at(i)`: the depth of pixel i.
    fn finish(
        &self,
        depth_at: impl Fn(usize) -> f32,
        s: &ControlSphere,
        acc: &LaneAcc,
    ) -> PointDistance {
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
            return PointDistance {
                window_pixels: acc.window,
                blind_pixels: acc.blind,
                ..PointDistance::default()
            };
        }
        let idx = best.1 as usize;
        let (u, v) = (idx % width, idx / width);
        let p = s.center_in_camera_m;
        let de = fmax(depth_at(idx), p[2]);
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
            window_pixels: acc.window,
            blind_pixels: acc.blind,
        }
    }
}

/// Image rows per parallel task.
const BAND_ROWS: usize = 16;

/// Bands of [`BAND_ROWS`] rows in the camera's image.
fn bands(camera: &Camera) -> usize {
    (camera.height() as usize).div_ceil(BAND_ROWS)
}

/// One validated sphere's scan: inner-loop constants, its ball's projected extent (radius
/// r + ρ plus the span pad), the rows within it and their spans.
#[derive(Debug, Clone, Copy)]
struct SpherePlan {
    k: Consts,
    extent: Option<Extent>,
    rows: Option<(usize, usize)>,
    spans: RowSpans,
}

impl SpherePlan {
    /// A placeholder (no rows), overwritten before use.
    const EMPTY: SpherePlan = SpherePlan {
        k: Consts::EMPTY,
        extent: None,
        rows: None,
        spans: RowSpans::EMPTY,
    };

    fn new(camera: &Camera, params: &RepulsionParams, s: &ControlSphere) -> SpherePlan {
        let p = s.center_in_camera_m;
        let p64 = p.map(f64::from);
        let reach = f64::from(s.radius_m) + f64::from(params.rho_m) + SPAN_PAD_M;
        let extent = ball_extent(camera, p64, reach);
        SpherePlan {
            k: Consts::new(p, s.radius_m, params.rho_m, params.alpha),
            extent,
            rows: extent.and_then(|e| extent_rows(camera, &e)),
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
    /// Band `band`: `keys` and `depth` are its rows' culling keys (and blind segments) and
    /// depths, `accs` its accumulator per sphere. Fills the keys of the rows in the region,
    /// then scans every sphere's rows of the band.
    fn band(
        &self,
        band: usize,
        (keys, blind): (&mut [u32], &mut [BlindSegment]),
        depth: &[f32],
        accs: &mut [LaneAcc],
    ) {
        let width = self.camera.width() as usize;
        let per_row = width.div_ceil(CULL_PX) + 1;
        let segments_per_row = per_row - 1;
        let first = band * BAND_ROWS;
        let keyed = self.rows.start.max(first)..self.rows.end.min(first + BAND_ROWS);
        for v in keyed {
            let local = v - first;
            let row = &depth[local * width..(local + 1) * width];
            block_mins(
                row,
                &mut keys[local * per_row..(local + 1) * per_row],
                self.segments.clone(),
            );
            blind_masks(
                row,
                &mut blind[local * segments_per_row..(local + 1) * segments_per_row],
                self.segments.clone(),
            );
        }
        let rows_here = first..first + depth.len() / width;
        for (plan, acc) in self.plans.iter().zip(accs.iter_mut()) {
            *acc = LaneAcc::new();
            if let Some((v0, v1)) = plan.rows {
                let rows = v0.max(rows_here.start)..(v1 + 1).min(rows_here.end);
                if !rows.is_empty() {
                    *acc = self.scan_rows(plan, rows, first, (keys, blind, depth));
                }
            }
        }
    }

    /// One sphere over image rows `rows` of the band starting at row `first` (`band`: its
    /// culling keys, blind segments and depths).
    fn scan_rows(
        &self,
        plan: &SpherePlan,
        rows: Range<usize>,
        first: usize,
        band: (&[u32], &[BlindSegment], &[f32]),
    ) -> LaneAcc {
        let (keys, blind, depth) = band;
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
            if u0 > u1 {
                continue; // the row misses the ball
            }
            let (u0, u1) = (u0 as usize, u1 as usize);
            let segments = per_row - 1;
            acc.window = acc.window.wrapping_add((u1 - u0 + 1) as u32);
            acc.blind = acc.blind.wrapping_add(blind_in_span(
                &blind[local * segments..(local + 1) * segments],
                u0,
                u1,
            ));
            // Slot 0: the row's nearest depth; then its segments'.
            let cull = &keys[local * per_row..(local + 1) * per_row];
            if cull[0] > k.far_cull_key {
                continue; // the whole row lies behind the ball
            }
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

fn norm3(a: [f32; 3]) -> f32 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn scale3(a: [f32; 3], k: f32) -> [f32; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::camera::CameraIntrinsics;
    use crate::REMOVED_M;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The window and blind counts equal a direct count over the exact spans the scan reads
    /// (`spans::row_range`, `spans::row_span`), on frames with runs of invalid (0, NaN),
    /// removed (+∞) and valid pixels: whole culled segments, partial ones, both image edges,
    /// an image width that is no multiple of the segments.
    #[test]
    fn window_and_blind_counts_match_a_direct_count_over_the_spans() {
        let cam = Camera::new(CameraIntrinsics {
            width: 101,
            height: 77,
            fx: 92.0,
            fy: 91.0,
            cx: 50.3,
            cy: 38.6,
        })
        .unwrap();
        let params = RepulsionParams::default();
        let mut rng = ChaCha8Rng::seed_from_u64(20);
        for _ in 0..40 {
            let mut depth = vec![0.0f32; 101 * 77];
            let mut i = 0;
            while i < depth.len() {
                let run = rng.gen_range(1..80).min(depth.len() - i);
                let value =
                    [0.0, f32::NAN, REMOVED_M, rng.gen_range(0.5..4.0)][rng.gen_range(0..4)];
                depth[i..i + run].fill(value);
                i += run;
            }
            let mut frame = DepthFrame::new(101, 77);
            frame.depth_m_mut().copy_from_slice(&depth);
            let spheres: Vec<ControlSphere> = (0..4)
                .map(|_| {
                    let p = cam.back_project(
                        rng.gen_range(-10.0..111.0),
                        rng.gen_range(-10.0..87.0),
                        rng.gen_range(0.3..3.0),
                    );
                    ControlSphere {
                        center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                        radius_m: rng.gen_range(0.0..0.15),
                    }
                })
                .collect();
            let mut kernel = DistanceKernel::new(&cam, params, 4).unwrap();
            let mut out = [PointDistance::default(); 4];
            kernel.compute(&frame, &spheres, &mut out).unwrap();
            for (s, got) in spheres.iter().zip(&out) {
                let p = s.center_in_camera_m.map(f64::from);
                let reach = f64::from(s.radius_m) + f64::from(params.rho_m) + SPAN_PAD_M;
                let (mut window, mut blind) = (0, 0);
                if let Some((v0, v1)) = spans::row_range(&cam, p, reach) {
                    for v in v0..=v1 {
                        if let Some((u0, u1)) = spans::row_span(&cam, p, reach, v) {
                            let row = &depth[v * 101..(v + 1) * 101];
                            window += u1 - u0 + 1;
                            blind += row[u0..=u1].iter().filter(|d| !(**d > 0.0)).count();
                        }
                    }
                }
                assert_eq!(got.window_pixels as usize, window, "{s:?}");
                assert_eq!(got.blind_pixels as usize, blind, "{s:?}");
            }
        }
    }
}
