//! The crate's error type.

/// Errors from constructing a [`crate::TrajectoryStage`] or validating [`crate::JointLimits`].
///
/// Per-cycle problems (bad targets, backend failures) are never errors: they are reported in
/// [`crate::Status`] and handled with a safe stop.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajError {
    /// A velocity, acceleration or jerk bound is NaN, infinite, zero or negative.
    #[error("limit `{name}` of joint {joint} must be finite and > 0, got {value}")]
    InvalidLimit {
        /// Field name in [`crate::JointLimits`].
        name: &'static str,
        /// Joint index 0..7.
        joint: usize,
        /// The offending value (unit of the field).
        value: f64,
    },
    /// A position range is not finite or empty (`position_min_rad >= position_max_rad`).
    #[error(
        "joint {joint}: position range [{min_rad}, {max_rad}] rad must be finite and non-empty"
    )]
    InvalidPositionRange {
        /// Joint index 0..7.
        joint: usize,
        /// Lower position limit, rad.
        min_rad: f64,
        /// Upper position limit, rad.
        max_rad: f64,
    },
    /// The control period is zero or longer than one second.
    #[error("control period {period_ns} ns must be in 1..=1_000_000_000")]
    InvalidPeriod {
        /// The offending period, ns.
        period_ns: u64,
    },
    /// The start state holds a NaN or infinite value.
    #[error("start state `{field}` of joint {joint} is not finite")]
    NonFiniteStart {
        /// Field name in [`crate::JointSample`].
        field: &'static str,
        /// Joint index 0..7.
        joint: usize,
    },
}
