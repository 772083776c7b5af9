//! Collision primitives (spheres and capsules) shared with `ca-kin` and `ca-sim`.
//!
//! All quantities are `f64` metres in whatever frame the caller keeps the primitive in; the
//! ray and window queries assume that frame is the camera optical frame (SPEC §2: +x right,
//! +y down, +z forward).

use nalgebra::{Isometry3, Point3, Vector3};

use crate::camera::{Camera, PixelWindow};

/// A solid sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sphere {
    /// Centre, metres, in the primitive's frame.
    pub center: Point3<f64>,
    /// Radius, metres.
    pub radius_m: f64,
}

/// A capsule: all points within `radius_m` of the segment `a`–`b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capsule {
    /// First end of the axis segment, metres.
    pub a: Point3<f64>,
    /// Second end of the axis segment, metres.
    pub b: Point3<f64>,
    /// Radius, metres.
    pub radius_m: f64,
}

/// A collision primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// A sphere.
    Sphere(Sphere),
    /// A capsule.
    Capsule(Capsule),
}

impl Primitive {
    /// The primitive expressed in frame B, given the pose `b_from_a` of its current frame A.
    pub fn transformed(&self, b_from_a: &Isometry3<f64>) -> Primitive {
        match self {
            Primitive::Sphere(s) => Primitive::Sphere(Sphere {
                center: b_from_a * s.center,
                radius_m: s.radius_m,
            }),
            Primitive::Capsule(c) => Primitive::Capsule(Capsule {
                a: b_from_a * c.a,
                b: b_from_a * c.b,
                radius_m: c.radius_m,
            }),
        }
    }

    /// The primitive with its radius grown by `margin_m` metres (negative shrinks, floored at 0).
    pub fn inflated(&self, margin_m: f64) -> Primitive {
        match *self {
            Primitive::Sphere(s) => Primitive::Sphere(Sphere {
                radius_m: (s.radius_m + margin_m).max(0.0),
                ..s
            }),
            Primitive::Capsule(c) => Primitive::Capsule(Capsule {
                radius_m: (c.radius_m + margin_m).max(0.0),
                ..c
            }),
        }
    }

    /// Signed distance, metres, from `p` to the primitive's surface (negative inside).
    pub fn distance_to_point(&self, p: &Point3<f64>) -> f64 {
        match self {
            Primitive::Sphere(s) => (p - s.center).norm() - s.radius_m,
            Primitive::Capsule(c) => {
                let ab = c.b - c.a;
                let len2 = ab.norm_squared();
                let t = if len2 > 0.0 {
                    ((p - c.a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (c.a + ab * t)).norm() - c.radius_m
            }
        }
    }

    /// Planar depth z, metres (camera frame), of the first hit with t > 0 of the ray
    /// t·(xf, yf, 1), where (xf, yf) are a pixel's ray factors ((u − cx)/fx, (v − cy)/fy).
    /// `None` if the ray misses or the primitive lies behind the camera. If the camera is
    /// inside the primitive, the exit point is returned.
    pub fn ray_hit_depth(&self, xf: f64, yf: f64) -> Option<f64> {
        let d = Vector3::new(xf, yf, 1.0);
        match self {
            Primitive::Sphere(s) => ray_sphere(&d, &s.center.coords, s.radius_m),
            Primitive::Capsule(c) => {
                let body = ray_cylinder_body(&d, c);
                if let Some((t, true)) = body {
                    // The ray enters through the side, in front of the camera: nothing of
                    // the capsule (which lies inside the infinite cylinder) comes earlier.
                    return Some(t);
                }
                let mut best = f64::INFINITY;
                for hit in [
                    ray_sphere(&d, &c.a.coords, c.radius_m),
                    ray_sphere(&d, &c.b.coords, c.radius_m),
                    body.map(|(t, _)| t),
                ]
                .into_iter()
                .flatten()
                {
                    best = best.min(hit);
                }
                best.is_finite().then_some(best)
            }
        }
    }

    /// Exact image-plane bounding box of the primitive (camera frame), clipped to the image.
    ///
    /// The whole image if the primitive reaches the plane z = `near_m`; `None` if it lies
    /// entirely behind the camera (z ≤ 0 everywhere) or projects entirely outside the image.
    /// A capsule is the convex hull of its end spheres, and a perspective projection of
    /// points in front of the camera maps convex hulls to convex hulls, so its box is the
    /// union of the end spheres' boxes.
    pub fn image_window(&self, camera: &Camera, near_m: f64) -> Option<PixelWindow> {
        match self {
            Primitive::Sphere(s) => sphere_window(camera, &s.center, s.radius_m, near_m),
            Primitive::Capsule(c) => {
                // A capsule reaching the near plane covers the whole image (its end spheres'
                // boxes are unbounded there), otherwise it is the union of their extents,
                // clipped only at the end (one end can project off the image while the
                // segment crosses it).
                let lowest = c.a.z.min(c.b.z) - c.radius_m;
                let highest = c.a.z.max(c.b.z) + c.radius_m;
                if !(highest > 0.0) {
                    return None;
                }
                if lowest <= near_m.max(0.0) {
                    return Some(PixelWindow {
                        u_min: 0,
                        u_max: camera.width() - 1,
                        v_min: 0,
                        v_max: camera.height() - 1,
                    });
                }
                let ea = sphere_extent(camera, &c.a, c.radius_m, near_m)?;
                let eb = sphere_extent(camera, &c.b, c.radius_m, near_m)?;
                clip_extent(camera, ea.union(&eb))
            }
        }
    }
}

/// Smallest positive root t of |t·d − c|² = r², i.e. the planar depth of the first hit.
fn ray_sphere(d: &Vector3<f64>, c: &Vector3<f64>, r: f64) -> Option<f64> {
    let a = d.norm_squared();
    let b = d.dot(c);
    let cc = c.norm_squared() - r * r;
    let disc = b * b - a * cc;
    if !(disc >= 0.0) {
        return None;
    }
    let sq = disc.sqrt();
    let t0 = (b - sq) / a;
    let t1 = (b + sq) / a;
    if t0 > 0.0 {
        Some(t0)
    } else if t1 > 0.0 {
        Some(t1)
    } else {
        None
    }
}

/// First positive hit of the ray with the capsule's cylindrical side (axial parameter in
/// [0, L]); the caps are covered by the end spheres. The flag is true when the hit is the
/// ray's entry into the infinite cylinder (the first root), i.e. the capsule's first hit.
fn ray_cylinder_body(d: &Vector3<f64>, c: &Capsule) -> Option<(f64, bool)> {
    let axis = c.b - c.a;
    let len = axis.norm();
    if !(len > 1e-12) {
        return None;
    }
    let w = axis / len;
    let m = -c.a.coords; // ray origin (camera centre) minus a
    let d_perp = d - w * d.dot(&w);
    let m_perp = m - w * m.dot(&w);
    let qa = d_perp.norm_squared();
    if !(qa > 1e-18) {
        return None; // ray parallel to the axis: only the caps can be hit
    }
    let qb = m_perp.dot(&d_perp);
    let qc = m_perp.norm_squared() - c.radius_m * c.radius_m;
    let disc = qb * qb - qa * qc;
    if !(disc >= 0.0) {
        return None;
    }
    let sq = disc.sqrt();
    for (t, entry) in [((-qb - sq) / qa, true), ((-qb + sq) / qa, false)] {
        if t > 0.0 {
            let s = (m + d * t).dot(&w);
            if (0.0..=len).contains(&s) {
                return Some((t, entry));
            }
        }
    }
    None
}

/// Unclipped pixel-coordinate extent (u_lo, u_hi, v_lo, v_hi) of a projected sphere.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Extent {
    pub(crate) u_lo: f64,
    pub(crate) u_hi: f64,
    pub(crate) v_lo: f64,
    pub(crate) v_hi: f64,
}

impl Extent {
    pub(crate) fn union(&self, o: &Extent) -> Extent {
        Extent {
            u_lo: self.u_lo.min(o.u_lo),
            u_hi: self.u_hi.max(o.u_hi),
            v_lo: self.v_lo.min(o.v_lo),
            v_hi: self.v_hi.max(o.v_hi),
        }
    }
}

/// Range of the slope k = x/z over a sphere (centre (c_x, c_z), radius r, c_z > r) in the
/// x–z plane: the planes x = k·z tangent to the sphere satisfy
/// (c_x − k·c_z)² = r²·(1 + k²).
fn slope_range(c_x: f64, c_z: f64, r: f64) -> (f64, f64) {
    let a = c_z * c_z - r * r;
    let root = (c_x * c_x + c_z * c_z - r * r).max(0.0).sqrt();
    let k0 = (c_x * c_z - r * root) / a;
    let k1 = (c_x * c_z + r * root) / a;
    (k0.min(k1), k0.max(k1))
}

/// Sub-pixel extent of a sphere's projection, or the whole image (as an infinite extent) if
/// it reaches the near plane; `None` if it is entirely behind the camera or not finite.
pub(crate) fn sphere_extent(
    camera: &Camera,
    center: &Point3<f64>,
    r: f64,
    near_m: f64,
) -> Option<Extent> {
    if !(center.coords.iter().all(|x| x.is_finite()) && r.is_finite()) {
        return None;
    }
    if center.z + r <= 0.0 {
        return None;
    }
    if center.z - r <= near_m.max(0.0) {
        return Some(Extent {
            u_lo: f64::NEG_INFINITY,
            u_hi: f64::INFINITY,
            v_lo: f64::NEG_INFINITY,
            v_hi: f64::INFINITY,
        });
    }
    let k = camera.intrinsics();
    let (x0, x1) = slope_range(center.x, center.z, r);
    let (y0, y1) = slope_range(center.y, center.z, r);
    Some(Extent {
        u_lo: k.fx * x0 + k.cx,
        u_hi: k.fx * x1 + k.cx,
        v_lo: k.fy * y0 + k.cy,
        v_hi: k.fy * y1 + k.cy,
    })
}

/// Integer pixel window of an extent; pixel centres are at integer coordinates. A small
/// tolerance widens the box so rounding never drops a pixel on its edge.
pub(crate) fn clip_extent(camera: &Camera, e: Extent) -> Option<PixelWindow> {
    const TOL_PX: f64 = 1e-6;
    let k = camera.intrinsics();
    let w = f64::from(k.width) - 1.0;
    let h = f64::from(k.height) - 1.0;
    let u0 = (e.u_lo - TOL_PX).ceil().max(0.0);
    let u1 = (e.u_hi + TOL_PX).floor().min(w);
    let v0 = (e.v_lo - TOL_PX).ceil().max(0.0);
    let v1 = (e.v_hi + TOL_PX).floor().min(h);
    if !(u0 <= u1 && v0 <= v1) {
        return None;
    }
    // The four values are integral and within [0, width-1] / [0, height-1] here.
    Some(PixelWindow {
        u_min: u0 as u32,
        u_max: u1 as u32,
        v_min: v0 as u32,
        v_max: v1 as u32,
    })
}

/// Exact window of the sphere (centre, radius r), clipped; see [`Primitive::image_window`].
pub(crate) fn sphere_window(
    camera: &Camera,
    center: &Point3<f64>,
    r: f64,
    near_m: f64,
) -> Option<PixelWindow> {
    clip_extent(camera, sphere_extent(camera, center, r, near_m)?)
}

/// The rays t·(x, y, 1) of an image row (y = (v − cy)/fy) that pass within `reach` of the
/// point `p` (camera frame, metres), with the per-ball terms computed once.
///
/// For d = (x, y, 1) the line distance from P is at most R iff
/// (‖P‖² − R²)(x² + y² + 1) − (P·d)² ≤ 0, a quadratic a·x² + 2b·x + c ≤ 0 with
/// a = P_y² + P_z² − R² > 0 while the ball lies in front of the plane z = `near_m` (then only
/// the forward half of the line can meet it). A ball reaching that plane is `whole`: treat
/// every ray as meeting it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BallRows {
    pub(crate) whole: bool,
    p: [f64; 3],
    /// ‖P‖² − R², m²; a = P_y² + P_z² − R² and 1/a.
    p2_minus_r2: f64,
    a: f64,
    inv_a: f64,
}

impl BallRows {
    /// A placeholder, overwritten before use.
    pub(crate) const EMPTY: BallRows = BallRows {
        whole: false,
        p: [0.0, 0.0, 1.0],
        p2_minus_r2: 1.0,
        a: 1.0,
        inv_a: 1.0,
    };

    pub(crate) fn new(p: [f64; 3], reach: f64, near_m: f64) -> BallRows {
        let r2 = reach * reach;
        let a = p[1] * p[1] + p[2] * p[2] - r2;
        BallRows {
            whole: !(p[2] - reach > near_m),
            p,
            p2_minus_r2: p[0] * p[0] + p[1] * p[1] + p[2] * p[2] - r2,
            a,
            inv_a: 1.0 / a,
        }
    }

    /// The ray-factor interval [x_lo, x_hi] of the row with ray factor `y`, and whether the
    /// row meets the ball (the interval is meaningless when it does not, and for a `whole`
    /// ball). Branch-free, so a batch of rows vectorises.
    #[inline(always)]
    pub(crate) fn x_range(&self, y: f64) -> (f64, f64, bool) {
        let p = &self.p;
        let kk = p[1] * y + p[2];
        let b = -p[0] * kk;
        let c = self.p2_minus_r2 * (y * y + 1.0) - kk * kk;
        let disc = b * b - self.a * c;
        let sq = (if disc > 0.0 { disc } else { 0.0 }).sqrt();
        ((-b - sq) * self.inv_a, (-b + sq) * self.inv_a, disc >= 0.0)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use proptest::prelude::*;

    /// The capsule's first hit as the minimum over both end spheres and the side, with no
    /// shortcut: the definition the side-entry exit of `ray_hit_depth` must agree with.
    fn min_of_parts(c: &Capsule, xf: f64, yf: f64) -> Option<f64> {
        let d = Vector3::new(xf, yf, 1.0);
        [
            ray_sphere(&d, &c.a.coords, c.radius_m),
            ray_sphere(&d, &c.b.coords, c.radius_m),
            ray_cylinder_body(&d, c).map(|(t, _)| t),
        ]
        .into_iter()
        .flatten()
        .reduce(f64::min)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Entering through the side returns the side hit at once; that is the minimum over
        /// the capsule's parts (to rounding), and it misses exactly when they all do.
        #[test]
        fn capsule_side_entry_is_the_first_hit(
            a in prop::array::uniform3(-1.0..1.0f64), b in prop::array::uniform3(-1.0..1.0f64),
            z in 0.3..3.0f64, r in 0.02..0.4f64,
            rays in prop::collection::vec((-0.8..0.8f64, -0.6..0.6f64), 200),
        ) {
            let c = Capsule {
                a: Point3::new(a[0], a[1], a[2] + z),
                b: Point3::new(b[0], b[1], b[2] + z),
                radius_m: r,
            };
            let prim = Primitive::Capsule(c);
            for (xf, yf) in rays {
                let got = prim.ray_hit_depth(xf, yf);
                let want = min_of_parts(&c, xf, yf);
                match (got, want) {
                    (Some(g), Some(w)) => prop_assert!((g - w).abs() <= 1e-12 * w.abs().max(1.0),
                        "ray ({xf}, {yf}): {g} vs {w}"),
                    (g, w) => prop_assert_eq!(g, w),
                }
            }
        }
    }
}
