//! Perception with several cameras (issue 17): each camera's frame is self-filtered (and
//! support-filtered) with the arm at its own capture time and kept as that camera's latest
//! frame; the distances come from [`MultiCameraKernel`] under the clearing rule, another
//! camera's latest frame clearing only while it is at most
//! `perception.clearing_max_age_ms` older than the frame being processed.
//!
//! A frame of camera k recomputes camera k's contributions at the control points' positions
//! at its capture time (cleared by the others' latest frames) and joins them with the other
//! cameras' contributions from their own latest frames, so a set of one frame per camera
//! costs one scan per camera. A camera without a frame yet contributes nothing (its frame
//! reads all removed). With one camera none of this runs: [`Perception`] keeps its
//! single-camera path.
//!
//! Child module of `perception` (it reads the stage's fields); no allocation per frame.

use anyhow::{bail, Context, Result};
use ca_depth::{
    Camera, CameraInput, CameraRig, DepthFrame, DepthNoise, MultiCameraKernel, MultiCandidateSet,
    MultiPointDistance, RepulsionParams, SelfFilter, WorldSphere, MAX_CAMERAS, REMOVED_M,
};
use nalgebra::{Isometry3, Point3, Vector3};

use super::{count_valid, Perception, PerceptionResult, PointResult, MAX_POINTS};
use crate::settings::PerceptionConfig;
use crate::support::SupportFilter;

/// One camera beyond the first: its filters and latest filtered frame.
#[derive(Debug)]
pub(super) struct ExtraCamera {
    camera_from_world: Isometry3<f64>,
    self_filter: SelfFilter,
    support: SupportFilter,
    filtered: DepthFrame,
    mask: Vec<u8>,
    min_valid_pixels: usize,
}

/// The state of several cameras (camera 0's filters and frame stay in [`Perception`]).
#[derive(Debug)]
pub(super) struct Cameras {
    kernel: MultiCameraKernel,
    extra: Vec<ExtraCamera>,
    /// Capture time of every camera's latest frame, ns.
    stamps_ns: [Option<u64>; MAX_CAMERAS],
    max_age_ns: u64,
    spheres: Vec<WorldSphere>,
    out: Vec<MultiPointDistance>,
    free_space_margin_m: f64,
    self_filter_margin_m: f64,
    /// Per-cycle distances (issue 19): every camera's latest candidates, copied into each
    /// frame's package.
    per_cycle: Option<Box<MultiCandidateSet>>,
}

impl Cameras {
    /// The cameras 1.. of a rig whose camera 0 is `first`.
    pub(super) fn new(
        config: &PerceptionConfig,
        first: (&Camera, &Isometry3<f64>),
        others: &[(Camera, Isometry3<f64>)],
        points: usize,
    ) -> Result<Cameras> {
        if others.len() + 1 > MAX_CAMERAS {
            bail!(
                "{} cameras configured, at most {MAX_CAMERAS} are supported",
                others.len() + 1
            );
        }
        let age = config.clearing_max_age_ms;
        if !(age.is_finite() && age >= 0.0) {
            bail!("key `perception.clearing_max_age_ms` must be finite and ≥ 0, got {age}");
        }
        let mut cameras = vec![first.0.clone()];
        let mut poses = vec![*first.1];
        let mut extra = Vec::with_capacity(others.len());
        for (camera, world_from_camera) in others {
            cameras.push(camera.clone());
            poses.push(*world_from_camera);
            let intr = camera.intrinsics();
            let mut filtered = DepthFrame::new(intr.width, intr.height);
            filtered.depth_m_mut().fill(REMOVED_M);
            extra.push(ExtraCamera {
                camera_from_world: world_from_camera.inverse(),
                self_filter: SelfFilter::new(camera, config.self_filter_margin_m)
                    .context("key `perception.self_filter_margin_m`")?,
                support: SupportFilter::new(
                    camera,
                    world_from_camera,
                    config.support_plane_z_m,
                    config.support_filter,
                ),
                filtered,
                mask: vec![0; (intr.width * intr.height) as usize],
                min_valid_pixels: (config.min_valid_fraction.clamp(0.0, 1.0)
                    * f64::from(intr.width * intr.height))
                    as usize,
            });
        }
        let params = RepulsionParams {
            rho_m: config.rho_m as f32,
            alpha: config.alpha as f32,
            v_max_m_s: config.v_max_m_s as f32,
        };
        let kernel = MultiCameraKernel::new(
            CameraRig::new(&cameras, &poses),
            params,
            config.free_space_margin_m,
            config.self_filter_margin_m,
            MAX_POINTS,
        )
        .context("keys `perception.free_space_margin_m`, `perception.self_filter_margin_m`")?;
        Ok(Cameras {
            kernel,
            extra,
            stamps_ns: [None; MAX_CAMERAS],
            max_age_ns: (age * 1e6) as u64,
            spheres: vec![WorldSphere::default(); points],
            out: vec![MultiPointDistance::default(); points],
            free_space_margin_m: config.free_space_margin_m,
            self_filter_margin_m: config.self_filter_margin_m,
            per_cycle: None,
        })
    }

    /// Switches on the per-frame candidate extraction of every camera (room for two lane
    /// blocks per image block each); returns an empty package like the ones perception
    /// fills (the one allocation of a package).
    pub(super) fn enable_per_cycle(
        &mut self,
        params: &RepulsionParams,
    ) -> Result<MultiCandidateSet> {
        let rig = self.kernel.rig().clone();
        let max_blocks = (0..rig.len())
            .map(|k| {
                let c = rig.camera(k);
                2 * (c.width() as usize).div_ceil(8) * c.height() as usize
            })
            .max()
            .unwrap_or(0);
        let set = MultiCandidateSet::new(
            rig,
            *params,
            self.free_space_margin_m,
            self.self_filter_margin_m,
            MAX_POINTS,
            max_blocks,
        )
        .context("cannot build the per-cycle candidate sets")?;
        let package = set.clone();
        self.per_cycle = Some(Box::new(set));
        Ok(package)
    }
}

impl Perception {
    /// Builds the stage for several cameras (`cameras[0]` plays the single camera's part:
    /// [`Perception::process`] is camera 0's frame). One camera: the single-camera stage.
    pub fn with_cameras(
        config: &PerceptionConfig,
        chain: ca_kin::Chain,
        cameras: &[(Camera, Isometry3<f64>)],
    ) -> Result<Self> {
        let Some((first, others)) = cameras.split_first() else {
            bail!("no camera configured");
        };
        let mut stage = Perception::new(config, chain, &first.0, first.1)?;
        if !others.is_empty() {
            let n = stage.points.len();
            let multi = Cameras::new(config, (&first.0, &first.1), others, n)?;
            stage.multi = Some(Box::new(multi));
            // Nothing seen yet by camera 0 either: all removed, neither blind nor obstacle.
            stage.filtered.depth_m_mut().fill(REMOVED_M);
        }
        Ok(stage)
    }

    /// Lets camera `k`'s self-filter and support filter follow its sensor's noise at
    /// `config.noise_margin_sigmas` standard deviations (issue 17, [`DepthNoise`]): where the
    /// configured margins already cover the bound nothing changes. Unknown `k`: nothing.
    /// Errors on an invalid model or sigma count.
    pub fn set_depth_noise(
        &mut self,
        k: usize,
        noise: &DepthNoise,
        config: &PerceptionConfig,
    ) -> Result<()> {
        let sigmas = config.noise_margin_sigmas;
        let (camera, world_from_camera, filter, support) = match (k, self.multi.as_mut()) {
            (0, _) => (
                self.kernel.camera().clone(),
                self.world_from_camera,
                &mut self.self_filter,
                &mut self.support,
            ),
            (k, Some(m)) if k <= m.extra.len() => {
                let rig = m.kernel.rig();
                let (camera, pose) = (rig.camera(k).clone(), *rig.world_from_camera(k));
                let c = &mut m.extra[k - 1];
                (camera, pose, &mut c.self_filter, &mut c.support)
            }
            _ => return Ok(()),
        };
        filter
            .set_noise_tolerance(noise, sigmas)
            .context("key `perception.noise_margin_sigmas` or the camera's noise model")?;
        support.widen_for_noise(
            &camera,
            &world_from_camera,
            config.support_plane_z_m,
            noise,
            sigmas,
        );
        Ok(())
    }

    /// Number of cameras.
    pub fn camera_count(&self) -> usize {
        self.multi.as_ref().map_or(1, |m| m.extra.len() + 1)
    }

    /// The mask of camera `k`'s last processed frame (see [`Perception::mask`]).
    pub fn camera_mask(&self, k: usize) -> &[u8] {
        match (k, &self.multi) {
            (0, _) | (_, None) => &self.mask,
            (k, Some(m)) => m.extra.get(k - 1).map_or(&self.mask, |c| &c.mask),
        }
    }

    /// Camera `k`'s latest frame after the self-filter and the support filter, as the
    /// kernel got it (see [`Perception::filtered_frame`]).
    pub fn camera_filtered_frame(&self, k: usize) -> &DepthFrame {
        match (k, &self.multi) {
            (0, _) | (_, None) => &self.filtered,
            (k, Some(m)) => m.extra.get(k - 1).map_or(&self.filtered, |c| &c.filtered),
        }
    }

    /// Processes camera `k`'s frame captured at `stamp_ns` with the arm at
    /// `q_at_capture_rad` (k = 0 with one camera: [`Perception::process`]).
    pub fn process_camera(
        &mut self,
        k: usize,
        frame: &DepthFrame,
        stamp_ns: u64,
        q_at_capture_rad: &[f64; 7],
        out: &mut PerceptionResult,
    ) {
        let Some(mut multi) = self.multi.take() else {
            if k == 0 {
                self.process(frame, stamp_ns, q_at_capture_rad, out);
            } else {
                *out = PerceptionResult {
                    stamp_ns,
                    invalid: true,
                    ..PerceptionResult::default()
                };
            }
            return;
        };
        self.process_multi(&mut multi, k, frame, stamp_ns, q_at_capture_rad, out);
        self.multi = Some(multi);
    }

    fn process_multi(
        &mut self,
        multi: &mut Cameras,
        k: usize,
        frame: &DepthFrame,
        stamp_ns: u64,
        q_at_capture_rad: &[f64; 7],
        out: &mut PerceptionResult,
    ) {
        out.stamp_ns = stamp_ns;
        out.count = self.points.len();
        out.invalid = false;
        out.blind = false;
        if let Some((c, _)) = self.candidates.as_mut() {
            c.valid = false;
            c.stamp_ns = stamp_ns;
        }
        if k > multi.extra.len() {
            out.invalid = true;
            return;
        }
        let min_valid = match k {
            0 => self.min_valid_pixels,
            k => multi.extra[k - 1].min_valid_pixels,
        };
        if count_valid(frame) < min_valid {
            out.invalid = true;
            return;
        }
        self.chain.forward(q_at_capture_rad, &mut self.poses);
        let (camera_from_world, filter, support, filtered, mask) = match k {
            0 => (
                &self.camera_from_world,
                &mut self.self_filter,
                &self.support,
                &mut self.filtered,
                &mut self.mask,
            ),
            k => {
                let c = &mut multi.extra[k - 1];
                (
                    &c.camera_from_world,
                    &mut c.self_filter,
                    &c.support,
                    &mut c.filtered,
                    &mut c.mask,
                )
            }
        };
        self.chain
            .collision_primitives(&self.poses, camera_from_world, &mut self.primitives);
        match filter.apply(frame, &self.primitives, filtered, mask) {
            Ok(n) => out.robot_pixels = n as u32,
            Err(_) => {
                out.invalid = true;
                return;
            }
        }
        support.apply(filtered, mask);
        multi.stamps_ns[k] = Some(stamp_ns);
        self.points
            .positions_in_world(&self.poses, &mut self.centers_in_world);
        for (i, (s, c)) in multi
            .spheres
            .iter_mut()
            .zip(&self.centers_in_world)
            .enumerate()
        {
            *s = WorldSphere {
                center_in_world_m: c.coords.into(),
                radius_m: self.points.radius_m(i),
            };
        }
        let n = multi.extra.len() + 1;
        let stamps = multi.stamps_ns;
        let max_age = multi.max_age_ns;
        let clears = |j: usize| stamps[j].is_some_and(|s| s + max_age >= stamp_ns);
        let inputs: [CameraInput<'_>; MAX_CAMERAS] = std::array::from_fn(|j| CameraInput {
            frame: match j {
                0 => &self.filtered,
                j => &multi.extra[(j - 1).min(n - 2)].filtered,
            },
            clears: j < n && clears(j),
        });
        if multi
            .kernel
            .compute_camera(k, &inputs[..n], &multi.spheres, &mut multi.out)
            .is_err()
        {
            out.invalid = true;
            return;
        }
        let clears: [bool; MAX_CAMERAS] = std::array::from_fn(|j| inputs[j].clears);
        let extracted = match (multi.per_cycle.as_deref_mut(), self.candidates.as_ref()) {
            (Some(set), Some((_, margins))) => {
                set.set_clears(&clears[..n]);
                set.extract(k, inputs[k].frame, stamp_ns, &multi.spheres, margins)
                    .is_ok()
            }
            _ => false,
        };
        self.finish_multi(multi, stamp_ns, out);
        if let (Some(set), Some((c, _))) =
            (multi.per_cycle.as_deref_mut(), self.candidates.as_mut())
        {
            if let Some(package) = c.multi.as_deref_mut() {
                package.copy_from(set);
                c.valid = extracted && !out.invalid;
            }
        }
    }

    /// The per-point results from the joined distances.
    fn finish_multi(&mut self, multi: &Cameras, stamp_ns: u64, out: &mut PerceptionResult) {
        let dt_s = self
            .previous_stamp_ns
            .filter(|p| *p < stamp_ns)
            .map(|p| (stamp_ns - p) as f64 * 1e-9);
        for i in 0..out.count {
            let own_velocity = dt_s.map_or_else(Vector3::zeros, |dt| {
                (self.centers_in_world[i] - self.previous_centers[i]) / dt
            });
            if let Some((c, _)) = self.candidates.as_mut() {
                if let Some(v) = c.own_velocity_in_world_m_s.get_mut(i) {
                    *v = own_velocity;
                }
            }
            let d = &multi.out[i];
            let result = self.point_result_world(i, d, stamp_ns, &own_velocity);
            let window = (d.window_pixels, d.blind_pixels);
            self.set_point(out, i, result, window);
        }
        self.previous_centers
            .copy_from_slice(&self.centers_in_world);
        self.previous_stamp_ns = Some(stamp_ns);
    }

    fn point_result_world(
        &mut self,
        i: usize,
        d: &MultiPointDistance,
        stamp_ns: u64,
        own_velocity: &Vector3<f64>,
    ) -> PointResult {
        let Some(min_distance) = d.min_distance_m else {
            self.estimators[i].update(stamp_ns, None);
            return PointResult::default();
        };
        let closest_in_world = Point3::from(d.closest_point_in_world_m);
        let repulsive = Vector3::from(d.repulsive_in_world_m_s);
        let seen = (min_distance, closest_in_world, repulsive, d.pixels_in_range);
        self.point_result_seen(i, stamp_ns, seen, own_velocity)
    }
}
