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
//! With `noise = false` only step 4 applies (to the true depth). The Gaussian draws of frame
//! k, row v are a window of a pool of 2²⁰ standard normals drawn once from the seed's ChaCha8
//! stream, at an offset hashed from (seed, k, v); dropout coins come from a ChaCha8 stream
//! keyed by (seed, k, v). The output depends only on the input, the seed and the frame
//! index — not on thread count or call order.
//!
//! Speed without changing a bit: z'' depends only on the integer k = round(S / z'), so
//! `new` tabulates the final value in_range(S/k) for every k that can land in range, and the
//! per-pixel work is one pool read, σ_z, one division and a table look-up (k beyond
//! the table falls back to the formula). Without edge dropouts the frame is processed in
//! place (the scratch copy is only needed for the edge test).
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

/// The sensor model; `new` allocates the scratch copy used for edge detection and the
/// disparity-count table.
#[derive(Debug, Clone)]
pub struct KinectNoise {
    cfg: KinectConfig,
    /// S = steps·fx·b, metres·(disparity steps).
    disparity_scale: f64,
    /// in_range(S/k) as f32 for disparity counts k = 0, 1, … (0 for k = 0); every k at or
    /// beyond the end that is not covered reads through the formula.
    depth_of_steps: Vec<f32>,
    clean: Vec<f32>,
    /// Standard normal draws from the ChaCha8 stream of the seed, made once in `new`; each
    /// row of each frame reads a contiguous window of it at a pseudo-random offset keyed by
    /// (seed, frame, row). One table read per pixel instead of a ChaCha8 draw plus the
    /// ziggurat sampler (which cost ~3 ms of a VGA frame).
    normals: Vec<f64>,
}

/// Length of the pool of standard normal draws (8 MiB). Large against one row (640) and
/// one test patch over many frames (24 · 100 · 100), so windows drawn at random offsets
/// are practically independent.
const NORMAL_POOL: usize = 1 << 20;

/// Longest disparity-count table (f32 entries); only a tiny `min_range_m` reaches it.
const MAX_STEPS_TABLE: usize = 1 << 16;

impl KinectNoise {
    /// Validates the config and sizes the scratch buffer for its image.
    pub fn new(cfg: &KinectConfig) -> Result<Self, SimError> {
        cfg.validate()?;
        let disparity_scale = cfg.disparity_steps_per_px * cfg.fx * cfg.baseline_m;
        let mut this = Self {
            cfg: cfg.clone(),
            disparity_scale,
            depth_of_steps: Vec::new(),
            clean: vec![0.0; cfg.width as usize * cfg.height as usize],
            normals: Vec::new(),
        };
        let pool = NORMAL_POOL.max(2 * cfg.width as usize);
        let mut rng = row_rng(cfg.seed, u64::MAX, u64::MAX);
        this.normals = (0..pool).map(|_| rng.sample(StandardNormal)).collect();
        // S/k falls with k: past the first k whose depth reads below the range, all do.
        let min_z = cfg.min_range_m as f32;
        this.depth_of_steps.push(0.0);
        for k in 1..MAX_STEPS_TABLE {
            let z_m = disparity_scale / k as f64;
            this.depth_of_steps.push(this.in_range(z_m as f32));
            if (z_m as f32) < min_z {
                break;
            }
        }
        Ok(this)
    }

    /// Step 4: the depth if within [min_range_m, max_range_m], else 0.
    #[inline]
    fn in_range(&self, z_m: f32) -> f32 {
        let (min_z, max_z) = (self.cfg.min_range_m as f32, self.cfg.max_range_m as f32);
        if z_m >= min_z && z_m <= max_z {
            z_m
        } else {
            0.0
        }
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

    /// Errors unless `frame` has the configured image size.
    fn check_size(&self, frame: &DepthFrame) -> Result<(), SimError> {
        let (w, h) = (self.cfg.width, self.cfg.height);
        if frame.width() != w || frame.height() != h {
            return Err(SimError::FrameSize {
                width: frame.width(),
                height: frame.height(),
                expected_width: w,
                expected_height: h,
            });
        }
        Ok(())
    }

    /// Applies the sensor model to an ideal frame (planar depth, metres, 0 = no hit) in
    /// place. `frame_index` selects the noise stream (frame k of a session). No allocation.
    pub fn apply(&mut self, frame: &mut DepthFrame, frame_index: u64) -> Result<(), SimError> {
        self.check_size(frame)?;
        if !self.cfg.noise {
            let this = &*self;
            frame
                .depth_m_mut()
                .iter_mut()
                .for_each(|z| *z = this.in_range(*z));
            return Ok(());
        }
        let width = self.cfg.width as usize;
        let seed = self.cfg.seed;
        if !self.cfg.edge_dropouts {
            let this = &*self;
            frame
                .depth_m_mut()
                .par_chunks_mut(width)
                .enumerate()
                .for_each(|(v, row)| {
                    let normals = this.row_normals(frame_index, v, row.len());
                    this.noisy_row(row, normals);
                });
            return Ok(());
        }
        self.clean.copy_from_slice(frame.depth_m());
        let (clean, this) = (&self.clean, &*self);
        let (jump_m, p_drop) = (
            self.cfg.edge_jump_m as f32,
            self.cfg.edge_dropout_probability,
        );
        frame
            .depth_m_mut()
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                let mut rng = row_rng(seed, frame_index, v as u64);
                let normals = this.row_normals(frame_index, v, row.len());
                let clean_row = &clean[v * width..(v + 1) * width];
                for (u, (out, &z)) in row.iter_mut().zip(clean_row).enumerate() {
                    if !(z > 0.0) {
                        *out = 0.0;
                        continue;
                    }
                    let z_m = this.quantised_depth_m(z, normals[u]);
                    let dropped = is_edge(clean, width, u, v, jump_m) && rng.gen::<f64>() < p_drop;
                    *out = if dropped { 0.0 } else { z_m };
                }
            });
        Ok(())
    }

    /// [`Self::apply`], then the millimetre quantisation of a 16-bit sensor
    /// ([`ca_depth::DepthFrame::quantise_mm`]): the frame ends in whole millimetres and `mm`
    /// (resized to the pixel count) holds them. Bit-identical to the two calls in a row, but
    /// without dropouts each row is quantised right after its noise, while it is in cache.
    pub fn apply_quantised_mm(
        &mut self,
        frame: &mut DepthFrame,
        frame_index: u64,
        mm: &mut Vec<u16>,
    ) -> Result<(), SimError> {
        if !self.cfg.noise || self.cfg.edge_dropouts {
            self.apply(frame, frame_index)?;
            frame.quantise_mm(mm);
            return Ok(());
        }
        self.check_size(frame)?;
        let (w, h) = (self.cfg.width, self.cfg.height);
        let width = w as usize;
        mm.clear();
        mm.resize(width * h as usize, 0);
        let this = &*self;
        frame
            .depth_m_mut()
            .par_chunks_mut(width)
            .zip(mm.par_chunks_mut(width))
            .enumerate()
            .for_each(|(v, (row, mm_row))| {
                let normals = this.row_normals(frame_index, v, row.len());
                this.noisy_row(row, normals);
                ca_depth::quantise_mm_slice(row, mm_row);
            });
        Ok(())
    }

    /// Steps 1, 2 and 4 over one row without dropouts, in place. The draws are serial (one
    /// per valid pixel, in column order), the arithmetic is not: the row goes in chunks,
    /// first drawing a chunk's normals, then computing every pixel's S/z' in a loop without
    /// branches or a dependency between pixels (so it vectorises and the divisions overlap),
    /// then rounding and looking up. Bit-identical to [`Self::quantised_depth_m`] per pixel.
    fn noisy_row(&self, row: &mut [f32], row_normals: &[f64]) {
        const CHUNK: usize = 64;
        let mut counts = [0.0_f64; CHUNK];
        let c = &self.cfg;
        let (a, q, z0) = (
            c.axial_sigma_const_m,
            c.axial_sigma_quad_per_m,
            c.axial_sigma_offset_m,
        );
        let scale = self.disparity_scale;
        let table = &self.depth_of_steps[..];
        let limit = table.len() as f64 - 0.5;
        let Some(last) = table.len().checked_sub(1) else {
            row.fill(0.0);
            return;
        };
        for (cells, draws) in row.chunks_mut(CHUNK).zip(row_normals.chunks(CHUNK)) {
            // x = S / z' with z' = z + σ_z(z)·n, the same operations as `quantised_depth_m`;
            // x = −1 for a pixel without depth (z ≤ 0 or NaN). Then x > 0 ⇔ a valid pixel
            // with z' > 0 (S > 0; z' ≤ 0 or NaN gives x ≤ 0 or NaN).
            for ((x, &z), &n) in counts.iter_mut().zip(cells.iter()).zip(draws) {
                let z_m = f64::from(z);
                let d = z_m - z0;
                let steps = scale / (z_m + (a + q * (d * d)) * n);
                *x = if z > 0.0 { steps } else { -1.0 };
            }
            // Steps in the table: rounded (half away from zero) and looked up, without
            // branches or a saturating cast, so the loop vectorises with gathers.
            let mut beyond = false;
            for (z, &x) in cells.iter_mut().zip(counts.iter()) {
                let in_table = x > 0.0 && x < limit;
                beyond |= x >= limit;
                let k = round_half_away_index(if in_table { x } else { 0.0 });
                let looked_up = table[k.min(last)];
                *z = if in_table { looked_up } else { 0.0 };
            }
            // Rare: more steps than the table holds (nearer than its last entry).
            if beyond {
                for (z, &x) in cells.iter_mut().zip(counts.iter()) {
                    if x >= limit {
                        *z = self.in_range((scale / x.round()) as f32);
                    }
                }
            }
        }
    }

    /// Steps 1, 2 and 4 of the model for one pixel of true depth `z` > 0 (m) and standard
    /// normal draw `n`.
    #[inline]
    fn quantised_depth_m(&self, z: f32, n: f64) -> f32 {
        let z_m = f64::from(z);
        let noisy = z_m + self.axial_sigma_m(z_m) * n;
        if !(noisy > 0.0) {
            return 0.0;
        }
        let x = self.disparity_scale / noisy;
        let table = &self.depth_of_steps;
        if x < table.len() as f64 - 0.5 {
            // round(x) for 0 ≤ x < 2⁵²: x − trunc(x) is exact, so this is round-half-away.
            let t = x as usize;
            let k = t + usize::from(x - t as f64 >= 0.5);
            if let Some(&z) = table.get(k) {
                return z;
            }
        }
        let steps = x.round();
        if steps >= 1.0 {
            self.in_range((self.disparity_scale / steps) as f32)
        } else {
            0.0
        }
    }
}

impl KinectNoise {
    /// The window of the normal pool that row `v` of frame `frame_index` uses (`len` draws).
    fn row_normals(&self, frame_index: u64, v: usize, len: usize) -> &[f64] {
        let key = self.cfg.seed
            ^ frame_index.wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (v as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
        let span = (self.normals.len() - len) as u64;
        let offset = (splitmix64(key) % span.max(1)) as usize;
        &self.normals[offset..offset + len]
    }
}

/// round(x) half away from zero, as an index, for 0 ≤ x < 2⁵¹: the 1.5·2⁵² trick rounds to
/// the nearest integer with ties to even and leaves it in the low mantissa bits; a tie that
/// went down (x − n = ½, exact here) goes up instead.
#[inline(always)]
fn round_half_away_index(x: f64) -> usize {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    let y = x + MAGIC;
    let n = y - MAGIC;
    let k = y
        .to_bits()
        .wrapping_sub(MAGIC.to_bits())
        .wrapping_add(u64::from(x - n == 0.5));
    k as usize
}

/// SplitMix64's finaliser: a well-mixed 64-bit hash of `x`.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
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

#[cfg(test)]
mod tests {
    use super::round_half_away_index;

    /// Against libm's `round` (half away from zero) on every tie up to 5000 steps, their
    /// neighbours and a dense sweep.
    #[test]
    fn index_rounding_matches_libm_round() {
        let mut xs = vec![0.0, 0.25, 0.5, 1e-300, 2f64.powi(40) + 0.5];
        for k in 0..5000u32 {
            let tie = f64::from(k) + 0.5;
            let (below, above) = (
                f64::from_bits(tie.to_bits() - 1),
                f64::from_bits(tie.to_bits() + 1),
            );
            xs.extend([tie, below, above, f64::from(k)]);
        }
        xs.extend((0..100_000).map(|i| f64::from(i) * 0.0137));
        for x in xs {
            assert_eq!(round_half_away_index(x), x.round() as usize, "x = {x:e}");
        }
    }
}
