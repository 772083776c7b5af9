//! Joint limits, joint samples and the position-limit velocity bound.

use serde::{Deserialize, Serialize};

use crate::error::TrajError;

/// Number of joints of the LWR IV.
pub const DOF: usize = 7;

/// Per-joint kinematic limits, joint space of the arm (index 0 = A1 … 6 = A7).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Velocity bound |q̇| ≤ this, rad/s.
    pub max_velocity_rad_s: [f64; DOF],
    /// Acceleration bound |q̈| ≤ this, rad/s².
    pub max_acceleration_rad_s2: [f64; DOF],
    /// Jerk bound |q⃛| ≤ this, rad/s³.
    pub max_jerk_rad_s3: [f64; DOF],
    /// Lower position limit, rad.
    pub position_min_rad: [f64; DOF],
    /// Upper position limit, rad.
    pub position_max_rad: [f64; DOF],
}

impl JointLimits {
    /// Checks that every velocity/acceleration/jerk bound is finite and > 0 and that every
    /// position range is finite and non-empty.
    pub fn validate(&self) -> Result<(), TrajError> {
        let bounds = [
            ("max_velocity_rad_s", &self.max_velocity_rad_s),
            ("max_acceleration_rad_s2", &self.max_acceleration_rad_s2),
            ("max_jerk_rad_s3", &self.max_jerk_rad_s3),
        ];
        for (name, values) in bounds {
            for (joint, &value) in values.iter().enumerate() {
                // `!(value > 0.0)` also catches NaN.
                if !value.is_finite() || value <= 0.0 {
                    return Err(TrajError::InvalidLimit { name, joint, value });
                }
            }
        }
        for joint in 0..DOF {
            let (min_rad, max_rad) = (self.position_min_rad[joint], self.position_max_rad[joint]);
            if !min_rad.is_finite() || !max_rad.is_finite() || min_rad >= max_rad {
                return Err(TrajError::InvalidPositionRange {
                    joint,
                    min_rad,
                    max_rad,
                });
            }
        }
        Ok(())
    }
}

/// Joint state of one control cycle, joint space.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointSample {
    /// Joint positions, rad.
    pub position_rad: [f64; DOF],
    /// Joint velocities, rad/s.
    pub velocity_rad_s: [f64; DOF],
    /// Joint accelerations, rad/s².
    pub acceleration_rad_s2: [f64; DOF],
}

impl JointSample {
    /// A sample at rest at `position_rad`.
    pub fn at_rest(position_rad: [f64; DOF]) -> Self {
        Self {
            position_rad,
            ..Self::default()
        }
    }

    /// Name of the first non-finite field and its joint, if any.
    pub(crate) fn first_non_finite(&self) -> Option<(&'static str, usize)> {
        let fields = [
            ("position_rad", &self.position_rad),
            ("velocity_rad_s", &self.velocity_rad_s),
            ("acceleration_rad_s2", &self.acceleration_rad_s2),
        ];
        fields.iter().find_map(|(name, values)| {
            values
                .iter()
                .position(|x| !x.is_finite())
                .map(|joint| (*name, joint))
        })
    }
}

/// Largest speed (rad/s) from which a joint cruising at zero acceleration can come to rest
/// within `distance_rad`, under acceleration bound `A` (rad/s²) and jerk bound `J` (rad/s³).
///
/// The time-optimal jerk-limited stop from speed v at zero acceleration travels
/// - d(v) = v·√(v/J)               if v ≤ A²/J (triangular deceleration, peak √(J·v)),
/// - d(v) = v²/(2A) + v·A/(2J)     otherwise (trapezoidal deceleration, peak A).
///
/// (The S-shaped velocity profile is point-symmetric, so d = v/2 · stop time, with stop time
/// 2√(v/J) or v/A + A/J.) This function is its inverse:
/// - v = ∛(J·d²)                             if d ≤ A³/J²,
/// - v = −A²/(2J) + √(A⁴/(4J²) + 2·A·d)      otherwise.
///
/// It is the first (smoothing) layer of the position-limit shaping; it ignores the current
/// acceleration, so the stage backs it with an exact check of the stop excursion from the
/// full state (see `TrajectoryStage`). `distance_rad ≤ 0` gives 0.
pub fn max_speed_for_stop_distance(distance_rad: f64, max_acc: f64, max_jerk: f64) -> f64 {
    if distance_rad.is_nan() || distance_rad <= 0.0 {
        return 0.0;
    }
    let (a, j, d) = (max_acc, max_jerk, distance_rad);
    if d <= a * a * a / (j * j) {
        (j * d * d).cbrt()
    } else {
        let h = a * a / (2.0 * j);
        -h + (h * h + 2.0 * a * d).sqrt()
    }
}
