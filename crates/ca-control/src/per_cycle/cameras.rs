//! The per-cycle update with several cameras: every point at the measured pose under the
//! clearing rule ([`ca_depth::MultiCandidateSet`]), against each camera's latest frame with
//! the clearing flags of the package's frame (the ages the per-frame result used). A point
//! the set does not cover (moved beyond a camera's margin, a sphere behind a camera's
//! plane, a failed extraction) keeps its last exact result, as with one camera.

use ca_depth::{Coverage, MultiPointDistance, WorldSphere};
use nalgebra::{Point3, Vector3};

use super::PerCycle;
use crate::perception::{PerceptionResult, MAX_POINTS};

impl PerCycle {
    /// [`PerCycle::update`]'s evaluation with several cameras (the package is due and
    /// `latest`'s); true if every point was evaluated at this pose.
    pub(super) fn update_cameras(
        &mut self,
        now_ns: u64,
        q_rad: &[f64; 7],
        latest: &mut PerceptionResult,
    ) -> bool {
        self.chain.forward(q_rad, &mut self.poses);
        self.points
            .positions_in_world(&self.poses, &mut self.centers_in_world);
        // Every control point, as perception hands them to the kernel.
        let n = self.points.len().min(MAX_POINTS);
        let mut spheres = [WorldSphere::default(); MAX_POINTS];
        for (i, s) in spheres.iter_mut().enumerate().take(n) {
            *s = WorldSphere {
                center_in_world_m: self.centers_in_world[i].coords.into(),
                radius_m: self.points.radius_m(i),
            };
        }
        let spheres = &spheres[..n];
        let Some(multi) = self.current.multi.as_deref() else {
            return false;
        };
        if !multi.all_visible(spheres) {
            return false;
        }
        let count = latest.count.min(n);
        let mut all = true;
        for (i, sphere) in spheres.iter().enumerate().take(count) {
            if let Some((_, result)) = self.evaluated_world[i].filter(|e| same_world(&e.0, sphere))
            {
                latest.points[i] = result;
                self.pose_ns[i] = now_ns;
                continue;
            }
            self.evaluated_world[i] = None;
            let mut d = MultiPointDistance::default();
            let exact = multi.evaluate(spheres, i, &mut d) == Coverage::Exact;
            let seen = d.min_distance_m.map(|m| {
                let closest = Point3::from(d.closest_point_in_world_m);
                (
                    m,
                    closest,
                    Vector3::from(d.repulsive_in_world_m_s),
                    d.pixels_in_range,
                )
            });
            if exact && self.store(i, seen, latest) {
                self.pose_ns[i] = now_ns;
                self.evaluated_world[i] = Some((*sphere, latest.points[i]));
            } else {
                all = false;
            }
        }
        self.updates += u64::from(all);
        all
    }
}

/// Whether two world spheres are the same bit for bit (so their results are, the other
/// spheres' visibility being checked every cycle).
fn same_world(a: &WorldSphere, b: &WorldSphere) -> bool {
    a.radius_m.to_bits() == b.radius_m.to_bits()
        && a.center_in_world_m
            .iter()
            .zip(&b.center_in_world_m)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}
