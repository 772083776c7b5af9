//! The link surface a control sphere stands for, as SSM sees it (issue 18).
//!
//! SSM bounds the velocity of material points toward the obstacle. A control sphere's
//! centre is not enough: where the centre sits on joint axes (the shoulder sphere on A1/A2)
//! it stands still while the link around it turns, and the link surface the sphere covers
//! approaches the person. So each sphere also bounds its witness: the point of its link's
//! axis (link z, the capsule axis of `models/lwr4.urdf`), within one radius of the centre,
//! closest to the perceived obstacle point; the closest surface point of the link capsule
//! lies radially off it, and that radial offset r·n̂ adds ω × r·n̂, which has no component
//! along n̂. A point Jacobian is affine in the point on a link, so the witness's is
//! interpolated between the centre's and the axis end's.
//!
//! Per cycle: no allocation, no panic.

use ca_kin::{Chain, ControlPoints, LinkPoses, Matrix3x7};
use nalgebra::{Point3, Vector3};

use crate::perception::MAX_POINTS;

/// Every control sphere's link axis and the Jacobian of its end, this cycle.
#[derive(Debug, Clone)]
pub struct SphereExtent {
    axis: [Vector3<f64>; MAX_POINTS],
    radius_m: [f64; MAX_POINTS],
    end: [Matrix3x7<f64>; MAX_POINTS],
    n: usize,
}

impl Default for SphereExtent {
    fn default() -> Self {
        Self {
            axis: [Vector3::zeros(); MAX_POINTS],
            radius_m: [0.0; MAX_POINTS],
            end: [Matrix3x7::zeros(); MAX_POINTS],
            n: 0,
        }
    }
}

impl SphereExtent {
    /// Link axes (world, unit) and the Jacobians (world frame, m/rad) of the points one
    /// radius along +link z from every sphere centre at `poses`.
    pub fn update(&mut self, chain: &Chain, poses: &LinkPoses, points: &ControlPoints) {
        self.n = points.len().min(MAX_POINTS);
        for i in 0..self.n {
            let (link, centre, r) = (points.link(i), points.offset(i), points.radius_m(i));
            self.axis[i] = poses.world_from_link(link).rotation * Vector3::z();
            self.radius_m[i] = r;
            self.end[i] = chain.point_jacobian(poses, link, &(centre + Vector3::z() * r));
        }
    }

    /// The Jacobian of point `i`'s witness for the obstacle point `obstacle` given its
    /// centre `centre` and the centre's Jacobian `at_centre` (that one if unknown).
    pub fn witness(
        &self,
        i: usize,
        centre: &Point3<f64>,
        at_centre: &Matrix3x7<f64>,
        obstacle: &Point3<f64>,
    ) -> Matrix3x7<f64> {
        let r = self.radius_m.get(i).copied().unwrap_or(0.0);
        if i >= self.n || r.is_nan() || r <= 0.0 {
            return *at_centre;
        }
        let t = (obstacle - centre).dot(&self.axis[i]).clamp(-r, r);
        if !t.is_finite() {
            return *at_centre;
        }
        at_centre + (self.end[i] - at_centre) * (t / r)
    }
}
