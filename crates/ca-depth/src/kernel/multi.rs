//! The distance kernel over several cameras with the clearing rule and its amendment for
//! assumed points inside the control point's inflated sphere ([`super::clearing`]).
//!
//! Per camera k: when no other camera's frame can clear anything (one camera, or all the
//! others stale) the single-camera [`DistanceKernel`] runs unchanged (its result is exactly
//! the rule's). Otherwise the vectorised kernel runs over the pixels behind each control
//! point (their contribution is O whatever the others see), then the front pass over the
//! valid pixels in front of it: rows and segments with nothing in front are skipped by the
//! behind pass's culling keys, the clearing tests of a segment's candidates run lane-wise
//! ([`ClearingContext::clear_lanes`]) and their contributions are summed lane-wise
//! ([`super::front`]), one task per band of rows, merged in band order (the result does not
//! depend on the thread count). When some sphere is at or behind camera k's plane a scalar
//! scan of the whole window applies the rule instead, one task per sphere. The cameras'
//! partial results are then joined in world frame: minimum distance over all (ties to the
//! lower camera), direction from the sum of all, magnitude v(min).

use nalgebra::{Point3, Vector3};
use rayon::prelude::*;

use std::ops::Range;

use super::clearing::{CameraRig, ClearingContext, ClearingFrame};
use super::front::{add_segment, FrontLanes, FrontPart, FrontPlan, CHUNK, FRONT_BAND_ROWS};
use super::lanes::{depth_key, CULL_PX, FAR_M};
use super::spans::{ball_extent, extent_rows, RowSpans};
use super::{
    norm3, repulsive_magnitude, ControlSphere, DistanceKernel, PointDistance, RepulsionParams,
    SPAN_PAD_M,
};
use crate::error::DepthError;
use crate::frame::DepthFrame;

/// Largest number of cameras of a [`MultiCameraKernel`].
pub const MAX_CAMERAS: usize = 8;

/// A control sphere in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WorldSphere {
    /// Centre P, metres, world frame.
    pub center_in_world_m: [f64; 3],
    /// Radius r, metres.
    pub radius_m: f64,
}

/// One camera's latest frame handed to [`MultiCameraKernel::compute`].
#[derive(Debug, Clone, Copy)]
pub struct CameraInput<'a> {
    /// The self-filtered frame, the camera's size.
    pub frame: &'a DepthFrame,
    /// Whether it is young enough to clear other cameras' assumed points.
    pub clears: bool,
}

/// Result for one control sphere over all cameras, world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MultiPointDistance {
    /// Minimum surface distance over every camera's in-range contributions, metres; `None`
    /// when no camera has a contribution within ρ.
    pub min_distance_m: Option<f32>,
    /// The closest contribution (O or O′), metres, world frame; zero when none.
    pub closest_point_in_world_m: [f64; 3],
    /// The camera whose pixel gave the minimum.
    pub closest_camera: usize,
    /// Repulsive velocity, m/s, world frame: direction of the sum over all cameras,
    /// magnitude v(min); zero when none.
    pub repulsive_in_world_m_s: [f64; 3],
    /// In-range contributions over all cameras.
    pub pixels_in_range: u32,
    /// Window pixels over all cameras (see [`PointDistance::window_pixels`]).
    pub window_pixels: u32,
    /// Blind window pixels over all cameras (see [`PointDistance::blind_pixels`]).
    pub blind_pixels: u32,
}

/// One camera's result for one sphere and its unnormalised direction sum (camera frame).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Partial {
    pub(super) d: PointDistance,
    pub(super) sum: [f32; 3],
}

/// The multi-camera kernel: a rig, the parameters, one single-camera kernel per camera and
/// the scratch of its calls; [`MultiCameraKernel::compute`] is allocation-free.
#[derive(Debug, Clone)]
pub struct MultiCameraKernel {
    rig: CameraRig,
    params: RepulsionParams,
    free_space_margin_m: f64,
    self_filter_margin_m: f64,
    max_points: usize,
    kernels: Vec<DistanceKernel>,
    /// Per camera (`max_points` apart): the spheres in its frame and its partial results.
    spheres: Vec<ControlSphere>,
    partial: Vec<Partial>,
    fast_out: Vec<PointDistance>,
    fast_sums: Vec<[f32; 3]>,
    /// The front pass's sphere plans and its results per band of rows and sphere
    /// (`max_points` apart), for the tallest camera.
    front_plans: Vec<FrontPlan>,
    front_parts: Vec<FrontPart>,
}

impl MultiCameraKernel {
    /// A kernel for the cameras of `rig` (1 to [`MAX_CAMERAS`]) and up to `max_points`
    /// spheres per call; `free_space_margin_m` and `self_filter_margin_m` (the self-filter's
    /// inflation of the robot, which the clearing rule's amendment reads) ≥ 0 (finite).
    pub fn new(
        rig: CameraRig,
        params: RepulsionParams,
        free_space_margin_m: f64,
        self_filter_margin_m: f64,
        max_points: usize,
    ) -> Result<MultiCameraKernel, DepthError> {
        let n = rig.len();
        check_rig(n, free_space_margin_m, self_filter_margin_m)?;
        let kernels = (0..n)
            .map(|k| DistanceKernel::new(rig.camera(k), params, max_points))
            .collect::<Result<Vec<_>, _>>()?;
        let bands = (0..n)
            .map(|k| (rig.camera(k).height() as usize).div_ceil(FRONT_BAND_ROWS))
            .max()
            .unwrap_or(0);
        Ok(MultiCameraKernel {
            rig,
            params,
            free_space_margin_m,
            self_filter_margin_m,
            max_points,
            kernels,
            spheres: vec![ControlSphere::default(); n * max_points],
            partial: vec![Partial::default(); n * max_points],
            fast_out: vec![PointDistance::default(); max_points],
            fast_sums: vec![[0.0; 3]; max_points],
            front_plans: vec![FrontPlan::EMPTY; max_points],
            front_parts: vec![FrontPart::default(); bands * max_points],
        })
    }

    /// The rig.
    pub fn rig(&self) -> &CameraRig {
        &self.rig
    }

    /// Computes `out[i]` for every `spheres[i]` from `frames` (one per camera, rig order).
    ///
    /// Errors (nothing is written): not one frame per camera, a frame of the wrong size, more
    /// spheres than `max_points` or `out` holds, a non-finite sphere or negative radius. A
    /// sphere at or behind a camera's plane gets nothing from that camera. No allocation.
    pub fn compute(
        &mut self,
        frames: &[CameraInput<'_>],
        spheres: &[WorldSphere],
        out: &mut [MultiPointDistance],
    ) -> Result<(), DepthError> {
        self.check(frames, spheres, out)?;
        for k in 0..self.rig.len() {
            self.update_camera(k, frames, spheres)?;
        }
        for (i, o) in out.iter_mut().enumerate().take(spheres.len()) {
            *o = self.join(i, &spheres[i]);
        }
        Ok(())
    }

    /// Recomputes only camera `k`'s contributions (from `frames[k]`, cleared by the other
    /// frames) and joins them with the other cameras' contributions as last computed (zero
    /// before their first): a caller whose cameras deliver frames at different times calls
    /// this once per frame. Errors as [`MultiCameraKernel::compute`], or `k` out of range.
    pub fn compute_camera(
        &mut self,
        k: usize,
        frames: &[CameraInput<'_>],
        spheres: &[WorldSphere],
        out: &mut [MultiPointDistance],
    ) -> Result<(), DepthError> {
        self.check(frames, spheres, out)?;
        if k >= self.rig.len() {
            return Err(DepthError::InvalidParameter {
                name: "camera",
                value: k as f64,
            });
        }
        self.update_camera(k, frames, spheres)?;
        for (i, o) in out.iter_mut().enumerate().take(spheres.len()) {
            *o = self.join(i, &spheres[i]);
        }
        Ok(())
    }

    /// Camera `k`'s partial results for `spheres` (checked).
    fn update_camera(
        &mut self,
        k: usize,
        frames: &[CameraInput<'_>],
        spheres: &[WorldSphere],
    ) -> Result<(), DepthError> {
        let (n, mp) = (self.rig.len(), self.max_points);
        let mut views = [ClearingFrame {
            depth_m: &[],
            clears: false,
        }; MAX_CAMERAS];
        for (view, f) in views.iter_mut().zip(frames) {
            *view = ClearingFrame {
                depth_m: f.frame.depth_m(),
                clears: f.clears,
            };
        }
        let ctx = ClearingContext {
            rig: &self.rig,
            frames: &views[..n],
            free_space_margin_m: self.free_space_margin_m,
            self_filter_margin_m: self.self_filter_margin_m,
        };
        let camera_from_world = self.rig.world_from_camera(k).inverse();
        let mut all_visible = true;
        for (s, w) in self.spheres[k * mp..].iter_mut().zip(spheres) {
            let p = camera_from_world * Point3::from(w.center_in_world_m);
            *s = ControlSphere {
                center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                radius_m: w.radius_m as f32,
            };
            all_visible &= sphere_in_reach(s, self.params.rho_m);
        }
        let clears_here = (0..n).any(|j| j != k && frames[j].clears);
        let spheres_k = &self.spheres[k * mp..k * mp + spheres.len()];
        let partial = &mut self.partial[k * mp..k * mp + spheres.len()];
        if !clears_here && all_visible {
            let m = spheres.len();
            self.kernels[k].compute_with_sums(
                frames[k].frame,
                spheres_k,
                &mut self.fast_out[..m],
                &mut self.fast_sums[..m],
            )?;
            for ((p, d), sum) in partial.iter_mut().zip(&self.fast_out).zip(&self.fast_sums) {
                *p = Partial { d: *d, sum: *sum };
            }
        } else if all_visible {
            // Behind P the rule is the single-camera one: the vectorised kernel over those
            // pixels; then the pixels in front of P, the only ones a clearing can change.
            let m = spheres.len();
            self.kernels[k].compute_behind_with_sums(
                frames[k].frame,
                spheres_k,
                &mut self.fast_out[..m],
                &mut self.fast_sums[..m],
            )?;
            for ((p, d), sum) in partial.iter_mut().zip(&self.fast_out).zip(&self.fast_sums) {
                *p = Partial { d: *d, sum: *sum };
            }
            let keys = self.kernels[k].culling_keys();
            let camera = self.rig.camera(k);
            for (plan, s) in self.front_plans.iter_mut().zip(spheres_k) {
                *plan = FrontPlan::new(camera, &self.params, s);
            }
            let plans = &self.front_plans[..m];
            // One task per band of rows, every sphere over it (as the behind pass), so the
            // work spreads over the pool however it is shared among the spheres.
            let bands = (camera.height() as usize).div_ceil(FRONT_BAND_ROWS);
            self.front_parts[..bands * mp]
                .par_chunks_mut(mp)
                .enumerate()
                .with_max_len(1)
                .for_each(|(band, parts)| {
                    let here = band * FRONT_BAND_ROWS..(band + 1) * FRONT_BAND_ROWS;
                    for (part, plan) in parts.iter_mut().zip(plans) {
                        let rows = plan
                            .rows
                            .map_or(0..0, |(v0, v1)| v0.max(here.start)..(v1 + 1).min(here.end));
                        *part = if rows.is_empty() {
                            FrontPart::default()
                        } else {
                            scan_front(&ctx, k, plan, rows, keys)
                        };
                    }
                });
            // Bands merged in band order: the result does not depend on the thread count.
            for (i, (p, s)) in partial.iter_mut().zip(spheres_k).enumerate() {
                let mut front = FrontPart::default();
                for band in 0..bands {
                    front.merge(&self.front_parts[band * mp + i]);
                }
                add_front(p, &front, s);
            }
        } else {
            let params = self.params;
            partial
                .par_iter_mut()
                .zip(spheres_k)
                .with_max_len(1)
                .for_each(|(p, s)| *p = scan_clearing(&ctx, k, s, &params));
        }
        Ok(())
    }

    fn check(
        &self,
        frames: &[CameraInput<'_>],
        spheres: &[WorldSphere],
        out: &[MultiPointDistance],
    ) -> Result<(), DepthError> {
        if frames.len() != self.rig.len() {
            return Err(DepthError::InvalidParameter {
                name: "frames",
                value: frames.len() as f64,
            });
        }
        for (k, f) in frames.iter().enumerate() {
            let cam = self.rig.camera(k);
            if f.frame.width() != cam.width() || f.frame.height() != cam.height() {
                return Err(DepthError::FrameSize {
                    frame_width: f.frame.width(),
                    frame_height: f.frame.height(),
                    camera_width: cam.width(),
                    camera_height: cam.height(),
                });
            }
        }
        if spheres.len() > self.max_points || spheres.len() > out.len() {
            return Err(DepthError::PointCount {
                count: spheres.len(),
                max: self.max_points,
                out_len: out.len(),
            });
        }
        for (index, s) in spheres.iter().enumerate() {
            let c = s.center_in_world_m;
            let far = c.iter().any(|x| x.abs() >= 0.25 * f64::from(FAR_M));
            if !(c.iter().all(|x| x.is_finite()) && s.radius_m.is_finite() && s.radius_m >= 0.0)
                || far
                || s.radius_m >= 0.25 * f64::from(FAR_M)
            {
                return Err(DepthError::InvalidPoint {
                    index,
                    radius_m: s.radius_m as f32,
                });
            }
        }
        Ok(())
    }

    /// Sphere i's result over all cameras.
    fn join(&self, i: usize, s: &WorldSphere) -> MultiPointDistance {
        let mp = self.max_points;
        join_parts(&self.rig, &self.params, |k| self.partial[k * mp + i], s)
    }
}

/// The result over all cameras of a sphere `s` whose camera k's partial result is
/// `part(k)`: minimum distance (ties to the lower camera), direction from the sum of all,
/// magnitude v(min). Shared with the per-cycle evaluation of several cameras.
pub(super) fn join_parts(
    rig: &CameraRig,
    params: &RepulsionParams,
    part: impl Fn(usize) -> Partial,
    s: &WorldSphere,
) -> MultiPointDistance {
    let mut out = MultiPointDistance::default();
    let mut best: Option<(f32, usize)> = None;
    let mut sum = Vector3::zeros();
    for k in 0..rig.len() {
        let p = part(k);
        out.pixels_in_range += p.d.pixels_in_range;
        out.window_pixels += p.d.window_pixels;
        out.blind_pixels += p.d.blind_pixels;
        let r = rig.world_from_camera(k).rotation;
        sum += r * Vector3::from(p.sum.map(f64::from));
        if let Some(d) = p.d.min_distance_m {
            if best.is_none_or(|(b, _)| d < b) {
                best = Some((d, k));
            }
        }
    }
    let Some((dist, k)) = best else {
        return out;
    };
    let closest = part(k).d.closest_point_in_camera_m;
    let closest = rig.world_from_camera(k) * Point3::from(closest.map(f64::from));
    let centre = Point3::from(s.center_in_world_m);
    let norm = sum.norm();
    let dir = if norm > 1e-6 {
        sum / norm
    } else if (closest - centre).norm() > 0.0 {
        (centre - closest).normalize()
    } else {
        // The obstacle point is the centre itself: push towards the closest camera.
        let eye = Point3::from(rig.world_from_camera(k).translation.vector);
        (eye - centre).try_normalize(0.0).unwrap_or_else(Vector3::z)
    };
    let mag = f64::from(repulsive_magnitude(dist, params));
    out.min_distance_m = Some(dist);
    out.closest_point_in_world_m = closest.coords.into();
    out.closest_camera = k;
    out.repulsive_in_world_m_s = (dir * mag).into();
    out
}

/// The checks [`MultiCameraKernel::new`] and the per-cycle several-camera set share: 1 to
/// [`MAX_CAMERAS`] cameras, both margins finite and ≥ 0.
pub(super) fn check_rig(
    cameras: usize,
    free_space_margin_m: f64,
    self_filter_margin_m: f64,
) -> Result<(), DepthError> {
    if cameras == 0 || cameras > MAX_CAMERAS {
        return Err(DepthError::InvalidParameter {
            name: "cameras",
            value: cameras as f64,
        });
    }
    for (name, value) in [
        ("free_space_margin_m", free_space_margin_m),
        ("self_filter_margin_m", self_filter_margin_m),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(DepthError::InvalidParameter { name, value });
        }
    }
    Ok(())
}

/// Whether the single-camera kernel accepts `s` (in front of the camera, not absurdly far).
pub(super) fn sphere_in_reach(s: &ControlSphere, rho_m: f32) -> bool {
    let z = s.center_in_camera_m[2];
    z > 0.0 && z + s.radius_m + rho_m < 0.5 * FAR_M
}

/// Camera k's partial result for sphere `s` (camera k frame) under the clearing rule: every
/// valid pixel of the sphere's window, the rule of [`ClearingContext::contribution`] written
/// out so that the clearing test runs only where O or O′ is within reach. The fallback when
/// some sphere is at or behind camera k's plane (the vectorised pass refuses those).
#[allow(clippy::needless_range_loop)] // (u, v) index the frame, the rays and the spans alike
fn scan_clearing(
    ctx: &ClearingContext<'_>,
    k: usize,
    s: &ControlSphere,
    params: &RepulsionParams,
) -> Partial {
    let mut part = Partial::default();
    if !sphere_in_reach(s, params.rho_m) {
        return part;
    }
    let camera = ctx.rig.camera(k);
    let depth = ctx.frames[k].depth_m;
    let width = camera.width() as usize;
    let p = s.center_in_camera_m;
    let p64 = p.map(f64::from);
    let reach_pad = f64::from(s.radius_m) + f64::from(params.rho_m) + SPAN_PAD_M;
    let Some(rows) = ball_extent(camera, p64, reach_pad).and_then(|e| extent_rows(camera, &e))
    else {
        return part;
    };
    let spans = RowSpans::new(camera, p64, reach_pad);
    let reach = s.radius_m + params.rho_m;
    let (reach2, far) = (reach * reach, p[2] + reach);
    let mut best = (f32::INFINITY, usize::MAX, [0.0f32; 3]);
    let (rx, ry) = camera.ray_factors();
    for v in rows.0..=rows.1 {
        let (u0, u1) = spans.bounds(v as f64);
        if u0 > u1 {
            continue;
        }
        let (u0, u1) = (u0 as usize, u1 as usize);
        part.d.window_pixels += (u1 - u0 + 1) as u32;
        for u in u0..=u1 {
            let idx = v * width + u;
            let d = depth[idx];
            if !(d > 0.0) {
                part.d.blind_pixels += 1;
                continue;
            }
            if !(d < far) {
                continue; // removed (+∞), or behind P and out of range
            }
            // The rule of `ClearingContext::contribution`, with the clearing test only where
            // its outcome can matter (O or O′ within reach).
            let (x, y) = (rx[u], ry[v]);
            let o = [x * d, y * d, d];
            let c = if d >= p[2] {
                o
            } else {
                let o_assumed = [x * p[2], y * p[2], p[2]];
                let (n_o, n_a) = (dist2(o, p), dist2(o_assumed, p));
                if !(n_o < reach2 || n_a < reach2) {
                    continue;
                }
                if ctx.is_cleared(k, o_assumed, s) {
                    o
                } else {
                    o_assumed
                }
            };
            let dv = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
            let d2 = dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2];
            if !(d2 < reach2) {
                continue;
            }
            part.d.pixels_in_range += 1;
            if d2 < best.0 {
                best = (d2, idx, c);
            }
            let n = d2.sqrt().max(1e-20);
            let w = weight(n, s.radius_m, params);
            for (sum, d) in part.sum.iter_mut().zip(dv) {
                *sum -= w * d;
            }
        }
    }
    if best.1 != usize::MAX {
        let c = best.2;
        let dv = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
        part.d.min_distance_m = Some(norm3(dv) - s.radius_m);
        part.d.closest_point_in_camera_m = c;
    }
    part
}

/// A pixel's weight in the direction sum, per metre of D: v(dist)/v_max / ‖D‖ with
/// dist = ‖D‖ − r clamped at 0, with the exact exponential (the fallback scan only; the
/// kernel and the front pass use `lanes::exp2_approx`, relative error < 5·10⁻⁶, which no
/// result needs to match bit for bit: the float64 reference test allows 5·10⁻³ m/s).
fn weight(norm_d: f32, r: f32, params: &RepulsionParams) -> f32 {
    let d = (norm_d - r).max(0.0);
    1.0 / ((1.0 + ((d * 2.0 / params.rho_m - 1.0) * params.alpha).exp()) * norm_d)
}

#[inline(always)]
pub(super) fn dist2(a: [f32; 3], b: [f32; 3]) -> f32 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
}

/// Sphere `plan`'s contributions of the valid pixels in front of it (d_O < d_P) on image
/// rows `rows` of camera k under the clearing rule: their O′, or O where another camera
/// clears O′. `keys`: the culling keys of camera k's behind pass on the same frame and
/// spheres, which skip the rows and segments with no pixel in front of P.
fn scan_front(
    ctx: &ClearingContext<'_>,
    k: usize,
    plan: &FrontPlan,
    rows: Range<usize>,
    keys: &[u32],
) -> FrontPart {
    let camera = ctx.rig.camera(k);
    let depth = ctx.frames[k].depth_m;
    let width = camera.width() as usize;
    let c = &plan.k;
    let p = [c.px, c.py, c.pz];
    let (rx, ry) = camera.ray_factors();
    let mut acc = FrontLanes::new();
    let per_row = width.div_ceil(CULL_PX) + 1;
    let front_key = depth_key(p[2]);
    for v in rows {
        let (u0, u1) = plan.spans.bounds(v as f64);
        if u0 > u1 {
            continue;
        }
        let row = &depth[v * width..(v + 1) * width];
        let y = ry[v];
        // The behind pass's culling keys: a row or aligned segment without a valid depth
        // below d_P has no pixel in front of P (exact: the keys order positive depths).
        let row_keys: &[u32] = keys.get(v * per_row..(v + 1) * per_row).unwrap_or(&[]);
        if row_keys.first().is_some_and(|&m| m >= front_key) {
            continue;
        }
        let (u0, u1) = (u0 as usize, u1 as usize);
        for seg in u0 / CHUNK..=u1 / CHUNK {
            if row_keys.get(1 + seg).is_some_and(|&m| m >= front_key) {
                continue;
            }
            let (c0, c1) = ((seg * CHUNK).max(u0), ((seg + 1) * CHUNK).min(u1 + 1));
            let off = c0 - seg * CHUNK;
            let (mut ds, mut xs) = ([0.0f32; CHUNK], [0.0f32; CHUNK]);
            let whole = (
                <[f32; CHUNK]>::try_from(&row[c0..c1]),
                rx[c0..c1].try_into(),
            );
            if let (Ok(d), Ok(x)) = whole {
                (ds, xs) = (d, x); // a segment wholly in the span: a fixed-size copy
            } else {
                ds[off..off + (c1 - c0)].copy_from_slice(&row[c0..c1]);
                xs[off..off + (c1 - c0)].copy_from_slice(&rx[c0..c1]);
            }
            let first_idx = (v * width + seg * CHUNK) as u32;
            add_segment(&mut acc, ctx, k, plan, (&ds, &xs, y), first_idx);
        }
    }
    acc.reduce()
}

/// Adds sphere `s`'s front-pass result to camera k's result over the pixels behind it (the
/// behind pass's minimum kept on a tie).
pub(super) fn add_front(part: &mut Partial, front: &FrontPart, s: &ControlSphere) {
    part.d.pixels_in_range += front.count;
    for a in 0..3 {
        part.sum[a] += front.sum[a];
    }
    if front.best_d2 < f32::INFINITY {
        let dist = front.best_d2.sqrt() - s.radius_m;
        if part.d.min_distance_m.is_none_or(|m| dist < m) {
            part.d.min_distance_m = Some(dist);
            part.d.closest_point_in_camera_m = front.best;
        }
    }
}
