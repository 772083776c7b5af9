//! Several cameras: the clearing rule of issue 17 (space carving of the paper's occlusion
//! assumption).
//!
//! For a control point P (centre, radius r) and every camera k, every valid pixel of k's
//! latest self-filtered frame within P's window counts, as with one camera. A pixel whose
//! measured point O lies behind P (d_O ≥ d_P) contributes O. A pixel in front (d_O < d_P)
//! has the paper's assumed point O′ on its ray at depth d_P; O′ is *cleared* when some other
//! camera j sees it as free space: O′ lies in front of j (z_j > 0), projects inside j's image
//! onto the nearest pixel centre (u = round(fx·x/z + cx), v = round(fy·y/z + cy)) whose depth
//! is valid (not 0, NaN or removed by j's self-filter) and exceeds O′'s depth in j by more
//! than the free-space margin, and j's frame is fresh (a frame older than the configured age
//! clears nothing). The amendment (several cameras only): O′ is also cleared by camera j
//! when j's pixel at O′ (same projection and freshness) was removed by j's self-filter (j
//! sees the robot there, depth [`crate::REMOVED_M`]; a support filter's removals read the
//! same, which matters only inside the sphere below) and O′ lies inside P's own sphere
//! inflated by the self-filter margin, ‖O′ − P‖ < r + `perception.self_filter_margin_m`:
//! the self-filter already takes every point inside the inflated robot for robot, so an
//! assumed obstacle point there is the robot itself. (Without it, the pixel of camera k
//! whose ray passes through P's centre, hidden behind a person, has O′ = P, which every
//! other camera sees as robot, and the point reads −r wherever they stand.) A cleared pixel
//! contributes O, an uncleared one O′. P's result is the
//! union of the contributions of all cameras: the minimum distance over all of them, the
//! direction from the sum of all, the magnitude from the minimum. With one camera nothing
//! can be cleared and the result is the single-camera kernel's.
//!
//! The per-pixel step is [`ClearingContext::contribution`]: a caller may apply it to any
//! subset of camera k's pixels (the whole window here; a per-cycle evaluator its extracted
//! obstacle pixels), the other cameras' frames, intrinsics and poses being the read-only
//! context.

use nalgebra::Isometry3;

use super::ControlSphere;
use crate::camera::Camera;
use crate::self_filter::REMOVED_M;

/// The fixed geometry of several cameras: intrinsics and the pose of every camera in every
/// other one, precomputed once.
#[derive(Debug, Clone)]
pub struct CameraRig {
    cameras: Vec<Camera>,
    world_from_camera: Vec<Isometry3<f64>>,
    /// Row-major 3×4 `K_j·camera_j_from_camera_k` at index `j·n + k`: a point X of camera
    /// k maps to (u·z, v·z, z) of camera j's pixel (u, v) and depth z (K_j its intrinsics).
    j_from_k: Vec<[f64; 12]>,
}

impl CameraRig {
    /// The rig of `cameras` at their poses (`world_from_camera[k]`, metres); empty lists are
    /// allowed (no camera, nothing seen). Allocates; nothing later does.
    pub fn new(cameras: &[Camera], world_from_camera: &[Isometry3<f64>]) -> CameraRig {
        let n = cameras.len().min(world_from_camera.len());
        let mut j_from_k = Vec::with_capacity(n * n);
        for (cj, wj) in cameras.iter().zip(&world_from_camera[..n]) {
            let i = cj.intrinsics();
            let k = nalgebra::Matrix3::new(i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0);
            for wk in &world_from_camera[..n] {
                let t = wj.inverse() * wk;
                let m = k * t.rotation.to_rotation_matrix().matrix();
                let p = k * t.translation.vector;
                j_from_k.push([
                    m[(0, 0)],
                    m[(0, 1)],
                    m[(0, 2)],
                    p.x,
                    m[(1, 0)],
                    m[(1, 1)],
                    m[(1, 2)],
                    p.y,
                    m[(2, 0)],
                    m[(2, 1)],
                    m[(2, 2)],
                    p.z,
                ]);
            }
        }
        CameraRig {
            cameras: cameras[..n].to_vec(),
            world_from_camera: world_from_camera[..n].to_vec(),
            j_from_k,
        }
    }

    /// Number of cameras.
    pub fn len(&self) -> usize {
        self.cameras.len()
    }

    /// No camera at all.
    pub fn is_empty(&self) -> bool {
        self.cameras.is_empty()
    }

    /// Camera `k`'s model.
    pub fn camera(&self, k: usize) -> &Camera {
        &self.cameras[k]
    }

    /// Camera `k`'s pose in the world frame.
    pub fn world_from_camera(&self, k: usize) -> &Isometry3<f64> {
        &self.world_from_camera[k]
    }

    /// `p` (camera k frame, metres) as (u·z, v·z, z) of camera j.
    #[inline(always)]
    fn transform(&self, j: usize, k: usize, p: [f64; 3]) -> [f64; 3] {
        let m = &self.j_from_k[j * self.cameras.len() + k];
        [
            m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3],
            m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7],
            m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11],
        ]
    }
}

/// One camera's latest self-filtered frame as the clearing rule reads it.
#[derive(Debug, Clone, Copy)]
pub struct ClearingFrame<'a> {
    /// Planar depth, metres, row-major, the camera's size (0/NaN invalid, +∞ removed).
    pub depth_m: &'a [f32],
    /// Whether the frame is recent enough to clear anything (younger than the configured
    /// age); a stale frame's obstacles still count, but it clears nothing.
    pub clears: bool,
}

/// The read-only context of the per-pixel step: the rig, every camera's latest frame (index
/// = camera) and the free-space margin.
#[derive(Debug, Clone, Copy)]
pub struct ClearingContext<'a> {
    /// The cameras' geometry.
    pub rig: &'a CameraRig,
    /// The latest frame of every camera of the rig, in rig order.
    pub frames: &'a [ClearingFrame<'a>],
    /// How much farther than O′ camera j's measured depth must be for O′ to count as free
    /// (`perception.free_space_margin_m`), metres.
    pub free_space_margin_m: f64,
    /// The self-filter's inflation of the robot (`perception.self_filter_margin_m`), metres:
    /// O′ within r + this of P is cleared by a camera whose pixel there is removed.
    pub self_filter_margin_m: f64,
}

impl ClearingContext<'_> {
    /// Whether some camera other than `k` sees `point` (camera k frame, metres), an assumed
    /// point of `sphere` (camera k frame), as free space or as the robot inside the sphere
    /// (see the module doc).
    #[inline]
    pub fn is_cleared(&self, k: usize, point_in_k: [f32; 3], sphere: &ControlSphere) -> bool {
        let p = point_in_k.map(f64::from);
        let own = self.inside_own(p, sphere);
        let n = self.rig.len().min(self.frames.len());
        (0..n).any(|j| j != k && self.frames[j].clears && self.free_in(j, k, p, own))
    }

    /// Whether `p` (camera k frame) lies inside `sphere` inflated by the self-filter margin
    /// (f64, the same arithmetic in [`ClearingContext::clear_lanes`]).
    #[inline(always)]
    fn inside_own(&self, p: [f64; 3], sphere: &ControlSphere) -> bool {
        let c = sphere.center_in_camera_m.map(f64::from);
        let reach = f64::from(sphere.radius_m) + self.self_filter_margin_m;
        let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
        d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach * reach
    }

    /// Whether any camera other than `k` may clear (has a fresh frame).
    #[inline]
    pub fn clears_any(&self, k: usize) -> bool {
        let n = self.rig.len().min(self.frames.len());
        (0..n).any(|j| j != k && self.frames[j].clears)
    }

    /// Into `cleared[l]`, for every lane l with `keep[l]`, whether the point
    /// [xs[l]·z, y·z, z] (camera k frame, metres; computed in `f32`), an assumed point of
    /// `sphere`, is cleared, exactly as [`ClearingContext::is_cleared`] decides it; other
    /// lanes are left false. The
    /// projections into each other camera run over all lanes branch-free (so they
    /// vectorise), only the depth look-ups lane by lane.
    pub fn clear_lanes<const N: usize>(
        &self,
        k: usize,
        (xs, y, z): (&[f32; N], f32, f32),
        sphere: &ControlSphere,
        keep: &[bool; N],
        cleared: &mut [bool; N],
    ) {
        *cleared = [false; N];
        let n = self.rig.len().min(self.frames.len());
        for j in (0..n).filter(|&j| j != k && self.frames[j].clears) {
            let m = &self.rig.j_from_k[j * self.rig.len() + k];
            let i = self.rig.camera(j).intrinsics();
            let (w, h) = (f64::from(i.width), f64::from(i.height));
            let (mut idx, mut zj) = ([0.0f64; N], [0.0f64; N]);
            let (mut inside, mut own) = ([false; N], [false; N]);
            for l in 0..N {
                let p = [xs[l] * z, y * z, z].map(f64::from);
                own[l] = self.inside_own(p, sphere);
                let q0 = m[0] * p[0] + m[1] * p[1] + m[2] * p[2] + m[3];
                let q1 = m[4] * p[0] + m[5] * p[1] + m[6] * p[2] + m[7];
                let q2 = m[8] * p[0] + m[9] * p[1] + m[10] * p[2] + m[11];
                let inv_z = 1.0 / q2;
                let u = (q0 * inv_z).round();
                let v = (q1 * inv_z).round();
                inside[l] = (q2 > 0.0) & (u >= 0.0) & (v >= 0.0) & (u < w) & (v < h);
                // Kept as f64 (exact below 2⁵³): the integer cast is left to the look-ups.
                idx[l] = if inside[l] { v * w + u } else { 0.0 };
                zj[l] = q2;
            }
            let depth = self.frames[j].depth_m;
            for l in 0..N {
                if keep[l] && inside[l] && !cleared[l] {
                    let d = f64::from(depth.get(idx[l] as usize).copied().unwrap_or(0.0));
                    cleared[l] = (d.is_finite() && d > 0.0 && d > zj[l] + self.free_space_margin_m)
                        | (own[l] & (d == f64::from(REMOVED_M)));
                }
            }
        }
    }

    /// Whether camera j sees `p` (camera k frame) as free, or (`own`: `p` is inside the
    /// inflated sphere) as removed robot.
    #[inline(always)]
    fn free_in(&self, j: usize, k: usize, p: [f64; 3], own: bool) -> bool {
        let q = self.rig.transform(j, k, p);
        if !(q[2] > 0.0) {
            return false;
        }
        let i = self.rig.camera(j).intrinsics();
        let inv_z = 1.0 / q[2];
        let u = (q[0] * inv_z).round();
        let v = (q[1] * inv_z).round();
        if !(u >= 0.0 && v >= 0.0 && u < f64::from(i.width) && v < f64::from(i.height)) {
            return false;
        }
        let idx = v as usize * i.width as usize + u as usize;
        let d = f64::from(self.frames[j].depth_m.get(idx).copied().unwrap_or(0.0));
        (d.is_finite() && d > 0.0 && d > q[2] + self.free_space_margin_m)
            || (own && d == f64::from(REMOVED_M))
    }

    /// The contribution of camera k's pixel (u, v) with measured planar depth `depth_m`
    /// (valid: finite, > 0) to the control `sphere` (camera k frame): the measured point O
    /// if it lies behind P or O′ is cleared, else O′ = the pixel's ray at depth d_P. Camera
    /// k frame, metres.
    #[inline]
    pub fn contribution(
        &self,
        k: usize,
        (u, v): (usize, usize),
        depth_m: f32,
        sphere: &ControlSphere,
    ) -> [f32; 3] {
        let p_in_k = sphere.center_in_camera_m;
        let (rx, ry) = self.rig.camera(k).ray_factors();
        let (x, y) = (rx[u], ry[v]);
        let o = [x * depth_m, y * depth_m, depth_m];
        if depth_m >= p_in_k[2] {
            return o;
        }
        let dp = p_in_k[2];
        let o_assumed = [x * dp, y * dp, dp];
        if self.clears_any(k) && self.is_cleared(k, o_assumed, sphere) {
            o
        } else {
            o_assumed
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::camera::CameraIntrinsics;

    /// The lane-wise clearing agrees with the scalar one on every pixel of camera 0's rows,
    /// at several depths, against a second camera's frame with valid, invalid, removed and
    /// near depths (so every branch of the rule is taken), the assumed points of a sphere
    /// that holds some of them (so removed pixels clear some and not others).
    #[test]
    fn clear_lanes_matches_is_cleared() {
        let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
        // Camera 1 beside camera 0, turned a little (optical frames, z forward).
        let eye0 = Isometry3::identity();
        let eye1 = Isometry3::new(
            Vector3::new(0.2, -0.1, 0.05),
            Vector3::new(0.02, -0.1, 0.03),
        );
        let rig = CameraRig::new(&[cam.clone(), cam.clone()], &[eye0, eye1]);
        let depth1: Vec<f32> = (0..640 * 480)
            .map(|i| match i % 11 {
                0 => 0.0,
                1 => f32::NAN,
                2 => f32::INFINITY,
                n => 0.5 + 0.3 * n as f32,
            })
            .collect();
        let depth0 = vec![1.0f32; 640 * 480];
        let frames = [
            ClearingFrame {
                depth_m: &depth0,
                clears: true,
            },
            ClearingFrame {
                depth_m: &depth1,
                clears: true,
            },
        ];
        let ctx = ClearingContext {
            rig: &rig,
            frames: &frames,
            free_space_margin_m: 0.05,
            self_filter_margin_m: 0.04,
        };
        let (rx, ry) = cam.ray_factors();
        let (mut seen, mut cleared_count, mut by_removal) = (0, 0, 0);
        for v in (0..480).step_by(7) {
            for z in [0.3f32, 1.7, 2.41, 3.9] {
                for chunk in 0..640 / 32 {
                    let mut xs = [0.0f32; 32];
                    xs.copy_from_slice(&rx[chunk * 32..chunk * 32 + 32]);
                    let keep: [bool; 32] = std::array::from_fn(|l| (l + v) % 5 != 0);
                    let sphere = ControlSphere {
                        center_in_camera_m: [0.05 * z, ry[v] * z + 0.01, z],
                        radius_m: 0.15 * z,
                    };
                    let far = ControlSphere {
                        center_in_camera_m: [0.0, 0.0, z + 100.0],
                        ..sphere
                    };
                    let mut got = [true; 32];
                    ctx.clear_lanes(0, (&xs, ry[v], z), &sphere, &keep, &mut got);
                    for l in 0..32 {
                        let o = [xs[l] * z, ry[v] * z, z];
                        let want = keep[l] && ctx.is_cleared(0, o, &sphere);
                        assert_eq!(got[l], want, "row {v} chunk {chunk} lane {l} z {z}");
                        seen += 1;
                        cleared_count += usize::from(want);
                        by_removal += usize::from(want && !ctx.is_cleared(0, o, &far));
                    }
                }
            }
        }
        assert!(
            cleared_count > 1000 && cleared_count + 1000 < seen,
            "{cleared_count}/{seen}"
        );
        assert!(by_removal > 100, "{by_removal} cleared by a removed pixel");
    }
}
