//! Scene solids the simulator adds to ca-depth's spheres and capsules: half-spaces (floor,
//! walls) and oriented boxes (the table), with their ray casts, image windows and exact
//! distances to robot primitives.

use ca_depth::{Camera, PixelWindow, Primitive};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

/// A solid half-space {p : n·(p − p0) ≤ 0}; `normal` is unit and points into free space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpace {
    /// A point on the boundary plane, metres (frame of the owner).
    pub point: Point3<f64>,
    /// Unit outward normal (same frame).
    pub normal: Vector3<f64>,
}

/// A solid oriented box: `frame_from_box` maps box coordinates (centred, axis-aligned)
/// into the owner's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientedBox {
    /// Pose of the box centre, metres.
    pub frame_from_box: Isometry3<f64>,
    /// Half edge lengths along the box axes, metres.
    pub half_extents_m: Vector3<f64>,
}

/// One static scene solid.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneShape {
    /// Floor or wall.
    HalfSpace(HalfSpace),
    /// Table or other box.
    Box(OrientedBox),
    /// Sphere or capsule.
    Primitive(Primitive),
}

impl HalfSpace {
    /// Signed distance of a point, metres (negative inside the solid).
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&(p - self.point))
    }

    /// This half-space expressed in frame B.
    pub fn transformed(&self, b_from_a: &Isometry3<f64>) -> Self {
        Self {
            point: b_from_a * self.point,
            normal: b_from_a.rotation * self.normal,
        }
    }

    /// Planar depth z of the ray through (xf, yf, 1) from the camera origin hitting the
    /// boundary plane (camera frame), or `None` if parallel or behind the camera.
    pub fn ray_hit_depth(&self, xf: f64, yf: f64) -> Option<f64> {
        let denom = self.normal.x * xf + self.normal.y * yf + self.normal.z;
        let t = self.normal.dot(&self.point.coords) / denom;
        (t.is_finite() && t > 0.0).then_some(t)
    }
}

impl OrientedBox {
    /// Signed distance of a point, metres (negative inside): the exact Euclidean distance
    /// outside, minus the distance to the nearest face inside.
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        let local = self.frame_from_box.inverse_transform_point(p);
        let q = local.coords.abs() - self.half_extents_m;
        let outside = q.map(|c| c.max(0.0)).norm();
        let inside = q.x.max(q.y).max(q.z).min(0.0);
        outside + inside
    }

    /// This box expressed in frame B.
    pub fn transformed(&self, b_from_a: &Isometry3<f64>) -> Self {
        Self {
            frame_from_box: b_from_a * self.frame_from_box,
            half_extents_m: self.half_extents_m,
        }
    }

    /// The eight corners in the owner's frame.
    pub fn corners(&self) -> [Point3<f64>; 8] {
        let h = self.half_extents_m;
        std::array::from_fn(|i| {
            let sx = if i & 1 == 0 { -h.x } else { h.x };
            let sy = if i & 2 == 0 { -h.y } else { h.y };
            let sz = if i & 4 == 0 { -h.z } else { h.z };
            self.frame_from_box * Point3::new(sx, sy, sz)
        })
    }

    /// Planar depth z of the first surface hit of the ray through (xf, yf, 1) from the camera
    /// origin (box in the camera frame), by the slab method. If the camera is inside the box
    /// the inner wall is returned (a box used as a room stays visible).
    pub fn ray_hit_depth(&self, xf: f64, yf: f64) -> Option<f64> {
        let rot = &self.frame_from_box.rotation;
        let origin = rot.inverse_transform_vector(&-self.frame_from_box.translation.vector);
        let dir = rot.inverse_transform_vector(&Vector3::new(xf, yf, 1.0));
        self.slab_hit(&origin, &dir)
    }

    /// Slab test in box coordinates: ray origin + t·dir (both in the box frame), first
    /// surface hit t > 0 (the exit if the origin is inside).
    pub(crate) fn slab_hit(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<f64> {
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        for k in 0..3 {
            let h = self.half_extents_m[k];
            if dir[k].abs() < 1e-300 {
                if origin[k].abs() > h {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / dir[k];
            let t0 = (-h - origin[k]) * inv;
            let t1 = (h - origin[k]) * inv;
            t_near = t_near.max(t0.min(t1));
            t_far = t_far.min(t0.max(t1));
        }
        if t_near > t_far || t_far <= 0.0 {
            return None;
        }
        Some(if t_near > 0.0 { t_near } else { t_far })
    }

    /// Image-plane bounding box (camera frame): the bounding box of the projected corners
    /// when all lie in front of `near_m` (exact, the projection of a convex hull is the hull
    /// of the projected corners); the whole image when the box reaches the camera plane;
    /// `None` if it lies entirely behind the camera or off the image.
    pub fn image_window(&self, camera: &Camera, near_m: f64) -> Option<PixelWindow> {
        let corners = self.corners();
        if corners.iter().all(|c| c.z <= 0.0) {
            return None;
        }
        let k = camera.intrinsics();
        if corners.iter().any(|c| c.z <= near_m) {
            return Some(full_window(k.width, k.height));
        }
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for c in &corners {
            let u = k.fx * c.x / c.z + k.cx;
            let v = k.fy * c.y / c.z + k.cy;
            u0 = u0.min(u);
            u1 = u1.max(u);
            v0 = v0.min(v);
            v1 = v1.max(v);
        }
        clip_window(u0, u1, v0, v1, k.width, k.height)
    }
}

/// The whole image as a window.
pub(crate) fn full_window(width: u32, height: u32) -> PixelWindow {
    PixelWindow {
        u_min: 0,
        u_max: width.saturating_sub(1),
        v_min: 0,
        v_max: height.saturating_sub(1),
    }
}

/// Pixels whose centres lie in [u0, u1] × [v0, v1], or `None` if none do.
pub(crate) fn clip_window(
    u0: f64,
    u1: f64,
    v0: f64,
    v1: f64,
    width: u32,
    height: u32,
) -> Option<PixelWindow> {
    let w = f64::from(width) - 1.0;
    let h = f64::from(height) - 1.0;
    let (a, b) = (u0.ceil().max(0.0), u1.floor().min(w));
    let (c, d) = (v0.ceil().max(0.0), v1.floor().min(h));
    (a <= b && c <= d).then_some(PixelWindow {
        u_min: a as u32,
        u_max: b as u32,
        v_min: c as u32,
        v_max: d as u32,
    })
}

/// Core segment and radius of a sphere (degenerate segment) or capsule, metres.
pub(crate) fn segment_of(p: &Primitive) -> (Point3<f64>, Point3<f64>, f64) {
    match p {
        Primitive::Sphere(s) => (s.center, s.center, s.radius_m),
        Primitive::Capsule(c) => (c.a, c.b, c.radius_m),
    }
}

/// Squared distance between segments p0–p1 and q0–q1 (exact): the minimum over the unit
/// square of a convex quadratic is the interior critical point if it lies inside, otherwise
/// on an edge, where the 1-D minimum is the clamped projection.
pub(crate) fn segment_segment_distance_sq(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> f64 {
    segment_segment_closest(p0, p1, q0, q1).2
}

/// The closest pair of segments p0–p1 and q0–q1: parameters (s, t) of p0 + s·(p1 − p0) and
/// q0 + t·(q1 − q0), both in [0, 1], and the squared distance (the method of
/// [`segment_segment_distance_sq`]).
pub(crate) fn segment_segment_closest(
    p0: &Point3<f64>,
    p1: &Point3<f64>,
    q0: &Point3<f64>,
    q1: &Point3<f64>,
) -> (f64, f64, f64) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let (a, e, b) = (d1.norm_squared(), d2.norm_squared(), d1.dot(&d2));
    let (c, f) = (d1.dot(&r), d2.dot(&r));
    let dist_sq = |s: f64, t: f64| (r + d1 * s - d2 * t).norm_squared();
    // Edge candidates: t fixed at 0 or 1 → s = clamp(−(c − b·t)/a); s fixed → t = clamp((f + b·s)/e).
    let s_for = |t: f64| {
        if a > 0.0 {
            ((b * t - c) / a).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    let t_for = |s: f64| {
        if e > 0.0 {
            ((f + b * s) / e).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    let mut best = (0.0, 0.0, f64::INFINITY);
    let mut consider = |s: f64, t: f64| {
        let d = dist_sq(s, t);
        if d < best.2 {
            best = (s, t, d);
        }
    };
    for t in [0.0, 1.0] {
        consider(s_for(t), t);
    }
    for s in [0.0, 1.0] {
        consider(s, t_for(s));
    }
    let denom = a * e - b * b;
    if denom > 1e-12 * a * e {
        let s = (b * f - c * e) / denom;
        let t = (a * f - b * c) / denom;
        if (0.0..=1.0).contains(&s) && (0.0..=1.0).contains(&t) {
            consider(s, t);
        }
    }
    best
}

/// Minimum over t ∈ [0, 1] of a convex function by golden-section search (to ~1e-12 in t).
pub(crate) fn minimize_convex_01(f: impl Fn(f64) -> f64) -> f64 {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    let mut x1 = hi - INV_PHI * (hi - lo);
    let mut x2 = lo + INV_PHI * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - INV_PHI * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + INV_PHI * (hi - lo);
            f2 = f(x2);
        }
    }
    f1.min(f2).min(f(0.0)).min(f(1.0))
}

/// Signed distance between a robot primitive (sphere or capsule) and a scene solid, metres;
/// negative = penetration (for half-spaces and boxes: the minimum signed distance of the
/// primitive's core segment, minus its radius).
pub fn distance_primitive_shape(robot: &Primitive, shape: &SceneShape) -> f64 {
    let (a, b, r) = segment_of(robot);
    match shape {
        SceneShape::HalfSpace(h) => h.signed_distance(&a).min(h.signed_distance(&b)) - r,
        SceneShape::Box(bx) => minimize_convex_01(|t| bx.signed_distance(&(a + (b - a) * t))) - r,
        SceneShape::Primitive(p) => distance_primitive_primitive(robot, p),
    }
}

/// How far the lower bounds of [`BoundingBall`] stay below the exact distances, m: far above
/// their rounding (≈ 1e-15 m at the scene's metre scale), far below any distance that
/// matters. A pair whose bound exceeds the best distance so far cannot improve it, so the
/// ground truth skips it and still finds the same minimum bit for bit.
const BOUND_SLACK_M: f64 = 1e-9;

/// A ball holding a sphere or capsule: its core segment's midpoint, half length plus radius.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BoundingBall {
    center: Point3<f64>,
    radius_m: f64,
}

impl BoundingBall {
    /// The ball of `p` (world frame, as `p`).
    pub(crate) fn of(p: &Primitive) -> Self {
        let (a, b, r) = segment_of(p);
        Self {
            center: nalgebra::center(&a, &b),
            radius_m: 0.5 * (b - a).norm() + r,
        }
    }

    /// A lower bound of [`distance_primitive_primitive`] between primitives inside `self`
    /// and `other` (triangle inequality), less [`BOUND_SLACK_M`], m.
    pub(crate) fn distance_lower_bound(&self, other: &Self) -> f64 {
        (self.center - other.center).norm() - self.radius_m - other.radius_m - BOUND_SLACK_M
    }

    /// A lower bound of [`distance_primitive_shape`] to the box `bx` of a primitive inside
    /// `self`, less [`BOUND_SLACK_M`], m: the box's signed distance is 1-Lipschitz.
    pub(crate) fn box_distance_lower_bound(&self, bx: &OrientedBox) -> f64 {
        bx.signed_distance(&self.center) - self.radius_m - BOUND_SLACK_M
    }
}

/// Signed surface distance between two spheres/capsules, metres (negative = overlap).
pub fn distance_primitive_primitive(p: &Primitive, q: &Primitive) -> f64 {
    let (p0, p1, rp) = segment_of(p);
    let (q0, q1, rq) = segment_of(q);
    segment_segment_distance_sq(&p0, &p1, &q0, &q1).sqrt() - rp - rq
}

/// `SceneShape` helpers shared by the renderer and the ground truth.
impl SceneShape {
    /// The shape in frame B.
    pub fn transformed(&self, b_from_a: &Isometry3<f64>) -> Self {
        match self {
            Self::HalfSpace(h) => Self::HalfSpace(h.transformed(b_from_a)),
            Self::Box(b) => Self::Box(b.transformed(b_from_a)),
            Self::Primitive(p) => Self::Primitive(p.transformed(b_from_a)),
        }
    }

    /// Planar depth of the first hit of the ray through (xf, yf, 1), camera frame.
    pub fn ray_hit_depth(&self, xf: f64, yf: f64) -> Option<f64> {
        match self {
            Self::HalfSpace(h) => h.ray_hit_depth(xf, yf),
            Self::Box(b) => b.ray_hit_depth(xf, yf),
            Self::Primitive(p) => p.ray_hit_depth(xf, yf),
        }
    }

    /// Pixels that can see the shape (camera frame); half-spaces cover the whole image.
    pub fn image_window(&self, camera: &Camera, near_m: f64) -> Option<PixelWindow> {
        let k = camera.intrinsics();
        match self {
            Self::HalfSpace(_) => Some(full_window(k.width, k.height)),
            Self::Box(b) => b.image_window(camera, near_m),
            Self::Primitive(p) => p.image_window(camera, near_m),
        }
    }
}

/// An identity-rotation box helper for tests and configs.
pub(crate) fn oriented_box(center: Point3<f64>, rpy: [f64; 3], size: [f64; 3]) -> OrientedBox {
    OrientedBox {
        frame_from_box: Isometry3::from_parts(
            center.coords.into(),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        ),
        half_extents_m: Vector3::from(size) * 0.5,
    }
}
