//! Which rows and columns of the image a ball can reach: the exact per-row spans the kernel
//! scans.

use nalgebra::Point3;

use super::NEAR_LIMIT_M;
use crate::camera::Camera;
use crate::geometry::{sphere_extent, BallRows, Extent};

/// The projected extent of the ball of radius `reach` around `p` (camera frame, metres), or
/// the whole image (an infinite extent) if it reaches the near limit.
pub(crate) fn ball_extent(camera: &Camera, p: [f64; 3], reach: f64) -> Option<Extent> {
    sphere_extent(camera, &Point3::from(p), reach, NEAR_LIMIT_M)
}

/// Rows (inclusive) of the image within extent `e`.
pub(crate) fn extent_rows(camera: &Camera, e: &Extent) -> Option<(usize, usize)> {
    let h = f64::from(camera.height()) - 1.0;
    let v0 = e.v_lo.ceil().max(0.0);
    let v1 = e.v_hi.floor().min(h);
    (v0 <= v1).then_some((v0 as usize, v1 as usize))
}

/// Rows (inclusive) whose rays can meet the ball of radius `reach` around `p` (camera frame,
/// metres): the exact projected extent, or every row if the ball reaches the near limit.
#[cfg(test)]
pub(crate) fn row_range(camera: &Camera, p: [f64; 3], reach: f64) -> Option<(usize, usize)> {
    extent_rows(camera, &ball_extent(camera, p, reach)?)
}

/// Columns (inclusive) of row `v` whose rays meet the ball of radius `reach` around `p`
/// (see [`RowSpans`]).
#[cfg(test)]
pub(crate) fn row_span(
    camera: &Camera,
    p: [f64; 3],
    reach: f64,
    v: usize,
) -> Option<(usize, usize)> {
    RowSpans::new(camera, p, reach).span(v)
}

/// The columns of each row whose rays meet the ball of radius `reach` around `p` (camera
/// frame, metres): the ball's ray-factor interval per row ([`BallRows`]) in pixels; whole
/// rows when the ball reaches the near limit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RowSpans {
    ball: BallRows,
    fx: f64,
    cx: f64,
    cy: f64,
    inv_fy: f64,
    width: usize,
}

impl RowSpans {
    /// A placeholder, overwritten before use.
    pub(crate) const EMPTY: RowSpans = RowSpans {
        ball: BallRows::EMPTY,
        fx: 1.0,
        cx: 0.0,
        cy: 0.0,
        inv_fy: 1.0,
        width: 0,
    };

    pub(crate) fn new(camera: &Camera, p: [f64; 3], reach: f64) -> RowSpans {
        let k = camera.intrinsics();
        RowSpans {
            ball: BallRows::new(p, reach, NEAR_LIMIT_M),
            fx: k.fx,
            cx: k.cx,
            cy: k.cy,
            inv_fy: 1.0 / k.fy,
            width: k.width as usize,
        }
    }

    /// Columns (inclusive) of row `v`; `None` if the row misses the ball.
    #[cfg(test)]
    pub(crate) fn span(&self, v: usize) -> Option<(usize, usize)> {
        let (u0, u1) = self.bounds(v as f64);
        (u0 <= u1).then_some((u0 as usize, u1 as usize))
    }

    /// The columns of row `v` as whole numbers in floating point, `u0 > u1` if the row
    /// misses the ball. Branch-free, so a batch of rows vectorises.
    #[inline(always)]
    pub(crate) fn bounds(&self, v: f64) -> (f64, f64) {
        let w_max = self.width as f64 - 1.0;
        let (x_lo, x_hi, meets) = self.ball.x_range((v - self.cy) * self.inv_fy);
        // Half a pixel of slack on each side against rounding; extra pixels are harmless.
        let u0 = (self.fx * x_lo + self.cx - 0.5).ceil();
        let u1 = (self.fx * x_hi + self.cx + 0.5).floor();
        let (u0, u1) = (
            if u0 > 0.0 { u0 } else { 0.0 },
            if u1 < w_max { u1 } else { w_max },
        );
        match (self.ball.whole, meets) {
            (true, _) => (0.0, w_max),
            (false, true) => (u0, u1),
            (false, false) => (1.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::camera::CameraIntrinsics;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// The rows and per-row spans the kernel scans hold every pixel whose ray passes
        /// within r + ρ of the centre (brute force over the whole image).
        #[test]
        fn scanned_spans_cover_every_pixel_within_rho(
            u in -80.0..720.0f64, v in -80.0..560.0f64, z in 0.2..4.0f64, reach in 0.05..0.8f64,
        ) {
            let cam = Camera::new(CameraIntrinsics::kinect_vga()).unwrap();
            let c = cam.back_project(u, v, z);
            let p = [c.x, c.y, c.z];
            let rows = row_range(&cam, p, reach);
            let k = *cam.intrinsics();
            for pv in 0..480usize {
                let span = rows
                    .filter(|&(v0, v1)| (v0..=v1).contains(&pv))
                    .and_then(|_| row_span(&cam, p, reach, pv));
                for pu in 0..640usize {
                    let d = nalgebra::Vector3::new(
                        (pu as f64 - k.cx) / k.fx, (pv as f64 - k.cy) / k.fy, 1.0);
                    let t = (c.coords.dot(&d) / d.norm_squared()).max(0.0);
                    if (c.coords - d * t).norm() < reach {
                        let (u0, u1) = span.expect("row not scanned");
                        prop_assert!((u0..=u1).contains(&pu), "({pu}, {pv}) outside {u0}..={u1}");
                    }
                }
            }
        }
    }
}
