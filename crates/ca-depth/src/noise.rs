//! The depth sensor's noise bound, for the filters that must tell a measurement of a known
//! surface (the robot, the table) from an obstacle in front of it.
//!
//! A structured-light sensor (Kinect) measures disparity in sub-pixel steps: the depth of a
//! surface at true planar depth z reads z + σ_z(z)·n, then rounded to the disparity grid,
//! with σ_z(z) = a + b·(z − z₀)² (Khoshelham & Elberink 2012, SPEC §6) and the grid step
//! Δz(z) = z²/S, S = steps per pixel · f · baseline. The reading lies within
//! [`DepthNoise::bound_m`] = Δz/2 + k·σ_z of the truth except with the Gaussian tail
//! probability beyond k (k = 6: about 10⁻⁹ per pixel and frame, i.e. about once an hour for
//! 10⁴ robot pixels at 30 Hz). A filter whose margin is below that bound at some depth lets
//! the sensor's own noise through as obstacles there (issue 17: a second Kinect at 2.8 m
//! from the arm, σ_z ≈ 12 mm, Δz ≈ 23 mm, against the self-filter's 0.04 m margin).

/// A depth sensor's axial noise and disparity quantisation (all metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNoise {
    /// σ_z's constant term a, metres.
    pub sigma_const_m: f64,
    /// σ_z's quadratic coefficient b, 1/m.
    pub sigma_quad_per_m: f64,
    /// σ_z's offset z₀, metres.
    pub sigma_offset_m: f64,
    /// Disparity scale S (steps per pixel · f in pixels · baseline in metres), metres:
    /// Δz(z) = z²/S; `f64::INFINITY` for a sensor without disparity quantisation.
    pub disparity_scale_m: f64,
}

impl DepthNoise {
    /// Axial standard deviation σ_z at planar depth `depth_m`, metres.
    pub fn sigma_m(&self, depth_m: f64) -> f64 {
        let dz = depth_m - self.sigma_offset_m;
        self.sigma_const_m + self.sigma_quad_per_m * dz * dz
    }

    /// Half the disparity grid step at `depth_m`, metres: the largest rounding error.
    pub fn half_step_m(&self, depth_m: f64) -> f64 {
        0.5 * depth_m * depth_m / self.disparity_scale_m
    }

    /// Δz/2 + `sigmas`·σ_z at planar depth `depth_m`, metres: how far a reading of a
    /// surface at that depth may lie from it (in planar depth) at `sigmas` standard
    /// deviations.
    pub fn bound_m(&self, depth_m: f64, sigmas: f64) -> f64 {
        self.half_step_m(depth_m) + sigmas * self.sigma_m(depth_m)
    }

    /// Whether every parameter is finite (S may be +∞) and none is negative.
    pub fn is_valid(&self) -> bool {
        let finite = [
            self.sigma_const_m,
            self.sigma_quad_per_m,
            self.sigma_offset_m,
        ];
        finite.iter().all(|v| v.is_finite())
            && self.sigma_const_m >= 0.0
            && self.sigma_quad_per_m >= 0.0
            && self.disparity_scale_m > 0.0
            && !self.disparity_scale_m.is_nan()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Kinect defaults of SPEC §6 by hand: at z = 2.8 m σ_z = 0.0012 + 0.0019·2.4² =
    /// 0.012144 m, Δz/2 = 2.8²/(2·8·575.8·0.075) = 0.011347 m.
    #[test]
    fn bound_of_the_kinect_model_at_2_8_m() {
        let n = DepthNoise {
            sigma_const_m: 0.0012,
            sigma_quad_per_m: 0.0019,
            sigma_offset_m: 0.4,
            disparity_scale_m: 8.0 * 575.8 * 0.075,
        };
        assert!((n.sigma_m(2.8) - 0.012144).abs() < 1e-9);
        assert!((n.half_step_m(2.8) - 0.011347).abs() < 1e-6);
        assert!((n.bound_m(2.8, 6.0) - (0.011347 + 6.0 * 0.012144)).abs() < 1e-6);
        assert!(n.is_valid());
        assert!(!DepthNoise {
            sigma_const_m: -1.0,
            ..n
        }
        .is_valid());
    }
}
