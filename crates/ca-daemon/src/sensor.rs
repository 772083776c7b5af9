//! The simulated depth sensor: render the scene with the arm, apply the Kinect model, apply
//! injected faults, quantise to millimetres (what a Kinect delivers and what is recorded, so
//! replaying the recording gives the very frame perception saw).

use anyhow::{Context, Result};
use ca_control::{CapturedFrame, DepthSource};
use ca_depth::Camera;
use ca_sim::{DepthRenderer, KinectNoise};
use nalgebra::Isometry3;

use crate::config::{Config, FaultConfig};
use crate::plant::SimScene;

/// Simulated Kinect: a [`DepthSource`] rendering the simulated plant's scene.
#[derive(Debug)]
pub struct SimSensor {
    camera: Camera,
    world_from_camera: Isometry3<f64>,
    renderer: DepthRenderer,
    noise: KinectNoise,
    faults: FaultConfig,
    frame_index: u64,
}

impl SimSensor {
    /// Builds the sensor of `config.camera`.
    pub fn new(
        config: &Config,
        camera: &Camera,
        world_from_camera: &Isometry3<f64>,
    ) -> Result<Self> {
        Self::with_kinect(config, &config.camera, camera, world_from_camera)
    }

    /// Builds the sensor of `kinect` (one of the session's cameras, its own noise seed);
    /// fault injection from `config.faults` as for every camera.
    pub fn with_kinect(
        config: &Config,
        kinect: &ca_sim::KinectConfig,
        camera: &Camera,
        world_from_camera: &Isometry3<f64>,
    ) -> Result<Self> {
        let noise = KinectNoise::new(kinect).context("key `camera`")?;
        Ok(Self {
            camera: camera.clone(),
            world_from_camera: *world_from_camera,
            renderer: DepthRenderer::new(camera, world_from_camera),
            noise,
            faults: config.faults.clone(),
            frame_index: 0,
        })
    }
}

impl DepthSource for SimSensor {
    type Scene = SimScene;

    fn camera(&self) -> &Camera {
        &self.camera
    }

    fn world_from_camera(&self) -> &Isometry3<f64> {
        &self.world_from_camera
    }

    /// Captures the frame at `t_ns` of `scene` into `frame` (same size as the camera);
    /// `false` during an injected stall.
    fn capture(&mut self, t_ns: u64, scene: &SimScene, frame: &mut CapturedFrame) -> Result<bool> {
        let (out, mm) = (&mut frame.depth, &mut frame.mm);
        frame.stamp_ns = t_ns;
        let index = self.frame_index;
        self.frame_index += 1;
        let t_s = t_ns as f64 * 1e-9;
        if in_window(
            t_s,
            self.faults.inject_stall_start_s,
            self.faults.inject_stall_duration_s,
        ) {
            return Ok(false);
        }
        self.renderer
            .render(&scene.world, &scene.robot_in_world, out)?;
        // The Kinect model, then whole millimetres exactly as the recording stores the frame.
        self.noise.apply_quantised_mm(out, index, mm)?;
        if in_window(
            t_s,
            self.faults.inject_nan_start_s,
            self.faults.inject_nan_duration_s,
        ) {
            out.depth_m_mut().fill(f32::NAN);
            out.quantise_mm(mm);
        }
        Ok(true)
    }
}

fn in_window(t_s: f64, start_s: f64, duration_s: f64) -> bool {
    start_s >= 0.0 && t_s >= start_s && t_s < start_s + duration_s
}
