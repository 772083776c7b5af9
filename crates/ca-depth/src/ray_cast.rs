//! A primitive prepared for casting many camera rays, row by row (the self-filter's and the
//! simulator renderer's inner loops): [`Primitive::ray_hit_depth`] with its per-primitive and
//! per-row work hoisted.
//!
//! Every per-pixel value is computed with the same `f64` operations in the same order as
//! `Primitive::ray_hit_depth` (nalgebra's 3-vector dot product is (a₀b₀ + a₁b₁) + a₂b₂, its
//! scalar division is per component, and Rust never contracts to FMA), so the depths are
//! bit-identical; the tests below check that on random and degenerate rays.

use crate::geometry::Primitive;

/// A sphere for [`RayCaster`]: centre (camera frame, metres) and ‖c‖² − r², m².
#[derive(Debug, Clone, Copy)]
struct Ball {
    c: [f64; 3],
    cc: f64,
}

impl Ball {
    fn new(c: [f64; 3], r: f64) -> Ball {
        Ball {
            c,
            cc: (c[0] * c[0] + c[1] * c[1]) + c[2] * c[2] - r * r,
        }
    }

    /// First positive hit of the ray (x, y, 1), +inf for a miss; `dd` = ‖d‖², `yc` = y·c_y.
    /// Both roots are always computed and chosen with selects (no branches, so loops over
    /// it vectorise); a negative discriminant's NaN roots are masked.
    #[inline(always)]
    fn hit(&self, x: f64, dd: f64, yc: f64) -> f64 {
        let b = (x * self.c[0] + yc) + self.c[2];
        let disc = b * b - dd * self.cc;
        let sq = disc.sqrt();
        let t0 = (b - sq) / dd;
        let t1 = (b + sq) / dd;
        let t = if t0 > 0.0 {
            t0
        } else if t1 > 0.0 {
            t1
        } else {
            f64::INFINITY
        };
        if disc >= 0.0 {
            t
        } else {
            f64::INFINITY
        }
    }
}

/// A capsule's cylindrical side for [`RayCaster`] (see `geometry::ray_cylinder_body`).
#[derive(Debug, Clone, Copy)]
struct Body {
    /// Unit axis w, origin minus a (m = −a), m's part orthogonal to w, metres.
    w: [f64; 3],
    m: [f64; 3],
    m_perp: [f64; 3],
    /// ‖m⊥‖² − r², m²; axis length L, metres.
    qc: f64,
    len: f64,
}

impl Body {
    fn new(a: [f64; 3], b: [f64; 3], r: f64) -> Option<Body> {
        let axis = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len = ((axis[0] * axis[0] + axis[1] * axis[1]) + axis[2] * axis[2]).sqrt();
        if !(len > 1e-12) {
            return None;
        }
        let w = [axis[0] / len, axis[1] / len, axis[2] / len];
        let m = [-a[0], -a[1], -a[2]];
        let mw = (m[0] * w[0] + m[1] * w[1]) + m[2] * w[2];
        let m_perp = [m[0] - w[0] * mw, m[1] - w[1] * mw, m[2] - w[2] * mw];
        let qc = (m_perp[0] * m_perp[0] + m_perp[1] * m_perp[1]) + m_perp[2] * m_perp[2] - r * r;
        Some(Body {
            w,
            m,
            m_perp,
            qc,
            len,
        })
    }

    /// First positive hit of the ray (x, y, 1) within the axial range (+inf for a miss) and
    /// whether it is the entry into the infinite cylinder (as `geometry::ray_cylinder_body`);
    /// `yw` = y·w_y. Selects instead of branches.
    #[inline(always)]
    fn hit(&self, x: f64, y: f64, yw: f64) -> (f64, bool) {
        let (w, m, mp) = (&self.w, &self.m, &self.m_perp);
        let dw = (x * w[0] + yw) + w[2];
        let dp = [x - w[0] * dw, y - w[1] * dw, 1.0 - w[2] * dw];
        let qa = (dp[0] * dp[0] + dp[1] * dp[1]) + dp[2] * dp[2];
        let qb = (mp[0] * dp[0] + mp[1] * dp[1]) + mp[2] * dp[2];
        let disc = qb * qb - qa * self.qc;
        let sq = disc.sqrt();
        let on_side = |t: f64| {
            let s = ((m[0] + x * t) * w[0] + (m[1] + y * t) * w[1]) + (m[2] + t) * w[2];
            t > 0.0 && s >= 0.0 && s <= self.len
        };
        let t0 = (-qb - sq) / qa;
        let t1 = (-qb + sq) / qa;
        let valid = qa > 1e-18 && disc >= 0.0;
        let (side0, side1) = (valid && on_side(t0), valid && on_side(t1));
        let t = if side0 {
            t0
        } else if side1 {
            t1
        } else {
            f64::INFINITY
        };
        (t, side0)
    }
}

/// The prepared solid of a [`RayCaster`].
#[derive(Debug, Clone, Copy)]
enum Shape {
    Sphere(Ball),
    Capsule(Ball, Ball, Option<Body>),
}

/// A [`Primitive`] (camera frame, metres) prepared for casting many rays through the camera
/// centre: [`row`](Self::row) fixes an image row, [`RowCaster::hit`] casts one ray of it.
///
/// The depths are bit for bit those of [`Primitive::ray_hit_depth`] (same `f64` operations in
/// the same order, with the per-primitive and per-row terms computed once). Building one does
/// not allocate; it is `Copy`, so it can live in scratch arrays sized once.
///
/// ```
/// use ca_depth::{Primitive, RayCaster, Sphere};
/// use nalgebra::Point3;
///
/// let ball = Primitive::Sphere(Sphere { center: Point3::new(0.0, 0.0, 2.0), radius_m: 0.5 });
/// let caster = RayCaster::new(&ball);
/// let row = caster.row(0.0); // the row through the principal point
/// assert_eq!(row.hit(0.0), Some(1.5)); // the sphere's front, 1.5 m from the camera
/// assert_eq!(row.hit(0.1), ball.ray_hit_depth(0.1, 0.0));
/// assert_eq!(row.hit(1.0), None);
/// ```
#[derive(Debug, Clone, Copy)]
pub struct RayCaster {
    shape: Shape,
}

/// A [`RayCaster`] fixed to one image row: its ray factor y and the row's constants.
#[derive(Debug, Clone, Copy)]
pub struct RowCaster<'a> {
    caster: &'a RayCaster,
    y: f64,
    yy: f64,
    yc0: f64,
    yc1: f64,
    yw: f64,
}

impl RayCaster {
    /// Prepares `prim`, given in the camera optical frame (metres; SPEC §2).
    pub fn new(prim: &Primitive) -> RayCaster {
        let shape = match prim {
            Primitive::Sphere(s) => Shape::Sphere(Ball::new(s.center.coords.into(), s.radius_m)),
            Primitive::Capsule(c) => {
                let (a, b) = (c.a.coords.into(), c.b.coords.into());
                Shape::Capsule(
                    Ball::new(a, c.radius_m),
                    Ball::new(b, c.radius_m),
                    Body::new(a, b, c.radius_m),
                )
            }
        };
        RayCaster { shape }
    }

    /// The caster for the image row whose rays have y factor `yf` = (v − cy)/fy
    /// (dimensionless: rays are t·(xf, yf, 1) in the camera frame).
    pub fn row(&self, yf: f64) -> RowCaster<'_> {
        let y = yf;
        let (yc0, yc1, yw) = match &self.shape {
            Shape::Sphere(s) => (y * s.c[1], 0.0, 0.0),
            Shape::Capsule(a, b, body) => {
                (y * a.c[1], y * b.c[1], body.map_or(0.0, |w| y * w.w[1]))
            }
        };
        RowCaster {
            caster: self,
            y,
            yy: y * y,
            yc0,
            yc1,
            yw,
        }
    }
}

impl RowCaster<'_> {
    /// Casts the rays of consecutive pixels with x ray factors `xs` and calls
    /// `apply(cell, z)` for each `cells[i]` with its [`Self::hit`] depth, +inf for a miss
    /// (metres, bit for bit the same values). The shape is matched once and the loop has no
    /// branches, so it vectorises; `apply` should be a select too.
    #[inline(always)]
    pub fn cast_span(&self, xs: &[f64], cells: &mut [f32], mut apply: impl FnMut(&mut f32, f64)) {
        let pixels = cells.iter_mut().zip(xs);
        match &self.caster.shape {
            Shape::Sphere(s) => {
                for (cell, &x) in pixels {
                    apply(cell, s.hit(x, self.dd(x), self.yc0));
                }
            }
            Shape::Capsule(a, b, None) => {
                for (cell, &x) in pixels {
                    apply(cell, self.capsule(a, b, None, x));
                }
            }
            Shape::Capsule(a, b, Some(body)) => {
                for (cell, &x) in pixels {
                    apply(cell, self.capsule(a, b, Some(body), x));
                }
            }
        }
    }

    /// Bit for bit `Primitive::ray_hit_depth(xf, yf)` for this row's `yf`: the planar depth
    /// z, metres (camera frame), of the first hit with t > 0 of the ray t·(xf, yf, 1), where
    /// `xf` = (u − cx)/fx; `None` if it misses or the primitive lies behind the camera (the
    /// exit point if the camera is inside).
    #[inline]
    pub fn hit(&self, xf: f64) -> Option<f64> {
        let z = match &self.caster.shape {
            Shape::Sphere(s) => s.hit(xf, self.dd(xf), self.yc0),
            Shape::Capsule(a, b, body) => self.capsule(a, b, body.as_ref(), xf),
        };
        z.is_finite().then_some(z)
    }

    /// ‖d‖² of the ray (x, y, 1).
    #[inline(always)]
    fn dd(&self, x: f64) -> f64 {
        (x * x + self.yy) + 1.0
    }

    /// A capsule's first hit (+inf for a miss): the side's if the ray enters through it (as
    /// `ray_hit_depth`), else the nearest of the end spheres and the side.
    #[inline(always)]
    fn capsule(&self, a: &Ball, b: &Ball, body: Option<&Body>, x: f64) -> f64 {
        let dd = self.dd(x);
        let (ts, entry) = body.map_or((f64::INFINITY, false), |c| c.hit(x, self.y, self.yw));
        let ta = a.hit(x, dd, self.yc0);
        let tb = b.hit(x, dd, self.yc1);
        let ends = if ta < tb { ta } else { tb };
        let nearest = if ends < ts { ends } else { ts };
        if entry {
            ts
        } else {
            nearest
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::geometry::{Capsule, Sphere};
    use nalgebra::Point3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_primitive(rng: &mut ChaCha8Rng) -> Primitive {
        let mut p = || {
            Point3::new(
                rng.gen_range(-1.5..1.5),
                rng.gen_range(-1.5..1.5),
                rng.gen_range(-0.5..3.0),
            )
        };
        let (a, b) = (p(), p());
        let kind = rng.gen_range(0..4);
        let radius_m = rng.gen_range(0.0..0.3);
        match kind {
            0 => Primitive::Sphere(Sphere {
                center: a,
                radius_m,
            }),
            // Degenerate (a = b), axis along a ray, and general capsules.
            1 => Primitive::Capsule(Capsule { a, b: a, radius_m }),
            2 => Primitive::Capsule(Capsule {
                a,
                b: Point3::from(a.coords * 1.7),
                radius_m,
            }),
            _ => Primitive::Capsule(Capsule { a, b, radius_m }),
        }
    }

    /// Same bits as `Primitive::ray_hit_depth` for every ray, hit or miss, on random
    /// primitives (including degenerate capsules, capsules along a ray, the camera inside),
    /// one ray at a time (`hit`) and over a span (`cast_span`, +inf for a miss).
    #[test]
    fn row_caster_is_bit_identical_to_ray_hit_depth() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut hits = 0;
        for _ in 0..400 {
            let prim = random_primitive(&mut rng);
            let caster = RayCaster::new(&prim);
            for _ in 0..10 {
                let y = rng.gen_range(-0.8..0.8);
                let row = caster.row(y);
                let xs: Vec<f64> = (0..100).map(|_| rng.gen_range(-1.0..1.0)).collect();
                let mut spans = Vec::new();
                row.cast_span(&xs, &mut vec![0.0f32; xs.len()], |_, z| spans.push(z));
                for (&x, span) in xs.iter().zip(spans) {
                    let want = prim.ray_hit_depth(x, y);
                    let got = row.hit(x);
                    assert_eq!(
                        want.map(f64::to_bits),
                        got.map(f64::to_bits),
                        "{prim:?} ray ({x}, {y})"
                    );
                    let want_span = want.unwrap_or(f64::INFINITY);
                    assert_eq!(
                        want_span.to_bits(),
                        span.to_bits(),
                        "span: {prim:?} ray ({x}, {y})"
                    );
                    hits += usize::from(want.is_some());
                }
            }
        }
        assert!(hits > 10_000, "{hits} hits: too few to be a test");
    }
}
