//! Per-frame perception (SPEC §3): self-filter with the arm at capture time, the depth-space
//! distance kernel for every control point, repulsive vectors in the world frame, and the
//! obstacle-velocity rotation of paper §IV.
//!
//! `process` allocates nothing: every buffer is sized in `new`.

use anyhow::{bail, Context, Result};
use ca_depth::{
    rotate_repulsive, Camera, ControlSphere, DepthFrame, DistanceKernel, ObstacleVelocityEstimator,
    ObstacleVelocityParams, PointDistance, Primitive, RepulsionParams, SelfFilter,
};
use ca_kin::{Chain, ControlPoints, LinkPoses};
use nalgebra::{Isometry3, Point3, Vector3};
use rayon::prelude::*;

use crate::per_cycle::{CameraCandidates, FrameCandidates};
use crate::settings::PerceptionConfig;
use crate::support::SupportFilter;

#[path = "cameras.rs"]
mod cameras;

/// Largest number of control points a session may configure.
pub const MAX_POINTS: usize = 32;

/// The configured control points, or ca-kin's default set.
pub fn control_point_specs(config: &PerceptionConfig) -> Result<Vec<ca_kin::ControlPointSpec>> {
    let specs = if config.control_points.is_empty() {
        ca_kin::default_control_points()
    } else {
        config.control_points.clone()
    };
    if specs.is_empty() || specs.len() > MAX_POINTS {
        bail!(
            "key `perception.control_points`: {} points, need 1 to {MAX_POINTS}",
            specs.len()
        );
    }
    Ok(specs)
}

/// The configured control points on `chain`, the first of which must be the tool point: the
/// controller adds point 0's repulsion to the tool's task velocity (SPEC §5), so a list
/// starting elsewhere would push the tool with another point's repulsion.
pub fn control_points(config: &PerceptionConfig, chain: &Chain) -> Result<ControlPoints> {
    let specs = control_point_specs(config)?;
    let points = ControlPoints::new(chain, &specs).context("bad control points")?;
    let tip = chain.tip_link();
    if chain.link_index(tip) != Some(points.link(0)) {
        bail!(
            "key `perception.control_points`: the first point must be the tool point, on link \
             `{tip}` (its repulsion drives the tool); `{}` is on link `{}`",
            specs[0].name,
            specs[0].link
        );
    }
    Ok(points)
}

/// One control point's perception result, world frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PointResult {
    /// Distance from the sphere surface to the closest obstacle pixel, metres; `None` when
    /// nothing valid is within ρ.
    pub min_distance_m: Option<f64>,
    /// Closest obstacle point, world frame, metres.
    pub closest_in_world: Point3<f64>,
    /// Repulsive velocity (after the velocity rotation, if on), world frame, m/s.
    pub repulsive_in_world_m_s: Vector3<f64>,
    /// Estimated velocity of the closest obstacle point, world frame, m/s.
    pub obstacle_velocity_in_world_m_s: Vector3<f64>,
    /// Pixels within ρ of the sphere surface.
    pub pixels_in_range: u32,
    /// Too many pixels of the point's window have no depth reading: it cannot see.
    pub blind: bool,
}

/// One frame's perception result, as handed to the control loop (plain data, `Copy`).
#[derive(Debug, Clone, Copy)]
pub struct PerceptionResult {
    /// Capture time of the frame, ns.
    pub stamp_ns: u64,
    /// Control points in `points` (the first is the end effector).
    pub count: usize,
    /// Per-point results; entries past `count` are unused.
    pub points: [PointResult; MAX_POINTS],
    /// Pixels the self-filter labelled robot.
    pub robot_pixels: u32,
    /// The kernel rejected the query or produced a non-finite value: a NaN fault.
    pub invalid: bool,
    /// Some control point cannot see its surroundings ([`PointResult::blind`]): a
    /// blind-window fault.
    pub blind: bool,
    /// Wall time the processing took, ns (0 in lockstep replays where it is not measured).
    pub processing_ns: u64,
}

impl Default for PerceptionResult {
    fn default() -> Self {
        Self {
            stamp_ns: 0,
            count: 0,
            points: [PointResult::default(); MAX_POINTS],
            robot_pixels: 0,
            invalid: false,
            blind: false,
            processing_ns: 0,
        }
    }
}

impl PerceptionResult {
    /// The smallest distance over all control points, metres.
    pub fn min_distance_m(&self) -> Option<f64> {
        self.points[..self.count]
            .iter()
            .filter_map(|p| p.min_distance_m)
            .min_by(f64::total_cmp)
    }
}

/// The perception stage; one per session, owned by the perception thread.
#[derive(Debug)]
pub struct Perception {
    chain: Chain,
    poses: LinkPoses,
    points: ControlPoints,
    world_from_camera: Isometry3<f64>,
    camera_from_world: Isometry3<f64>,
    self_filter: SelfFilter,
    support: SupportFilter,
    kernel: DistanceKernel,
    primitives: Vec<Primitive>,
    filtered: DepthFrame,
    mask: Vec<u8>,
    centers_in_world: Vec<Point3<f64>>,
    previous_centers: Vec<Point3<f64>>,
    previous_stamp_ns: Option<u64>,
    spheres: Vec<ControlSphere>,
    distances: Vec<PointDistance>,
    estimators: Vec<ObstacleVelocityEstimator>,
    velocity_rotation: bool,
    robot_max_speed_m_s: f64,
    min_valid_pixels: usize,
    max_blind_fraction: f64,
    /// Per-cycle distances (issue 19): the frame's candidates and each point's margin, m.
    candidates: Option<(FrameCandidates, Vec<f64>)>,
    /// Cameras beyond the first (issue 17); `None` with one camera.
    multi: Option<Box<cameras::Cameras>>,
}

impl Perception {
    /// Builds the stage for a camera at `world_from_camera`.
    pub fn new(
        config: &PerceptionConfig,
        chain: Chain,
        camera: &Camera,
        world_from_camera: Isometry3<f64>,
    ) -> Result<Self> {
        let points = control_points(config, &chain)?;
        let max_blind_fraction = config.max_invalid_window_fraction;
        if !(0.0..=1.0).contains(&max_blind_fraction) {
            bail!(
                "key `perception.max_invalid_window_fraction` must be within 0 to 1, got \
                 {max_blind_fraction}"
            );
        }
        let params = RepulsionParams {
            rho_m: config.rho_m as f32,
            alpha: config.alpha as f32,
            v_max_m_s: config.v_max_m_s as f32,
        };
        let kernel = DistanceKernel::new(camera, params, MAX_POINTS)
            .context("cannot build the distance kernel")?;
        let intr = camera.intrinsics();
        let n = points.len();
        let estimator = ObstacleVelocityEstimator::new(ObstacleVelocityParams {
            filter_time_constant_s: config.velocity_filter_time_constant_s,
            jump_gate_m: config.velocity_jump_gate_m,
            max_gap_ns: 200_000_000,
        });
        Ok(Self {
            poses: LinkPoses::new(&chain),
            primitives: chain.primitive_buffer(),
            chain,
            points,
            world_from_camera,
            camera_from_world: world_from_camera.inverse(),
            self_filter: SelfFilter::new(camera, config.self_filter_margin_m)
                .context("key `perception.self_filter_margin_m`")?,
            support: SupportFilter::new(
                camera,
                &world_from_camera,
                config.support_plane_z_m,
                config.support_filter,
            ),
            kernel,
            filtered: DepthFrame::new(intr.width, intr.height),
            mask: vec![0; (intr.width * intr.height) as usize],
            centers_in_world: vec![Point3::origin(); n],
            previous_centers: vec![Point3::origin(); n],
            previous_stamp_ns: None,
            spheres: vec![
                ControlSphere {
                    center_in_camera_m: [0.0; 3],
                    radius_m: 0.0
                };
                n
            ],
            distances: vec![PointDistance::default(); n],
            estimators: vec![estimator; n],
            min_valid_pixels: (config.min_valid_fraction.clamp(0.0, 1.0)
                * f64::from(intr.width * intr.height)) as usize,
            velocity_rotation: config.velocity_rotation,
            robot_max_speed_m_s: config.robot_max_speed_m_s,
            max_blind_fraction,
            candidates: None,
            multi: None,
        })
    }

    /// Switches on the per-frame candidate extraction for per-cycle distances
    /// ([`crate::per_cycle`]): every control point may move `margin_m` metres from its
    /// capture-time position. Allocates the package (room for two lane blocks per image
    /// block).
    pub fn enable_per_cycle(&mut self, margin_m: f64) -> Result<()> {
        if let Some(multi) = self.multi.as_mut() {
            // Several cameras: every camera's candidates and frame in one set.
            let mut package = FrameCandidates::empty();
            package.multi = Some(Box::new(multi.enable_per_cycle(self.kernel.params())?));
            self.candidates = Some((package, vec![margin_m; self.points.len()]));
            return Ok(());
        }
        let camera = self.kernel.camera().clone();
        let max_blocks = 2 * (camera.width() as usize).div_ceil(8) * camera.height() as usize;
        let mut set =
            ca_depth::CandidateSet::new(&camera, *self.kernel.params(), MAX_POINTS, max_blocks)
                .context("cannot build the per-cycle candidate set")?;
        // The control loop calls `evaluate_distance` (no window counts).
        set.set_window_counts(false);
        let mut package = FrameCandidates::empty();
        package.cameras.push(CameraCandidates {
            set,
            world_from_camera: self.world_from_camera,
        });
        self.candidates = Some((package, vec![margin_m; self.points.len()]));
        Ok(())
    }

    /// A package like the one [`Perception::swap_candidates`] fills (for a driver's pool of
    /// buffers); `None` when per-cycle distances are off.
    pub fn candidate_buffer(&self) -> Option<FrameCandidates> {
        self.candidates.as_ref().map(|(c, _)| c.clone())
    }

    /// Swaps the last frame's candidates into `other` (giving this stage `other`'s buffers
    /// for the next frame); nothing when per-cycle distances are off. An `other` without
    /// buffers (the control core's initial empty package, on its way back) gets a copy
    /// instead: the one allocation, once per session, on the caller's thread.
    pub fn swap_candidates(&mut self, other: &mut FrameCandidates) {
        if let Some((c, _)) = self.candidates.as_mut() {
            if other.cameras.len() == c.cameras.len() && other.multi.is_some() == c.multi.is_some()
            {
                std::mem::swap(c, other);
            } else {
                other.clone_from(c);
            }
        }
    }

    /// Names of the control points, in result order.
    pub fn point_names(&self) -> Vec<String> {
        self.points.names().to_vec()
    }

    /// The mask of the last processed frame (1 = robot, 2 = support surface), row-major.
    pub fn mask(&self) -> &[u8] {
        &self.mask
    }

    /// The last processed frame after the self-filter and the support filter, as the
    /// distance kernel got it.
    pub fn filtered_frame(&self) -> &DepthFrame {
        &self.filtered
    }

    /// Control spheres of the last processed frame: world-frame centres and radii.
    pub fn spheres_in_world(&self) -> impl Iterator<Item = (Point3<f64>, f64)> + '_ {
        self.centers_in_world
            .iter()
            .enumerate()
            .map(|(i, c)| (*c, self.points.radius_m(i)))
    }

    /// Link frames of the arm at the last processed frame's capture time: (name, world_from_link).
    pub fn links_in_world(&self) -> impl Iterator<Item = (&str, &Isometry3<f64>)> + '_ {
        self.chain
            .link_names()
            .iter()
            .enumerate()
            .map(|(i, n)| (n.as_str(), self.poses.world_from_link(i)))
    }

    /// Processes one frame captured at `stamp_ns` with the arm at `q_at_capture_rad`.
    pub fn process(
        &mut self,
        frame: &DepthFrame,
        stamp_ns: u64,
        q_at_capture_rad: &[f64; 7],
        out: &mut PerceptionResult,
    ) {
        if self.multi.is_some() {
            return self.process_camera(0, frame, stamp_ns, q_at_capture_rad, out);
        }
        out.stamp_ns = stamp_ns;
        out.count = self.points.len();
        out.invalid = false;
        out.blind = false;
        if let Some((c, _)) = self.candidates.as_mut() {
            c.valid = false;
            c.stamp_ns = stamp_ns;
        }
        // A blind sensor (covered, saturated, all NaN) shows no obstacle at all: that is a
        // fault, not a free workspace.
        let valid = count_valid(frame);
        if valid < self.min_valid_pixels {
            out.invalid = true;
            return;
        }
        self.chain.forward(q_at_capture_rad, &mut self.poses);
        self.chain
            .collision_primitives(&self.poses, &self.camera_from_world, &mut self.primitives);
        match self
            .self_filter
            .apply(frame, &self.primitives, &mut self.filtered, &mut self.mask)
        {
            Ok(n) => out.robot_pixels = n as u32,
            Err(_) => {
                // Wrong frame size: nothing of this frame can be trusted.
                out.invalid = true;
                return;
            }
        }
        self.support.apply(&mut self.filtered, &mut self.mask);
        self.points
            .positions_in_world(&self.poses, &mut self.centers_in_world);
        for (i, (sphere, c)) in self
            .spheres
            .iter_mut()
            .zip(&self.centers_in_world)
            .enumerate()
        {
            let p = self.camera_from_world * c;
            sphere.center_in_camera_m = [p.x as f32, p.y as f32, p.z as f32];
            sphere.radius_m = self.points.radius_m(i) as f32;
        }
        if self
            .kernel
            .compute(&self.filtered, &self.spheres, &mut self.distances)
            .is_err()
        {
            out.invalid = true;
            return;
        }
        let dt_s = self
            .previous_stamp_ns
            .filter(|p| *p < stamp_ns)
            .map(|p| (stamp_ns - p) as f64 * 1e-9);
        for i in 0..out.count {
            // The control point's own velocity (frame-to-frame), for the head-on rule.
            let own_velocity = dt_s.map_or_else(Vector3::zeros, |dt| {
                (self.centers_in_world[i] - self.previous_centers[i]) / dt
            });
            if let Some((c, _)) = self.candidates.as_mut() {
                if let Some(v) = c.own_velocity_in_world_m_s.get_mut(i) {
                    *v = own_velocity;
                }
            }
            let result = self.point_result(i, stamp_ns, &own_velocity);
            let d = &self.distances[i];
            self.set_point(out, i, result, (d.window_pixels, d.blind_pixels));
        }
        self.previous_centers
            .copy_from_slice(&self.centers_in_world);
        self.previous_stamp_ns = Some(stamp_ns);
        self.extract_candidates(stamp_ns, out.invalid);
    }

    /// The per-cycle candidates of the frame just filtered (when on and the frame is valid).
    fn extract_candidates(&mut self, stamp_ns: u64, invalid: bool) {
        let Some((c, margins)) = self.candidates.as_mut() else {
            return;
        };
        let Some(camera) = c.cameras.first_mut() else {
            return;
        };
        camera.world_from_camera = self.world_from_camera;
        let extracted = camera
            .set
            .extract(&self.filtered, stamp_ns, &self.spheres, margins);
        c.valid = !invalid && extracted.is_ok();
    }

    /// Stores point `i`'s `result` in `out`: blind when its window (`window_pixels`,
    /// `blind_pixels`) has a larger share of pixels without depth than allowed, and the
    /// whole result invalid when a value is not finite. One camera or several.
    pub(crate) fn set_point(
        &self,
        out: &mut PerceptionResult,
        i: usize,
        mut result: PointResult,
        (window_pixels, blind_pixels): (u32, u32),
    ) {
        result.blind = window_pixels > 0
            && f64::from(blind_pixels) > self.max_blind_fraction * f64::from(window_pixels);
        out.blind |= result.blind;
        if !(result.repulsive_in_world_m_s.iter().all(|v| v.is_finite())
            && result.min_distance_m.is_none_or(f64::is_finite))
        {
            out.invalid = true;
        }
        out.points[i] = result;
    }

    fn point_result(
        &mut self,
        i: usize,
        stamp_ns: u64,
        own_velocity: &Vector3<f64>,
    ) -> PointResult {
        let d = &self.distances[i];
        let Some(min_distance) = d.min_distance_m else {
            self.estimators[i].update(stamp_ns, None);
            return PointResult::default();
        };
        let [x, y, z] = d.closest_point_in_camera_m;
        let closest_in_world =
            self.world_from_camera * Point3::new(f64::from(x), f64::from(y), f64::from(z));
        let [rx, ry, rz] = d.repulsive_in_camera_m_s;
        let repulsive = self.world_from_camera.rotation
            * Vector3::new(f64::from(rx), f64::from(ry), f64::from(rz));
        let pixels_in_range = d.pixels_in_range;
        let seen = (min_distance, closest_in_world, repulsive, pixels_in_range);
        self.point_result_seen(i, stamp_ns, seen, own_velocity)
    }

    /// Point `i`'s result from what the kernel saw of it (minimum distance, closest point
    /// and repulsion in the world frame, pixels in range): the obstacle-velocity estimate
    /// updated, the repulsion rotated by it when configured. One camera or several.
    pub(crate) fn point_result_seen(
        &mut self,
        i: usize,
        stamp_ns: u64,
        (min_distance, closest_in_world, repulsive, pixels_in_range): (
            f32,
            Point3<f64>,
            Vector3<f64>,
            u32,
        ),
        own_velocity: &Vector3<f64>,
    ) -> PointResult {
        let mut repulsive = repulsive;
        let velocity = self.estimators[i]
            .update(stamp_ns, Some(&closest_in_world))
            .unwrap_or_else(Vector3::zeros);
        if self.velocity_rotation {
            repulsive = rotate_repulsive(
                &repulsive,
                &velocity,
                self.robot_max_speed_m_s,
                own_velocity,
            );
        }
        PointResult {
            min_distance_m: Some(f64::from(min_distance)),
            closest_in_world,
            repulsive_in_world_m_s: repulsive,
            obstacle_velocity_in_world_m_s: velocity,
            pixels_in_range,
            blind: false,
        }
    }
}

/// Valid (> 0) pixels of `frame`: rows in parallel, each counted with wrapping lane sums so
/// it vectorises (a checked `count()` does not in the dev profile).
fn count_valid(frame: &DepthFrame) -> usize {
    let width = (frame.width() as usize).max(1);
    frame
        .depth_m()
        .par_chunks(width)
        .map(|row| {
            row.iter()
                .fold(0u32, |n, &d| n.wrapping_add(u32::from(d > 0.0))) as usize
        })
        .sum()
}
