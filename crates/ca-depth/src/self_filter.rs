//! Robot self-filter (SPEC §3, paper §III: "the robot image is removed").

use crate::camera::Camera;
use crate::error::DepthError;
use crate::frame::DepthFrame;
use crate::geometry::Primitive;

/// Removes the robot's own image from depth frames.
///
/// The robot's collision primitives (camera frame, at the frame's capture time), inflated by
/// the margin, are ray-cast into a depth buffer. A valid pixel inside that silhouette whose
/// measured depth is not in front of the inflated surface — i.e. not in front of the real
/// surface by more than about the margin — is labelled robot and set invalid in the
/// filtered frame. A pixel clearly in front (a hand over the arm) stays an obstacle.
/// Invalid pixels are never labelled. Allocation-free after [`SelfFilter::new`].
#[derive(Debug, Clone)]
pub struct SelfFilter {
    camera: Camera,
    margin_m: f64,
    /// Planar depth of the inflated robot surface per pixel, metres (inf = no robot).
    robot_depth_m: Vec<f32>,
}

impl SelfFilter {
    /// A filter for `camera` with inflation margin `margin_m` (metres, ≥ 0).
    pub fn new(camera: &Camera, margin_m: f64) -> Result<SelfFilter, DepthError> {
        if !(margin_m.is_finite() && margin_m >= 0.0) {
            return Err(DepthError::InvalidParameter {
                name: "margin_m",
                value: margin_m,
            });
        }
        let n = camera.width() as usize * camera.height() as usize;
        Ok(SelfFilter {
            camera: camera.clone(),
            margin_m,
            robot_depth_m: vec![f32::INFINITY; n],
        })
    }

    /// The inflation margin, metres.
    pub fn margin_m(&self) -> f64 {
        self.margin_m
    }

    /// Depth of the inflated robot surface from the last [`SelfFilter::apply`], metres,
    /// row-major; `f32::INFINITY` where no robot primitive was hit.
    pub fn robot_depth_m(&self) -> &[f32] {
        &self.robot_depth_m
    }

    /// Labels robot pixels of `frame`: writes the filtered frame into `filtered` and the mask
    /// (1 = robot pixel, 0 otherwise) into `mask`; returns the number of robot pixels.
    /// `robot_in_camera` are the robot's collision primitives in the camera frame, not
    /// inflated. Errors if `frame`, `filtered` or `mask` do not match the camera size.
    pub fn apply(
        &mut self,
        frame: &DepthFrame,
        robot_in_camera: &[Primitive],
        filtered: &mut DepthFrame,
        mask: &mut [u8],
    ) -> Result<usize, DepthError> {
        let (w, h) = (self.camera.width(), self.camera.height());
        for f in [frame, &*filtered] {
            if f.width() != w || f.height() != h {
                return Err(DepthError::FrameSize {
                    frame_width: f.width(),
                    frame_height: f.height(),
                    camera_width: w,
                    camera_height: h,
                });
            }
        }
        if mask.len() != self.robot_depth_m.len() {
            return Err(DepthError::BufferSize {
                width: w,
                height: h,
                expected: self.robot_depth_m.len(),
                actual: mask.len(),
            });
        }
        self.render(robot_in_camera);
        filtered.copy_from(frame);
        let mut count = 0;
        for ((d, m), robot) in filtered
            .depth_m_mut()
            .iter_mut()
            .zip(mask.iter_mut())
            .zip(&self.robot_depth_m)
        {
            let is_robot = *d > 0.0 && *d >= *robot;
            *m = u8::from(is_robot);
            if is_robot {
                *d = 0.0;
                count += 1;
            }
        }
        Ok(count)
    }

    /// Ray-casts the inflated primitives into `robot_depth_m` (only their image windows).
    fn render(&mut self, robot_in_camera: &[Primitive]) {
        self.robot_depth_m.fill(f32::INFINITY);
        let width = self.camera.width() as usize;
        let k = *self.camera.intrinsics();
        for prim in robot_in_camera {
            let inflated = prim.inflated(self.margin_m);
            let Some(win) = inflated.image_window(&self.camera, 1e-3) else {
                continue;
            };
            for v in win.v_min..=win.v_max {
                let yf = (f64::from(v) - k.cy) / k.fy;
                let row = &mut self.robot_depth_m[v as usize * width..(v as usize + 1) * width];
                for u in win.u_min..=win.u_max {
                    let xf = (f64::from(u) - k.cx) / k.fx;
                    if let Some(z) = inflated.ray_hit_depth(xf, yf) {
                        let cell = &mut row[u as usize];
                        *cell = cell.min(z as f32);
                    }
                }
            }
        }
    }
}
