//! Robot self-filter (SPEC §3, paper §III: "the robot image is removed").

use crate::camera::{Camera, PixelWindow};
use crate::error::DepthError;
use crate::frame::DepthFrame;
use crate::geometry::{BallRows, Primitive};
use crate::noise::DepthNoise;
use crate::ray_cast::RayCaster;
use rayon::prelude::*;

/// Near limit, metres, of the primitives' image windows: a primitive reaching z = 1 mm
/// covers the whole image.
const WINDOW_NEAR_M: f64 = 1e-3;

/// Radius pad, metres, of the spheres that bound a primitive's per-row span, against
/// rounding (the spans only limit where the exact ray test runs; extra pixels are harmless).
const SPAN_PAD_M: f64 = 1e-4;

/// Depth written for a pixel a filter removed (the robot's own image, the support surface):
/// +∞, "seen, nothing there to avoid", which the distance kernel, like an invalid pixel,
/// never counts in range, but unlike an invalid pixel (0: no reading) does not count as
/// blind either.
pub const REMOVED_M: f32 = f32::INFINITY;

/// Most bounding spheres along one capsule axis.
const MAX_COVER: usize = 64;

/// Removes the robot's own image from depth frames.
///
/// The robot's collision primitives (camera frame, at the frame's capture time), inflated by
/// the margin, are ray-cast into a depth buffer. A valid pixel inside that silhouette whose
/// measured depth is not in front of the inflated surface — i.e. not in front of the real
/// surface by more than about the margin — is labelled robot and set to [`REMOVED_M`] in the
/// filtered frame. A pixel clearly in front (a hand over the arm) stays an obstacle.
/// Invalid pixels are never labelled. Allocation-free after [`SelfFilter::new`].
///
/// Only the pixels whose rays can meet a primitive are ray-cast: per primitive and row, the
/// exact image window ([`Primitive::image_window`]) intersected with the column span of a
/// set of spheres that bounds the primitive (for a capsule: its end spheres and spheres of
/// radius √(r² + h²) every 2h along the axis). The output equals a brute-force cast of every
/// pixel against every primitive, bit for bit.
#[derive(Debug, Clone)]
pub struct SelfFilter {
    camera: Camera,
    margin_m: f64,
    /// Planar depth of the inflated robot surface per pixel, metres (inf = no robot).
    robot_depth_m: Vec<f32>,
    /// Per row, the columns `lo..hi` outside which `robot_depth_m` is inf (empty: lo ≥ hi).
    hull: Vec<(u32, u32)>,
    /// (u − cx)/fx per column and (v − cy)/fy per row, in `f64` (the ray test's precision).
    ray_x: Vec<f64>,
    ray_y: Vec<f64>,
    /// This call's inflated primitives that reach the image.
    prepared: Vec<Prepared>,
    /// Their bounding spheres, `Prepared::cover`.
    cover: Vec<BallRows>,
    /// The sensor's noise bound, when set ([`SelfFilter::set_noise_tolerance`]).
    tolerance: Option<Tolerance>,
}

/// The depth tolerance beyond the margin: a pixel whose robot surface lies at inflated depth
/// r is robot when its reading is at least r − max(0, Δz(r)/2 + k·σ_z(r) − margin) (f32, the
/// label pass's precision).
#[derive(Debug, Clone, Copy)]
struct Tolerance {
    sigma_const_m: f32,
    sigma_quad_per_m: f32,
    sigma_offset_m: f32,
    half_inv_scale_per_m: f32,
    sigmas: f32,
    margin_m: f32,
}

impl Tolerance {
    /// The reading threshold of a pixel whose inflated robot depth is `r` (r itself where
    /// the sensor's bound is within the margin, and for r = +∞).
    #[inline(always)]
    fn threshold_m(&self, r: f32) -> f32 {
        let dz = r - self.sigma_offset_m;
        let sigma = self.sigma_const_m + self.sigma_quad_per_m * dz * dz;
        let bound = self.half_inv_scale_per_m * r * r + self.sigmas * sigma;
        let extra = (bound - self.margin_m).max(0.0);
        if extra > 0.0 && r.is_finite() {
            r - extra
        } else {
            r
        }
    }
}

/// One inflated primitive ready to be cast: ray caster, exact image window, and the range
/// of its bounding spheres in `SelfFilter::cover`.
#[derive(Debug, Clone, Copy)]
struct Prepared {
    caster: RayCaster,
    window: PixelWindow,
    cover: (usize, usize),
}

/// What every row reads: the camera's ray factors and this call's primitives.
#[derive(Debug, Clone, Copy)]
struct Scene<'a> {
    fx: f64,
    cx: f64,
    ray_x: &'a [f64],
    ray_y: &'a [f64],
    prepared: &'a [Prepared],
    cover: &'a [BallRows],
    tolerance: Option<Tolerance>,
}

impl SelfFilter {
    /// A filter for `camera` with inflation margin `margin_m` (metres, ≥ 0).
    pub fn new(camera: &Camera, margin_m: f64) -> Result<SelfFilter, DepthError> {
        if !(margin_m.is_finite() && margin_m >= 0.0) {
            return Err(DepthError::InvalidParameter {
                name: "margin_m",
                value: margin_m,
            });
        }
        let k = *camera.intrinsics();
        let n = k.width as usize * k.height as usize;
        Ok(SelfFilter {
            camera: camera.clone(),
            margin_m,
            robot_depth_m: vec![f32::INFINITY; n],
            hull: vec![(0, 0); k.height as usize],
            ray_x: (0..k.width).map(|u| (f64::from(u) - k.cx) / k.fx).collect(),
            ray_y: (0..k.height)
                .map(|v| (f64::from(v) - k.cy) / k.fy)
                .collect(),
            prepared: Vec::with_capacity(PRIMITIVES_RESERVED),
            cover: Vec::with_capacity(PRIMITIVES_RESERVED * (MAX_COVER + 2)),
            tolerance: None,
        })
    }

    /// Lets the margin follow the sensor's noise (issue 17): where `noise`'s bound at
    /// `sigmas` standard deviations ([`DepthNoise::bound_m`]) at the robot's depth exceeds
    /// the margin, a pixel inside the silhouette is robot unless its reading is in front of
    /// the real surface by more than that bound (the silhouette stays the margin's). Where
    /// the bound is within the margin nothing changes, bit for bit. `sigmas` = 0 switches
    /// it off. Errors on an invalid model or a negative or non-finite `sigmas`.
    pub fn set_noise_tolerance(
        &mut self,
        noise: &DepthNoise,
        sigmas: f64,
    ) -> Result<(), DepthError> {
        if !(sigmas.is_finite() && sigmas >= 0.0) {
            return Err(DepthError::InvalidParameter {
                name: "sigmas",
                value: sigmas,
            });
        }
        if !noise.is_valid() {
            return Err(DepthError::InvalidParameter {
                name: "noise",
                value: noise.sigma_const_m,
            });
        }
        self.tolerance = (sigmas > 0.0).then_some(Tolerance {
            sigma_const_m: noise.sigma_const_m as f32,
            sigma_quad_per_m: noise.sigma_quad_per_m as f32,
            sigma_offset_m: noise.sigma_offset_m as f32,
            half_inv_scale_per_m: (0.5 / noise.disparity_scale_m) as f32,
            sigmas: sigmas as f32,
            margin_m: self.margin_m as f32,
        });
        Ok(())
    }

    /// The inflation margin, metres.
    pub fn margin_m(&self) -> f64 {
        self.margin_m
    }

    /// Depth of the inflated robot surface from the last [`SelfFilter::apply`], metres,
    /// row-major; `f32::INFINITY` where no robot primitive was hit.
    pub fn robot_depth_m(&self) -> &[f32] {
        &self.robot_depth_m
    }

    /// Labels robot pixels of `frame`: writes the filtered frame into `filtered` and the mask
    /// (1 = robot pixel, 0 otherwise) into `mask`; returns the number of robot pixels.
    /// `robot_in_camera` are the robot's collision primitives in the camera frame, not
    /// inflated. Errors if `frame`, `filtered` or `mask` do not match the camera size.
    ///
    /// Parallel over row bands (rayon); every pixel is computed on its own, so the result
    /// is the same for any thread count. No allocation while
    /// `robot_in_camera` has at most 32 primitives (more grow the scratch once).
    pub fn apply(
        &mut self,
        frame: &DepthFrame,
        robot_in_camera: &[Primitive],
        filtered: &mut DepthFrame,
        mask: &mut [u8],
    ) -> Result<usize, DepthError> {
        let (w, h) = (self.camera.width(), self.camera.height());
        for f in [frame, &*filtered] {
            if f.width() != w || f.height() != h {
                return Err(DepthError::FrameSize {
                    frame_width: f.width(),
                    frame_height: f.height(),
                    camera_width: w,
                    camera_height: h,
                });
            }
        }
        if mask.len() != self.robot_depth_m.len() {
            return Err(DepthError::BufferSize {
                width: w,
                height: h,
                expected: self.robot_depth_m.len(),
                actual: mask.len(),
            });
        }
        self.prepare(robot_in_camera);
        let k = self.camera.intrinsics();
        let scene = Scene {
            fx: k.fx,
            cx: k.cx,
            ray_x: &self.ray_x,
            ray_y: &self.ray_y,
            prepared: &self.prepared,
            cover: &self.cover,
            tolerance: self.tolerance,
        };
        // Row bands in parallel; every pixel is labelled on its own, so the result does not
        // depend on the split or the thread count.
        let width = w as usize;
        let band_rows = (h as usize).div_ceil(BANDS);
        let band = band_rows * width;
        let count = filtered
            .depth_m_mut()
            .par_chunks_mut(band)
            .zip(mask.par_chunks_mut(band))
            .zip(self.robot_depth_m.par_chunks_mut(band))
            .zip(self.hull.par_chunks_mut(band_rows))
            .zip(frame.depth_m().par_chunks(band))
            .enumerate()
            .map(|(i, ((((dst, mask), robot), hull), src))| {
                let rows = Rows {
                    src,
                    dst,
                    mask,
                    robot,
                    hull,
                };
                filter_rows(&scene, i * band_rows, rows)
            })
            .sum();
        Ok(count)
    }

    /// Inflates the primitives and keeps those reaching the image, with their windows and
    /// bounding spheres.
    fn prepare(&mut self, robot_in_camera: &[Primitive]) {
        self.prepared.clear();
        self.cover.clear();
        for prim in robot_in_camera {
            let inflated = prim.inflated(self.margin_m);
            let Some(window) = inflated.image_window(&self.camera, WINDOW_NEAR_M) else {
                continue;
            };
            let first = self.cover.len();
            bounding_spheres(&inflated, &mut self.cover);
            self.prepared.push(Prepared {
                caster: RayCaster::new(&inflated),
                window,
                cover: (first, self.cover.len()),
            });
        }
    }
}

/// Row bands of the parallel pass (a few per core, so unequal bands still balance).
const BANDS: usize = 8;

/// Reserved primitives (the LWR IV model has about a dozen).
const PRIMITIVES_RESERVED: usize = 32;

/// Consecutive whole rows: frame, filtered frame, mask, robot depth (row-major) and hull.
struct Rows<'a> {
    src: &'a [f32],
    dst: &'a mut [f32],
    mask: &'a mut [u8],
    robot: &'a mut [f32],
    hull: &'a mut [(u32, u32)],
}

/// Casts and labels consecutive rows starting at image row `v0`; returns their robot
/// pixel count. Resets the robot depth the previous call wrote in these rows.
fn filter_rows(scene: &Scene<'_>, v0: usize, rows: Rows<'_>) -> usize {
    let width = scene.ray_x.len();
    let mut count = 0;
    let iter = rows
        .src
        .chunks_exact(width)
        .zip(rows.dst.chunks_exact_mut(width))
        .zip(rows.mask.chunks_exact_mut(width))
        .zip(rows.robot.chunks_exact_mut(width).zip(rows.hull.iter_mut()));
    for (i, (((src, dst), m), (robot, hull))) in iter.enumerate() {
        if hull.0 < hull.1 {
            robot[hull.0 as usize..hull.1 as usize].fill(f32::INFINITY);
        }
        let (lo, hi) = cast_row(scene, v0 + i, robot);
        *hull = (lo as u32, hi as u32);
        count += label_outside(&src[..lo], &mut dst[..lo], &mut m[..lo]);
        let (s, r) = (&src[lo..hi], &robot[lo..hi]);
        count += match &scene.tolerance {
            None => label(s, r, &mut dst[lo..hi], &mut m[lo..hi]),
            Some(t) => label_tolerant(s, r, t, &mut dst[lo..hi], &mut m[lo..hi]),
        };
        count += label_outside(&src[hi..], &mut dst[hi..], &mut m[hi..]);
    }
    count
}

/// Ray-casts every primitive into image row `v` of the robot depth (all inf on entry),
/// only within its window and per-row span; returns the columns `lo..hi` written (0..0 if
/// none).
fn cast_row(scene: &Scene<'_>, v: usize, robot: &mut [f32]) -> (usize, usize) {
    let (mut lo, mut hi) = (usize::MAX, 0);
    let yf = scene.ray_y[v];
    for p in scene.prepared {
        let win = &p.window;
        if !(win.v_min as usize <= v && v <= win.v_max as usize) {
            continue;
        }
        let cover = &scene.cover[p.cover.0..p.cover.1];
        let Some((u0, u1)) = row_span(scene, cover, yf, win.u_min, win.u_max) else {
            continue;
        };
        let ray = p.caster.row(yf);
        ray.cast_span(&scene.ray_x[u0..=u1], &mut robot[u0..=u1], |cell, z| {
            // A miss is +inf and leaves the cell.
            let z = z as f32;
            *cell = if z < *cell { z } else { *cell };
        });
        (lo, hi) = (lo.min(u0), hi.max(u1 + 1));
    }
    if lo < hi {
        (lo, hi)
    } else {
        (0, 0)
    }
}

/// Columns (inclusive, within `u_min..=u_max`) of the row with ray factor `yf` whose rays
/// can meet one of the bounding spheres `cover`.
fn row_span(
    scene: &Scene<'_>,
    cover: &[BallRows],
    yf: f64,
    u_min: u32,
    u_max: u32,
) -> Option<(usize, usize)> {
    let (mut x_lo, mut x_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for ball in cover {
        let (a, b, meets) = ball.x_range(yf);
        if ball.whole {
            (x_lo, x_hi) = (f64::NEG_INFINITY, f64::INFINITY);
        } else if meets {
            x_lo = x_lo.min(a);
            x_hi = x_hi.max(b);
        }
    }
    // One pixel of slack on each side against rounding.
    let u0 = (scene.fx * x_lo + scene.cx - 1.0)
        .ceil()
        .max(f64::from(u_min));
    let u1 = (scene.fx * x_hi + scene.cx + 1.0)
        .floor()
        .min(f64::from(u_max));
    (u0 <= u1).then_some((u0 as usize, u1 as usize))
}

/// Appends the rows of spheres whose union holds `prim`, padded by [`SPAN_PAD_M`]: the
/// sphere itself, or a capsule's end spheres plus n spheres of radius √(r² + h²) centred
/// every 2h = L/n along the axis (a point within r of an inner axis point q lies within
/// √(r² + h²) of the centre nearest q; cap points are in the end spheres).
fn bounding_spheres(prim: &Primitive, out: &mut Vec<BallRows>) {
    let mut push = |c: [f64; 3], reach: f64| out.push(BallRows::new(c, reach, WINDOW_NEAR_M));
    match prim {
        Primitive::Sphere(s) => push(s.center.coords.into(), s.radius_m + SPAN_PAD_M),
        Primitive::Capsule(c) => {
            let r = c.radius_m;
            push(c.a.coords.into(), r + SPAN_PAD_M);
            push(c.b.coords.into(), r + SPAN_PAD_M);
            let axis = c.b - c.a;
            let len = axis.norm();
            // Spacing 2h ≤ r/2, i.e. radius ≤ 1.03·r, with at most MAX_COVER spheres.
            let n = (2.0 * len / r.max(1e-9))
                .ceil()
                .clamp(1.0, MAX_COVER as f64) as usize;
            let h = len / (2.0 * n as f64);
            let reach = (r * r + h * h).sqrt() + SPAN_PAD_M;
            for i in 0..n {
                let c_i = c.a + axis * ((i as f64 + 0.5) / n as f64);
                push(c_i.coords.into(), reach);
            }
        }
    }
}

/// The label rule on pixels with robot depth `robot`: a valid depth not in front of it is
/// robot (mask 1, filtered [`REMOVED_M`]); other pixels are copied. Returns the robot pixel count.
fn label(src: &[f32], robot: &[f32], dst: &mut [f32], mask: &mut [u8]) -> usize {
    let mut count = 0u32;
    for (((s, r), d), m) in src
        .iter()
        .zip(robot)
        .zip(dst.iter_mut())
        .zip(mask.iter_mut())
    {
        let is_robot = *s > 0.0 && *s >= *r;
        *d = if is_robot { REMOVED_M } else { *s };
        *m = u8::from(is_robot);
        count = count.wrapping_add(u32::from(is_robot));
    }
    count as usize
}

/// [`label`] against the noise-widened threshold [`Tolerance::threshold_m`].
fn label_tolerant(
    src: &[f32],
    robot: &[f32],
    t: &Tolerance,
    dst: &mut [f32],
    mask: &mut [u8],
) -> usize {
    let mut count = 0u32;
    for (((s, r), d), m) in src
        .iter()
        .zip(robot)
        .zip(dst.iter_mut())
        .zip(mask.iter_mut())
    {
        let is_robot = *s > 0.0 && *s >= t.threshold_m(*r);
        *d = if is_robot { REMOVED_M } else { *s };
        *m = u8::from(is_robot);
        count = count.wrapping_add(u32::from(is_robot));
    }
    count as usize
}

/// [`label`] where no primitive was cast (robot depth inf): only a +inf depth, which frames
/// from the `DepthFrame` constructors never hold, is labelled.
fn label_outside(src: &[f32], dst: &mut [f32], mask: &mut [u8]) -> usize {
    let mut count = 0u32;
    for ((s, d), m) in src.iter().zip(dst.iter_mut()).zip(mask.iter_mut()) {
        let is_robot = *s == f32::INFINITY;
        *d = if is_robot { REMOVED_M } else { *s };
        *m = u8::from(is_robot);
        count = count.wrapping_add(u32::from(is_robot));
    }
    count as usize
}
