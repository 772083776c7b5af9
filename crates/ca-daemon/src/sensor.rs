//! The simulated depth sensor: render the scene with the arm, apply the Kinect model, apply
//! injected faults, quantise to millimetres (what a Kinect delivers and what is recorded, so
//! replaying the recording gives the very frame perception saw).

use anyhow::{Context, Result};
use ca_depth::{Camera, DepthFrame, Primitive};
use ca_sim::{DepthRenderer, KinectNoise, World};
use nalgebra::Isometry3;

use crate::config::{Config, FaultConfig};

/// What one capture produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Capture {
    /// A frame is in the output buffer.
    Frame,
    /// Injected stall: the sensor delivers nothing.
    Stalled,
}

/// Simulated Kinect.
#[derive(Debug)]
pub struct SimSensor {
    renderer: DepthRenderer,
    noise: KinectNoise,
    faults: FaultConfig,
    frame_index: u64,
    mm: Vec<u16>,
}

impl SimSensor {
    /// Builds the sensor of `config.camera`.
    pub fn new(
        config: &Config,
        camera: &Camera,
        world_from_camera: &Isometry3<f64>,
    ) -> Result<Self> {
        let noise = KinectNoise::new(&config.camera).context("key `camera`")?;
        let n = (camera.width() * camera.height()) as usize;
        Ok(Self {
            renderer: DepthRenderer::new(camera, world_from_camera),
            noise,
            faults: config.faults.clone(),
            frame_index: 0,
            mm: Vec::with_capacity(n),
        })
    }

    /// Captures the frame at `t_ns` into `out` (same size as the camera).
    pub fn capture(
        &mut self,
        t_ns: u64,
        world: &World,
        robot_in_world: &[Primitive],
        out: &mut DepthFrame,
    ) -> Result<Capture> {
        let index = self.frame_index;
        self.frame_index += 1;
        let t_s = t_ns as f64 * 1e-9;
        if in_window(
            t_s,
            self.faults.inject_stall_start_s,
            self.faults.inject_stall_duration_s,
        ) {
            return Ok(Capture::Stalled);
        }
        self.renderer.render(world, robot_in_world, out)?;
        // The Kinect model, then whole millimetres exactly as the recording stores the frame.
        self.noise.apply_quantised_mm(out, index, &mut self.mm)?;
        if in_window(
            t_s,
            self.faults.inject_nan_start_s,
            self.faults.inject_nan_duration_s,
        ) {
            out.depth_m_mut().fill(f32::NAN);
            out.quantise_mm(&mut self.mm);
        }
        Ok(Capture::Frame)
    }

    /// The last frame as millimetres (valid after [`Capture::Frame`]).
    pub fn last_mm(&self) -> &[u16] {
        &self.mm
    }
}

fn in_window(t_s: f64, start_s: f64, duration_s: f64) -> bool {
    start_s >= 0.0 && t_s >= start_s && t_s < start_s + duration_s
}
