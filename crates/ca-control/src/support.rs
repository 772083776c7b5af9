//! Support-surface filter: removes the pixels that lie on or below the table top the robot
//! stands on.
//!
//! The paper handles the table as a known fixed obstacle in the null space (elbow/table
//! avoidance, §V) and lets only unknown obstacles repel the end effector; without this
//! filter the table itself would push a tool held within ρ of it. A pixel (u, v) with
//! planar depth d back-projects to world height z(d) = c_z + (R·r)_z·d, where c is the
//! camera centre, R = world_from_camera's rotation and r = ((u − c_x)/f_x, (v − c_y)/f_y, 1)
//! the pixel's ray. For a descending ray ((R·r)_z < 0) the pixel is at or below the plane
//! z = h exactly when d ≥ d*(u, v) = (h − c_z)/(R·r)_z, so the filter is one precomputed
//! threshold per pixel and one comparison per pixel per frame.

use ca_depth::{Camera, DepthFrame, DepthNoise};
use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

/// Per-pixel depth thresholds of the plane z = `height_m` (world).
#[derive(Debug, Clone)]
pub struct SupportFilter {
    threshold_m: Vec<f32>,
    /// Image width, pixels (the row length of `threshold_m`).
    width: usize,
}

impl SupportFilter {
    /// A filter for the plane at world height `height_m` (table top plus a margin). With
    /// `enabled == false` (or a camera below the plane) it removes nothing.
    pub fn new(
        camera: &Camera,
        world_from_camera: &Isometry3<f64>,
        height_m: f64,
        enabled: bool,
    ) -> Self {
        let k = camera.intrinsics();
        let c_z = world_from_camera.translation.vector.z;
        let mut threshold_m = vec![f32::INFINITY; (k.width * k.height) as usize];
        if enabled && c_z > height_m {
            for v in 0..k.height {
                for u in 0..k.width {
                    let r = Vector3::new(
                        (f64::from(u) - k.cx) / k.fx,
                        (f64::from(v) - k.cy) / k.fy,
                        1.0,
                    );
                    let down = (world_from_camera.rotation * r).z;
                    if down < 0.0 {
                        threshold_m[(v * k.width + u) as usize] = ((height_m - c_z) / down) as f32;
                    }
                }
            }
        }
        Self {
            threshold_m,
            width: k.width as usize,
        }
    }

    /// Lets the filter follow the sensor's noise (issue 17): a pixel is also support where
    /// its reading is within `noise`'s bound at `sigmas` standard deviations
    /// ([`DepthNoise::bound_m`]) of the table top's depth on its ray (the table top is world
    /// z = 0, SPEC §2; the plane itself if it is lower). Per pixel the threshold becomes the
    /// nearer of the plane's depth d* and d₀ − bound(d₀); where the plane's margin already
    /// covers the noise the threshold is unchanged, bit for bit. Pixels the plane does not
    /// filter (ascending rays, a disabled filter) stay unfiltered.
    pub fn widen_for_noise(
        &mut self,
        camera: &Camera,
        world_from_camera: &Isometry3<f64>,
        height_m: f64,
        noise: &DepthNoise,
        sigmas: f64,
    ) {
        let k = camera.intrinsics();
        if self.threshold_m.len() != (k.width * k.height) as usize || sigmas <= 0.0 {
            return;
        }
        let c_z = world_from_camera.translation.vector.z;
        let table_z_m = height_m.min(0.0);
        for v in 0..k.height {
            for u in 0..k.width {
                let t = &mut self.threshold_m[(v * k.width + u) as usize];
                if !t.is_finite() {
                    continue;
                }
                let r = Vector3::new(
                    (f64::from(u) - k.cx) / k.fx,
                    (f64::from(v) - k.cy) / k.fy,
                    1.0,
                );
                let down = (world_from_camera.rotation * r).z;
                let table_m = (table_z_m - c_z) / down;
                let widened = (table_m - noise.bound_m(table_m, sigmas)) as f32;
                if widened < *t {
                    // Never 0: that would turn invalid readings into support.
                    *t = widened.max(f32::MIN_POSITIVE);
                }
            }
        }
    }

    /// Removes support pixels of `frame` in place (depth [`ca_depth::REMOVED_M`]) and marks
    /// them `2` in `mask`; returns how many were removed. Frames of another size are left alone (returns 0).
    pub fn apply(&self, frame: &mut DepthFrame, mask: &mut [u8]) -> usize {
        let depth = frame.depth_m_mut();
        if depth.len() != self.threshold_m.len() || mask.len() != depth.len() {
            return 0;
        }
        // Row by row in parallel, with selects instead of branches so each row vectorises.
        // `width` > 0: it comes from a validated `Camera`.
        depth
            .par_chunks_mut(self.width)
            .zip(self.threshold_m.par_chunks(self.width))
            .zip(mask.par_chunks_mut(self.width))
            .map(|((depth, threshold), mask)| {
                let mut removed = 0u32;
                for ((d, t), m) in depth.iter_mut().zip(threshold).zip(mask.iter_mut()) {
                    // Pixels the self-filter removed (+∞) stay robot pixels.
                    let below = *d >= *t && *d < ca_depth::REMOVED_M;
                    *d = if below { ca_depth::REMOVED_M } else { *d };
                    *m = if below { 2 } else { *m };
                    removed = removed.wrapping_add(u32::from(below));
                }
                removed as usize
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use ca_depth::CameraIntrinsics;
    use nalgebra::{Point3, Translation3, UnitQuaternion};

    /// A 64×48 camera 1.2 m up, pitched down about its x axis (optical +z forward).
    fn tilted_camera() -> (Camera, Isometry3<f64>) {
        let camera = Camera::new(CameraIntrinsics {
            width: 64,
            height: 48,
            fx: 57.5,
            fy: 57.5,
            cx: 31.5,
            cy: 23.5,
        })
        .unwrap();
        let pitch = UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2 - 0.5, 0.0, 0.0);
        let world_from_camera = Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.2), pitch);
        (camera, world_from_camera)
    }

    /// Oracle: back-project each pixel explicitly into the world and compare heights.
    #[test]
    fn removes_exactly_the_pixels_below_the_plane() {
        let (camera, world_from_camera) = tilted_camera();
        let filter = SupportFilter::new(&camera, &world_from_camera, 0.0, true);
        let mut frame = DepthFrame::new(64, 48);
        for (i, d) in frame.depth_m_mut().iter_mut().enumerate() {
            *d = 0.5 + (i % 37) as f32 * 0.1;
        }
        let original = frame.clone();
        let mut mask = vec![0u8; 64 * 48];
        filter.apply(&mut frame, &mut mask);
        let mut checked = 0;
        for v in 0..48u32 {
            for u in 0..64u32 {
                let i = (v * 64 + u) as usize;
                let d = f64::from(original.depth_m()[i]);
                let p = world_from_camera * camera.back_project(f64::from(u), f64::from(v), d);
                let below = p.z <= 0.0;
                // Skip pixels within float rounding of the plane.
                if p.z.abs() < 1e-4 {
                    continue;
                }
                checked += 1;
                assert_eq!(
                    frame.depth_m()[i] == ca_depth::REMOVED_M,
                    below,
                    "pixel ({u}, {v}) z = {}",
                    p.z
                );
                assert_eq!(mask[i] == 2, below);
            }
        }
        assert!(checked > 3000);
        let _ = Point3::<f64>::origin();
    }

    /// Issue 17: with a noise bound wider than the plane's margin over the table top
    /// (z = 0), a reading within the bound of the table top's depth on its ray is support
    /// too; oracle: each reading back-projected explicitly, its ray intersected with z = 0.
    /// A bound within the margin leaves the thresholds bit for bit.
    #[test]
    fn widened_for_noise_removes_readings_within_the_bound_of_the_table_top() {
        let (camera, world_from_camera) = tilted_camera();
        let h = 0.01;
        // σ_z = 0.01 m, no quantisation: at 3σ the bound is 0.03 m of depth at any range.
        let noise = DepthNoise {
            sigma_const_m: 0.01,
            sigma_quad_per_m: 0.0,
            sigma_offset_m: 0.0,
            disparity_scale_m: f64::INFINITY,
        };
        let plain = SupportFilter::new(&camera, &world_from_camera, h, true);
        let mut widened = plain.clone();
        widened.widen_for_noise(&camera, &world_from_camera, h, &noise, 3.0);
        // Readings 0–0.08 m in front of the table top (2 m where the ray never meets it).
        let table_depth_m = |u: u32, v: u32| {
            let c = world_from_camera.translation.vector;
            let p = world_from_camera * camera.back_project(f64::from(u), f64::from(v), 1.0);
            let down = p.z - c.z; // world z per metre of planar depth
            (down < 0.0).then(|| -c.z / down)
        };
        let mut frame = DepthFrame::new(64, 48);
        for v in 0..48u32 {
            for u in 0..64u32 {
                let i = (v * 64 + u) as usize;
                frame.depth_m_mut()[i] =
                    table_depth_m(u, v).map_or(2.0, |d0| (d0 - (i % 17) as f64 * 0.005) as f32);
            }
        }
        let original = frame.clone();
        let mut mask = vec![0u8; 64 * 48];
        widened.apply(&mut frame, &mut mask);
        let (mut checked, mut only_widened) = (0, 0);
        for v in 0..48u32 {
            for u in 0..64u32 {
                let i = (v * 64 + u) as usize;
                let d = f64::from(original.depth_m()[i]);
                let p = world_from_camera * camera.back_project(f64::from(u), f64::from(v), d);
                let Some(d0) = table_depth_m(u, v) else {
                    assert_eq!(mask[i], 0);
                    continue;
                };
                let within = d >= d0 - 0.03;
                if (p.z - h).abs() < 1e-4 || (d - (d0 - 0.03)).abs() < 1e-4 {
                    continue;
                }
                checked += 1;
                let want = p.z <= h || within;
                assert_eq!(
                    mask[i] == 2,
                    want,
                    "pixel ({u}, {v}) z = {} d0 − d = {}",
                    p.z,
                    d0 - d
                );
                only_widened += usize::from(within && p.z > h);
            }
        }
        assert!(checked > 1000, "{checked}");
        assert!(only_widened > 100, "{only_widened}");
        // A bound below the margin: the very same thresholds.
        let tiny = DepthNoise {
            sigma_const_m: 0.001,
            ..noise
        };
        let mut same = plain.clone();
        same.widen_for_noise(&camera, &world_from_camera, h, &tiny, 3.0);
        let bits = |f: &SupportFilter| {
            f.threshold_m
                .iter()
                .map(|t| t.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&same), bits(&plain));
    }
}
