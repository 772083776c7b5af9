//! Pinhole camera model with precomputed per-pixel ray factors (SPEC §3).

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use crate::error::DepthError;

/// Pinhole intrinsics of a depth camera (no distortion), pixels.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraIntrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels (pixel centres at integer coordinates).
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl CameraIntrinsics {
    /// The Kinect defaults of SPEC §6: 640×480, fx = fy = 575.8, cx = 314.5, cy = 235.5.
    pub fn kinect_vga() -> CameraIntrinsics {
        CameraIntrinsics {
            width: 640,
            height: 480,
            fx: 575.8,
            fy: 575.8,
            cx: 314.5,
            cy: 235.5,
        }
    }
}

/// An inclusive rectangle of pixels: u in `u_min..=u_max`, v in `v_min..=v_max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelWindow {
    /// First column.
    pub u_min: u32,
    /// Last column (inclusive).
    pub u_max: u32,
    /// First row.
    pub v_min: u32,
    /// Last row (inclusive).
    pub v_max: u32,
}

impl PixelWindow {
    /// The smallest window containing both.
    pub fn union(&self, other: &PixelWindow) -> PixelWindow {
        PixelWindow {
            u_min: self.u_min.min(other.u_min),
            u_max: self.u_max.max(other.u_max),
            v_min: self.v_min.min(other.v_min),
            v_max: self.v_max.max(other.v_max),
        }
    }

    /// Whether pixel (u, v) lies in the window.
    pub fn contains(&self, u: u32, v: u32) -> bool {
        (self.u_min..=self.u_max).contains(&u) && (self.v_min..=self.v_max).contains(&v)
    }

    /// Number of pixels in the window.
    pub fn area(&self) -> usize {
        (self.u_max - self.u_min + 1) as usize * (self.v_max - self.v_min + 1) as usize
    }
}

/// A validated camera with its per-column and per-row ray factors.
#[derive(Debug, Clone)]
pub struct Camera {
    intrinsics: CameraIntrinsics,
    /// (u − cx)/fx for every column u.
    ray_x: Vec<f32>,
    /// (v − cy)/fy for every row v.
    ray_y: Vec<f32>,
}

impl Camera {
    /// Validates the intrinsics and precomputes the ray factors.
    pub fn new(intrinsics: CameraIntrinsics) -> Result<Camera, DepthError> {
        let k = intrinsics;
        let bad = |field: &'static str, value: f64| DepthError::InvalidIntrinsics { field, value };
        if k.width == 0 || k.width > 1 << 15 {
            return Err(bad("width", f64::from(k.width)));
        }
        if k.height == 0 || k.height > 1 << 15 {
            return Err(bad("height", f64::from(k.height)));
        }
        for (field, value) in [("fx", k.fx), ("fy", k.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(field, value));
            }
        }
        for (field, value) in [("cx", k.cx), ("cy", k.cy)] {
            if !value.is_finite() {
                return Err(bad(field, value));
            }
        }
        let ray_x = (0..k.width)
            .map(|u| ((f64::from(u) - k.cx) / k.fx) as f32)
            .collect();
        let ray_y = (0..k.height)
            .map(|v| ((f64::from(v) - k.cy) / k.fy) as f32)
            .collect();
        Ok(Camera {
            intrinsics,
            ray_x,
            ray_y,
        })
    }

    /// The intrinsics.
    pub fn intrinsics(&self) -> &CameraIntrinsics {
        &self.intrinsics
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.intrinsics.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.intrinsics.height
    }

    /// Projects a camera-frame point (metres) to (u, v, depth_m); `None` if z ≤ 0 or not finite.
    pub fn project(&self, p_in_camera: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let k = &self.intrinsics;
        let z = p_in_camera.z;
        if !(z > 0.0 && z.is_finite() && p_in_camera.x.is_finite() && p_in_camera.y.is_finite()) {
            return None;
        }
        Some((
            k.fx * p_in_camera.x / z + k.cx,
            k.fy * p_in_camera.y / z + k.cy,
            z,
        ))
    }

    /// Back-projects pixel (u, v) at planar depth `depth_m` to a camera-frame point, metres.
    pub fn back_project(&self, u: f64, v: f64, depth_m: f64) -> Point3<f64> {
        let k = &self.intrinsics;
        Point3::new(
            (u - k.cx) * depth_m / k.fx,
            (v - k.cy) * depth_m / k.fy,
            depth_m,
        )
    }

    /// Ray factors: per column (u − cx)/fx, per row (v − cy)/fy. The camera-frame point of
    /// pixel (u, v) at depth d is (x\[u\]·d, y\[v\]·d, d).
    pub fn ray_factors(&self) -> (&[f32], &[f32]) {
        (&self.ray_x, &self.ray_y)
    }
}
