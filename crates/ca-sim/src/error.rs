//! The crate's error enum and the simulated arm's fault report.

/// Errors of ca-sim: bad configuration and mismatched buffers. Raised in constructors and
/// validation, never in the per-cycle calls.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration value is out of its valid range.
    #[error("invalid sim config `{key}`: {reason}")]
    InvalidConfig {
        /// Dotted key path, e.g. `human.hand.max_speed_m_s`.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A depth frame does not have the camera's size.
    #[error("depth frame is {width}x{height}, the camera is {expected_width}x{expected_height}")]
    FrameSize {
        /// Frame width, pixels.
        width: u32,
        /// Frame height, pixels.
        height: u32,
        /// Camera width, pixels.
        expected_width: u32,
        /// Camera height, pixels.
        expected_height: u32,
    },
    /// The camera intrinsics were rejected by ca-depth.
    #[error("camera intrinsics: {source}")]
    Camera {
        /// The underlying error.
        #[from]
        source: ca_depth::DepthError,
    },
}

impl SimError {
    pub(crate) fn config(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::InvalidConfig {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Why the simulated LWR rejected a joint-position command (like an FRI safety stop). `Copy`
/// and allocation-free so it can be returned from the 1 kHz loop; the rejected command is not
/// executed and the arm keeps holding the last accepted one.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimFault {
    /// A commanded position is NaN or infinite.
    #[error("joint {joint}: commanded position is not finite")]
    NotFinite {
        /// Joint index 0..7.
        joint: usize,
    },
    /// A commanded position lies outside the joint's position limits.
    #[error("joint {joint}: commanded {commanded_rad} rad outside [{min_rad}, {max_rad}] rad")]
    PositionLimit {
        /// Joint index 0..7.
        joint: usize,
        /// Commanded position, rad.
        commanded_rad: f64,
        /// Lower limit, rad.
        min_rad: f64,
        /// Upper limit, rad.
        max_rad: f64,
    },
    /// The step from the last accepted command implies a speed above the joint's limit.
    #[error("joint {joint}: commanded speed {speed_rad_s} rad/s above limit {max_rad_s} rad/s")]
    VelocityLimit {
        /// Joint index 0..7.
        joint: usize,
        /// |Δq| / period, rad/s.
        speed_rad_s: f64,
        /// The joint's velocity limit, rad/s.
        max_rad_s: f64,
    },
    /// The control period is zero.
    #[error("control period is zero")]
    ZeroPeriod,
}
