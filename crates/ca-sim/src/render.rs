//! The depth renderer: ideal planar depth of the scene, the dynamic obstacles and the robot
//! as the camera sees them (SPEC §6). Every solid is moved into the camera frame once per
//! frame; then each solid's projected bounding box is rasterised, testing only the pixels
//! inside it, and the nearest hit per pixel wins. Rows are rendered in parallel (rayon);
//! each pixel's result is a minimum over solids, so it does not depend on thread count.

use ca_depth::{Camera, DepthFrame, PixelWindow, Primitive};
use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use crate::error::SimError;
use crate::human::HUMAN_PRIMITIVES;
use crate::shapes::SceneShape;
use crate::world::World;

/// Solids reaching closer than this to the camera plane get the whole image as window, m.
const NEAR_M: f64 = 0.01;

/// Robot primitives the scratch space is sized for (more only cost one reallocation).
const ROBOT_PRIMITIVES_RESERVED: usize = 64;

#[derive(Debug, Clone)]
struct Item {
    shape: SceneShape,
    window: PixelWindow,
    /// No point of the solid is nearer than this planar depth, m (0 for half-spaces).
    z_min: f64,
}

/// A lower bound of the planar depth of a camera-frame solid, m.
fn nearest_depth_m(shape: &SceneShape) -> f64 {
    match shape {
        SceneShape::HalfSpace(_) => 0.0,
        SceneShape::Box(b) => b
            .corners()
            .iter()
            .map(|c| c.z)
            .fold(f64::INFINITY, f64::min),
        SceneShape::Primitive(Primitive::Sphere(s)) => s.center.z - s.radius_m,
        SceneShape::Primitive(Primitive::Capsule(c)) => c.a.z.min(c.b.z) - c.radius_m,
    }
}

/// Renders ideal depth frames (no sensor effects; see [`crate::KinectNoise`]).
#[derive(Debug, Clone)]
pub struct DepthRenderer {
    camera: Camera,
    camera_from_world: Isometry3<f64>,
    /// (u − cx)/fx per column, f64 for exact analytic depths.
    ray_x: Vec<f64>,
    /// (v − cy)/fy per row.
    ray_y: Vec<f64>,
    items: Vec<Item>,
}

impl DepthRenderer {
    /// A renderer for `camera` at pose `world_from_camera` (REP 103 optical frame).
    pub fn new(camera: &Camera, world_from_camera: &Isometry3<f64>) -> Self {
        let k = camera.intrinsics();
        Self {
            camera: camera.clone(),
            camera_from_world: world_from_camera.inverse(),
            ray_x: (0..k.width).map(|u| (f64::from(u) - k.cx) / k.fx).collect(),
            ray_y: (0..k.height)
                .map(|v| (f64::from(v) - k.cy) / k.fy)
                .collect(),
            items: Vec::with_capacity(16 + HUMAN_PRIMITIVES + 1 + ROBOT_PRIMITIVES_RESERVED),
        }
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Renders the world's static solids, its dynamic obstacles and the robot
    /// (`robot_in_world`: collision primitives, world frame) into `out` as planar depth in
    /// metres, 0.0 where no solid is hit. Does not allocate (for ≤ 64 robot primitives).
    pub fn render(
        &mut self,
        world: &World,
        robot_in_world: &[Primitive],
        out: &mut DepthFrame,
    ) -> Result<(), SimError> {
        let cam = &self.camera;
        if out.width() != cam.width() || out.height() != cam.height() {
            return Err(SimError::FrameSize {
                width: out.width(),
                height: out.height(),
                expected_width: cam.width(),
                expected_height: cam.height(),
            });
        }
        self.items.clear();
        let camera_from_world = self.camera_from_world;
        let statics = world
            .static_shapes()
            .iter()
            .map(|s| s.shape.transformed(&camera_from_world));
        let dynamic = world
            .obstacles()
            .iter()
            .chain(robot_in_world)
            .map(|p| SceneShape::Primitive(p.transformed(&camera_from_world)));
        for shape in statics.chain(dynamic) {
            if let Some(window) = shape.image_window(cam, NEAR_M) {
                let z_min = nearest_depth_m(&shape);
                self.items.push(Item {
                    shape,
                    window,
                    z_min,
                });
            }
        }
        // Front to back (half-spaces last): a pixel already nearer than a solid's nearest
        // point skips that solid's ray test. The result is a per-pixel minimum either way.
        let key = |i: &Item| match i.shape {
            SceneShape::HalfSpace(_) => f64::INFINITY,
            _ => i.z_min,
        };
        self.items
            .sort_unstable_by(|a, b| key(a).total_cmp(&key(b)));
        let width = cam.width() as usize;
        let (items, ray_x, ray_y) = (&self.items, &self.ray_x, &self.ray_y);
        out.depth_m_mut()
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                row.fill(f32::INFINITY);
                let yf = ray_y[v];
                for item in items {
                    let w = &item.window;
                    if (v as u32) < w.v_min || (v as u32) > w.v_max {
                        continue;
                    }
                    let (u0, u1) = (w.u_min as usize, w.u_max as usize);
                    let cells = &mut row[u0..=u1];
                    let xs = &ray_x[u0..=u1];
                    rasterise_item(item, cells, xs, yf);
                }
                for d in row.iter_mut() {
                    if !d.is_finite() {
                        *d = 0.0;
                    }
                }
            });
        Ok(())
    }
}

/// One solid over one row span (`xs`: the span's column ray factors, `yf`: the row's).
fn rasterise_item(item: &Item, cells: &mut [f32], xs: &[f64], yf: f64) {
    let z_min = item.z_min as f32;
    match &item.shape {
        SceneShape::HalfSpace(h) => raster(cells, xs, z_min, |xf| h.ray_hit_depth(xf, yf)),
        SceneShape::Box(b) => {
            // The ray in box coordinates is affine in xf: set it up once per row.
            let rot = &b.frame_from_box.rotation;
            let origin = rot.inverse_transform_vector(&-b.frame_from_box.translation.vector);
            let dir_x = rot.inverse_transform_vector(&Vector3::x());
            let dir_row = rot.inverse_transform_vector(&Vector3::new(0.0, yf, 1.0));
            raster(cells, xs, z_min, |xf| {
                b.slab_hit(&origin, &(dir_row + dir_x * xf))
            })
        }
        SceneShape::Primitive(p) => raster(cells, xs, z_min, |xf| p.ray_hit_depth(xf, yf)),
    }
}

/// Keeps the nearest hit per pixel of one solid over a row span; pixels already nearer
/// than the solid's nearest depth `z_min` skip the test.
#[inline]
fn raster(cells: &mut [f32], xs: &[f64], z_min: f32, hit: impl Fn(f64) -> Option<f64>) {
    for (cell, &xf) in cells.iter_mut().zip(xs) {
        if *cell <= z_min {
            continue;
        }
        if let Some(z) = hit(xf) {
            let z = z as f32;
            if z < *cell {
                *cell = z;
            }
        }
    }
}
