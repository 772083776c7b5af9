//! The per-cycle update with several cameras: every point at the measured pose under the
//! clearing rule ([`ca_depth::MultiCandidateSet`]), against each camera's latest frame with
//! the clearing flags of the package's frame (the ages the per-frame result used). A point
//! the set does not cover (moved beyond a camera's margin, a sphere behind a camera's
//! plane, a failed extraction) keeps its last exact result, as with one camera.
//!
//! The points take turns (`perception.multi_camera_distance_rate_hz`, default 100 Hz): each
//! update evaluates the next ⌈n·rate/update rate⌉ of them, the others keep their last
//! result (and their pose ages). All of them every cycle can cost more than the 1 ms cycle
//! where obstacles crowd in front of the arm (README, "Several cameras").

use ca_depth::{Coverage, MultiPointDistance, WorldSphere};
use nalgebra::{Point3, Vector3};

use super::PerCycle;
use crate::perception::{PerceptionResult, MAX_POINTS};

impl PerCycle {
    /// [`PerCycle::update`]'s evaluation with several cameras (the package is due and
    /// `latest`'s): this update's turn of points; true if every one of them was evaluated
    /// at this pose.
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
        let turn = self.points_per_update(count);
        if turn == 0 {
            return false;
        }
        let first = self.next_point % count;
        self.next_point = (first + turn) % count;
        let mut all = true;
        for i in (first..first + turn).map(|j| j % count) {
            let sphere = &spheres[i];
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

    /// How many of `count` points one update evaluates: each at `multi_rate_hz`, the
    /// updates coming every `every` cycles (0: none, or with no point).
    fn points_per_update(&self, count: usize) -> usize {
        if count == 0 || self.multi_rate_hz.is_nan() || self.multi_rate_hz <= 0.0 {
            return 0;
        }
        let share = self.multi_rate_hz * self.every as f64 / self.control_rate_hz;
        let turn = (share.min(1.0) * count as f64).ceil() as usize;
        turn.clamp(1, count)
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::settings::Settings;

    /// Hand-computed turns: 10 points at 1 kHz updates, 100 Hz each → 1 per update; 250 Hz
    /// → 3 (⌈2.5⌉); at the update rate or above → all; updates every 4th cycle (250 Hz) at
    /// 100 Hz each → 4 (⌈10·0.4⌉); 0 Hz → none.
    #[test]
    fn points_take_turns_at_the_several_camera_rate() {
        let turn = |distance_hz: f64, multi_hz: f64, count: usize| {
            let mut s = Settings::new([0.0; 7], 1_000_000, 33_000_000);
            s.perception.distance_rate_hz = distance_hz;
            s.perception.multi_camera_distance_rate_hz = multi_hz;
            let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/lwr4.urdf");
            let chain = ca_kin::Chain::from_urdf_path(urdf.as_ref()).unwrap();
            let points = crate::perception::control_points(&s.perception, &chain).unwrap();
            PerCycle::new(&s, &chain, &points).points_per_update(count)
        };
        assert_eq!(turn(1000.0, 100.0, 10), 1);
        assert_eq!(turn(1000.0, 250.0, 10), 3);
        assert_eq!(turn(1000.0, 1000.0, 10), 10);
        assert_eq!(turn(1000.0, 5000.0, 10), 10);
        assert_eq!(turn(250.0, 100.0, 10), 4);
        assert_eq!(turn(1000.0, 0.0, 10), 0);
        assert_eq!(turn(1000.0, 100.0, 0), 0);
    }
}
