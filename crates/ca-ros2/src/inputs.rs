//! Checks of what arrives from the camera and robot drivers, and the once-per-cause log and
//! count of what was refused (atomics: read by the main thread for the summary, set by the
//! DDS, sensor and control threads without a lock).

use std::sync::atomic::{AtomicU64, Ordering};

/// Why an input was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFault {
    /// An image encoding other than `16UC1`/`mono16`/`32FC1`.
    WrongEncoding,
    /// `is_bigendian` set.
    BigEndian,
    /// No camera_info yet, or one whose size differs from the image's.
    CameraInfoMismatch,
    /// Row step below width × bytes per pixel, data shorter than height × step, bad CDR.
    MalformedImage,
    /// An image whose capture stamp is older than the staleness bound (or before the
    /// session started).
    StaleImage,
    /// A joint state without one of the URDF's joints.
    MissingJoint,
    /// A NaN or infinite joint position.
    NanJoint,
    /// No joint state within `ros2.joint_state_timeout_s`.
    StaleJointState,
    /// A joint state payload that does not decode.
    MalformedJointState,
}

/// Number of [`InputFault`] causes.
pub const INPUT_FAULTS: usize = 9;

impl InputFault {
    /// Every cause, in bit order.
    pub const ALL: [InputFault; INPUT_FAULTS] = [
        InputFault::WrongEncoding,
        InputFault::BigEndian,
        InputFault::CameraInfoMismatch,
        InputFault::MalformedImage,
        InputFault::StaleImage,
        InputFault::MissingJoint,
        InputFault::NanJoint,
        InputFault::StaleJointState,
        InputFault::MalformedJointState,
    ];

    /// Stable name (logs, summary).
    pub fn name(self) -> &'static str {
        match self {
            InputFault::WrongEncoding => "wrong_encoding",
            InputFault::BigEndian => "big_endian",
            InputFault::CameraInfoMismatch => "camera_info_mismatch",
            InputFault::MalformedImage => "malformed_image",
            InputFault::StaleImage => "stale_image",
            InputFault::MissingJoint => "missing_joint",
            InputFault::NanJoint => "nan_joint",
            InputFault::StaleJointState => "stale_joint_state",
            InputFault::MalformedJointState => "malformed_joint_state",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Refused inputs, counted per cause.
#[derive(Debug, Default)]
pub struct InputFaults {
    counts: [AtomicU64; INPUT_FAULTS],
}

impl InputFaults {
    /// Counts one refusal; the first of each cause is logged (`detail` says what was seen).
    /// Per-cycle safe after the first: an atomic add.
    pub fn raise(&self, fault: InputFault, detail: &dyn std::fmt::Display) {
        if self.counts[fault.index()].fetch_add(1, Ordering::Relaxed) == 0 {
            tracing::warn!(cause = fault.name(), "input refused: {detail}");
        }
    }

    /// Refusals of `fault` so far.
    pub fn count(&self, fault: InputFault) -> u64 {
        self.counts[fault.index()].load(Ordering::Relaxed)
    }

    /// (name, count) of every cause seen at least once.
    pub fn seen(&self) -> Vec<(&'static str, u64)> {
        InputFault::ALL
            .iter()
            .map(|f| (f.name(), self.count(*f)))
            .filter(|(_, n)| *n > 0)
            .collect()
    }
}
