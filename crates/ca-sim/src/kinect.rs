//! The Kinect sensor model (SPEC §6), applied to an ideal rendered frame in place.
//!
//! Per valid pixel of true planar depth z (metres):
//! 1. axial noise: z' = z + σ_z(z)·n, n ~ N(0, 1), σ_z = a + c·(z − z0)² with the defaults
//!    a = 0.0012 m, c = 0.0019 m⁻¹, z0 = 0.4 m (Nguyen, Izadi, Lovell, "Modeling Kinect Sensor
//!    Noise", 3DIMPVT 2012);
//! 2. disparity quantisation: the Kinect measures disparity in 1/8 pixel steps, so with
//!    S = steps·f·b (f = fx, b the baseline) depth takes the values S/k, k integer:
//!    z'' = S / round(S / z'); the step is Δz ≈ z²/(8·f·b) (Khoshelham & Elberink, Sensors 2012);
//! 3. optional edge dropouts: a pixel with a 4-neighbour whose true depth differs by more than
//!    `edge_jump_m` (or is invalid) reads invalid with the configured probability;
//! 4. range: results outside [min_range_m, max_range_m] read 0 (invalid).
//!
//! With `noise = false` only step 4 applies (to the true depth). The random numbers of frame
//! k, row v come from a ChaCha8 stream keyed by (seed, k, v): the output depends only on the
//! input, the seed and the frame index — not on thread count or call order.
//!
//! The spread a flat surface shows is therefore σ_total = √(σ_z² + Δz²/12): quantisation adds
//! the variance of a uniform error over one step (Sheppard's correction, accurate here since
//! σ_z ≥ Δz/2 over 0.5–4 m, where the residual periodic term is below exp(−2π²/4) ≈ 0.7 %).

use ca_depth::DepthFrame;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use crate::config::KinectConfig;
use crate::error::SimError;

/// The sensor model; `new` allocates the scratch copy used for edge detection.
#[derive(Debug, Clone)]
pub struct KinectNoise {
    cfg: KinectConfig,
    /// S = steps·fx·b, metres·(disparity steps).
    disparity_scale: f64,
    clean: Vec<f32>,
}

impl KinectNoise {
    /// Validates the config and sizes the scratch buffer for its image.
    pub fn new(cfg: &KinectConfig) -> Result<Self, SimError> {
        cfg.validate()?;
        Ok(Self {
            cfg: cfg.clone(),
            disparity_scale: cfg.disparity_steps_per_px * cfg.fx * cfg.baseline_m,
            clean: vec![0.0; cfg.width as usize * cfg.height as usize],
        })
    }

    /// Axial noise σ_z at true depth `z_m`, metres.
    pub fn axial_sigma_m(&self, z_m: f64) -> f64 {
        let c = &self.cfg;
        c.axial_sigma_const_m + c.axial_sigma_quad_per_m * (z_m - c.axial_sigma_offset_m).powi(2)
    }

    /// Disparity quantisation step at depth `z_m`, metres: Δz = z²/S (first order).
    pub fn quantisation_step_m(&self, z_m: f64) -> f64 {
        z_m * z_m / self.disparity_scale
    }

    /// Expected per-pixel standard deviation on a flat surface at `z_m`: √(σ_z² + Δz²/12), m.
    pub fn expected_spread_m(&self, z_m: f64) -> f64 {
        let s = self.axial_sigma_m(z_m);
        let q = self.quantisation_step_m(z_m);
        (s * s + q * q / 12.0).sqrt()
    }

    /// Applies the sensor model to an ideal frame (planar depth, metres, 0 = no hit) in
    /// place. `frame_index` selects the noise stream (frame k of a session). No allocation.
    pub fn apply(&mut self, frame: &mut DepthFrame, frame_index: u64) -> Result<(), SimError> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        if frame.width() != w || frame.height() != h {
            return Err(SimError::FrameSize {
                width: frame.width(),
                height: frame.height(),
                expected_width: w,
                expected_height: h,
            });
        }
        let (min_z, max_z) = (self.cfg.min_range_m as f32, self.cfg.max_range_m as f32);
        let in_range = move |z: f32| if z >= min_z && z <= max_z { z } else { 0.0 };
        if !self.cfg.noise {
            frame
                .depth_m_mut()
                .iter_mut()
                .for_each(|z| *z = in_range(*z));
            return Ok(());
        }
        self.clean.copy_from_slice(frame.depth_m());
        let width = w as usize;
        let clean = &self.clean;
        let this = &*self;
        frame
            .depth_m_mut()
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                let mut rng = row_rng(this.cfg.seed, frame_index, v as u64);
                for (u, out) in row.iter_mut().enumerate() {
                    let z = clean[v * width + u];
                    if !(z > 0.0) {
                        *out = 0.0;
                        continue;
                    }
                    let mut z_m = this.noisy_depth_m(f64::from(z), &mut rng);
                    if this.cfg.edge_dropouts
                        && is_edge(clean, width, u, v, this.cfg.edge_jump_m as f32)
                        && rng.gen::<f64>() < this.cfg.edge_dropout_probability
                    {
                        z_m = 0.0;
                    }
                    *out = in_range(z_m as f32);
                }
            });
        Ok(())
    }

    /// Steps 1–2 of the model for one pixel.
    fn noisy_depth_m(&self, z_m: f64, rng: &mut ChaCha8Rng) -> f64 {
        let n: f64 = rng.sample(StandardNormal);
        let noisy = z_m + self.axial_sigma_m(z_m) * n;
        if !(noisy > 0.0) {
            return 0.0;
        }
        let steps = (self.disparity_scale / noisy).round();
        if steps >= 1.0 {
            self.disparity_scale / steps
        } else {
            0.0
        }
    }
}

/// The ChaCha8 stream of (seed, frame, row): the triple is the 256-bit key.
fn row_rng(seed: u64, frame_index: u64, row: u64) -> ChaCha8Rng {
    let mut key = [0_u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&frame_index.to_le_bytes());
    key[16..24].copy_from_slice(&row.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

/// Whether any 4-neighbour of (u, v) differs by more than `jump_m` or is invalid.
fn is_edge(clean: &[f32], width: usize, u: usize, v: usize, jump_m: f32) -> bool {
    let height = clean.len() / width;
    let z = clean[v * width + u];
    let differs = |uu: usize, vv: usize| {
        let n = clean[vv * width + uu];
        !(n > 0.0) || (n - z).abs() > jump_m
    };
    (u > 0 && differs(u - 1, v))
        || (u + 1 < width && differs(u + 1, v))
        || (v > 0 && differs(u, v - 1))
        || (v + 1 < height && differs(u, v + 1))
}
