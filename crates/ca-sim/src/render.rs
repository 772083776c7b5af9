//! The depth renderer: ideal planar depth of the scene, the dynamic obstacles and the robot
//! as the camera sees them (SPEC §6). Every solid is moved into the camera frame once per
//! frame; then each solid's projected bounding box is rasterised, testing only the pixels
//! inside it, and the nearest hit per pixel wins. Rows are rendered in parallel (rayon);
//! each pixel's result is a minimum over solids, so it does not depend on thread count.
//!
//! The camera is static, so the static solids (floor, walls, table) give the same depth every
//! frame: they are rendered once into a cached background image (keyed on the world's static
//! shapes, re-rendered when they change), and each frame starts from a copy of it and
//! rasterises only the dynamic obstacles and the robot. A pixel's value is still the minimum
//! over all solids, so the output is bit-identical to rendering everything every frame.
//! Within its bounding box, a sphere or capsule is ray-tested only over its silhouette span
//! in each row (`silhouette.rs`; conservative, so misses it skips are certain misses), with a
//! [`ca_depth::RayCaster`] built once per frame and fixed once per row (bit-identical to
//! `Primitive::ray_hit_depth`, its per-primitive and per-row terms hoisted).

use ca_depth::{Camera, DepthFrame, PixelWindow, Primitive, RayCaster};
use nalgebra::{Isometry3, Vector3};
use rayon::prelude::*;

use crate::error::SimError;
use crate::human::HUMAN_PRIMITIVES;
use crate::shapes::SceneShape;
use crate::silhouette::{row_span, RowSpan};
use crate::world::World;

/// Solids reaching closer than this to the camera plane get the whole image as window, m.
const NEAR_M: f64 = 0.01;

/// Windows narrower than this many pixels are ray-tested whole: computing a silhouette span
/// costs about as much as ray-testing this many columns that miss.
const SPAN_MIN_WIDTH_PX: usize = 32;

/// Robot primitives the scratch space is sized for (more only cost one reallocation).
const ROBOT_PRIMITIVES_RESERVED: usize = 64;

#[derive(Debug, Clone)]
struct Item {
    shape: SceneShape,
    window: PixelWindow,
    /// No point of the solid is nearer than this planar depth, m (0 for half-spaces).
    z_min: f64,
    /// A sphere or capsule prepared for its rows' ray tests (`None` for other solids).
    caster: Option<RayCaster>,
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
    /// Depth of the static solids alone, m (`f32::INFINITY` where none is hit).
    background: Vec<f32>,
    /// The static shapes (world frame) `background` was rendered from; `None` = not yet.
    background_key: Option<Vec<SceneShape>>,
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
            background: vec![f32::INFINITY; k.width as usize * k.height as usize],
            background_key: None,
        }
    }

    /// Renders the static solids of `world` into the cached background now (otherwise
    /// [`render`](Self::render) does it on first use and whenever the static shapes change).
    /// Allocates only when the number of static shapes grows.
    pub fn set_static_background(&mut self, world: &World) {
        let key = self.background_key.get_or_insert_with(Vec::new);
        key.clear();
        key.extend(world.static_shapes().iter().map(|s| s.shape.clone()));
        self.items.clear();
        let camera_from_world = self.camera_from_world;
        let cam = &self.camera;
        let shapes = world
            .static_shapes()
            .iter()
            .map(|s| s.shape.transformed(&camera_from_world));
        push_visible(&mut self.items, cam, shapes);
        let width = cam.width() as usize;
        let (items, ray_x, ray_y) = (&self.items, &self.ray_x, &self.ray_y);
        let fx_cx = (self.camera.intrinsics().fx, self.camera.intrinsics().cx);
        self.background
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                row.fill(f32::INFINITY);
                rasterise_row(items, row, ray_x, ray_y[v], v as u32, fx_cx);
            });
    }

    /// Whether the cached background was rendered from `world`'s static shapes.
    fn background_matches(&self, world: &World) -> bool {
        self.background_key.as_ref().is_some_and(|key| {
            key.len() == world.static_shapes().len()
                && key
                    .iter()
                    .zip(world.static_shapes())
                    .all(|(k, s)| *k == s.shape)
        })
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Renders the world's static solids, its dynamic obstacles and the robot
    /// (`robot_in_world`: collision primitives, world frame) into `out` as planar depth in
    /// metres, 0.0 where no solid is hit. The static solids come from the cached background
    /// (rendered on the first call and whenever `world`'s static shapes change: only then
    /// may it allocate). Otherwise does not allocate (for ≤ 64 robot primitives).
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
        if !self.background_matches(world) {
            self.set_static_background(world);
        }
        self.items.clear();
        let camera_from_world = self.camera_from_world;
        let dynamic = world
            .obstacles()
            .iter()
            .chain(robot_in_world)
            .map(|p| SceneShape::Primitive(p.transformed(&camera_from_world)));
        push_visible(&mut self.items, &self.camera, dynamic);
        let width = self.camera.width() as usize;
        let (items, ray_x, ray_y) = (&self.items, &self.ray_x, &self.ray_y);
        let fx_cx = (self.camera.intrinsics().fx, self.camera.intrinsics().cx);
        out.depth_m_mut()
            .par_chunks_mut(width)
            .zip(self.background.par_chunks(width))
            .enumerate()
            .for_each(|(v, (row, background))| {
                row.copy_from_slice(background);
                rasterise_row(items, row, ray_x, ray_y[v], v as u32, fx_cx);
                for d in row.iter_mut() {
                    // A select, not a branch, so the loop vectorises.
                    *d = if d.is_finite() { *d } else { 0.0 };
                }
            });
        Ok(())
    }
}

/// Appends the solids (camera frame) that can be seen, sorted front to back with
/// half-spaces last: a pixel already nearer than a solid's nearest point skips that solid's
/// ray test. The result is a per-pixel minimum either way.
fn push_visible(items: &mut Vec<Item>, cam: &Camera, shapes: impl Iterator<Item = SceneShape>) {
    for shape in shapes {
        if let Some(window) = shape.image_window(cam, NEAR_M) {
            let z_min = nearest_depth_m(&shape);
            let caster = match &shape {
                SceneShape::Primitive(p) => Some(RayCaster::new(p)),
                _ => None,
            };
            items.push(Item {
                shape,
                window,
                z_min,
                caster,
            });
        }
    }
    let key = |i: &Item| match i.shape {
        SceneShape::HalfSpace(_) => f64::INFINITY,
        _ => i.z_min,
    };
    items.sort_unstable_by(|a, b| key(a).total_cmp(&key(b)));
}

/// Keeps the nearest hit of every solid whose window covers row `v` (`yf`: its ray factor);
/// spheres and capsules only over their silhouette span in this row (`fx`, `cx`: pixels).
fn rasterise_row(
    items: &[Item],
    row: &mut [f32],
    ray_x: &[f64],
    yf: f64,
    v: u32,
    fx_cx: (f64, f64),
) {
    for item in items {
        let w = &item.window;
        if v < w.v_min || v > w.v_max {
            continue;
        }
        let (mut u0, mut u1) = (w.u_min as usize, w.u_max as usize);
        if let (SceneShape::Primitive(p), true) = (&item.shape, u1 - u0 >= SPAN_MIN_WIDTH_PX) {
            match row_span(p, yf, fx_cx.0, fx_cx.1) {
                RowSpan::Empty => continue,
                RowSpan::Unbounded => {}
                RowSpan::Columns { lo, hi } => {
                    // NaN bounds leave the window side unchanged (max/min ignore NaN).
                    let lo = lo.ceil().max(u0 as f64);
                    let hi = hi.floor().min(u1 as f64);
                    if !(lo <= hi) {
                        continue;
                    }
                    (u0, u1) = (lo as usize, hi as usize);
                }
            }
        }
        rasterise_item(item, &mut row[u0..=u1], &ray_x[u0..=u1], yf);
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
        SceneShape::Primitive(p) => match &item.caster {
            Some(caster) => {
                // Bit-identical to `p.ray_hit_depth(xf, yf)`, row terms computed once.
                // Branch-free over the span (vectorises); the same cells as `raster`.
                caster.row(yf).cast_span(xs, cells, |cell, z| {
                    let z = z as f32;
                    *cell = if *cell > z_min && z < *cell { z } else { *cell };
                });
            }
            None => raster(cells, xs, z_min, |xf| p.ray_hit_depth(xf, yf)),
        },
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
