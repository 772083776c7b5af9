//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong while loading a chain or configuring its users.
///
/// Per-cycle calls never return errors; only constructors do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KinError {
    /// The URDF file could not be read.
    #[error("cannot read URDF {path}")]
    Read {
        /// The file that was asked for.
        path: PathBuf,
        /// The I/O error (the error source; `{:#}` in anyhow prints it).
        source: std::io::Error,
    },
    /// The text is not a valid URDF document.
    #[error("malformed URDF: {message}")]
    Parse {
        /// What the URDF parser reported (flattened to one line).
        message: String,
    },
    /// The robot's links and joints do not form one serial chain.
    #[error("URDF is not a serial chain: {reason}")]
    NotSerial {
        /// Which rule is broken, naming the offending link or joint.
        reason: String,
    },
    /// A joint type other than revolute, continuous or fixed.
    #[error("joint {joint:?} has unsupported type {kind} (only revolute, continuous and fixed)")]
    UnsupportedJoint {
        /// Joint name.
        joint: String,
        /// The URDF joint type.
        kind: String,
    },
    /// The chain does not have exactly [`crate::DOF`] movable joints.
    #[error("URDF chain has {found} movable joints, expected {expected}")]
    JointCount {
        /// Movable joints found along the chain.
        found: usize,
        /// Movable joints required.
        expected: usize,
    },
    /// More links than [`crate::MAX_LINKS`] along the chain.
    #[error("URDF chain has {found} links, at most {max} are supported")]
    TooManyLinks {
        /// Links found along the chain.
        found: usize,
        /// The fixed capacity.
        max: usize,
    },
    /// A joint value is unusable (zero or non-finite axis, non-finite origin, bad limits).
    #[error("joint {joint:?}: {reason}")]
    BadJoint {
        /// Joint name.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A collision element is unusable (non-finite or negative size).
    #[error("link {link:?}: bad collision geometry: {reason}")]
    BadGeometry {
        /// Link name.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A control point or table point names a link the chain does not have.
    #[error("{what} {name:?} refers to unknown link {link:?}")]
    UnknownLink {
        /// "control point" or "table point".
        what: &'static str,
        /// The point's name (or index for table points).
        name: String,
        /// The link name that was not found.
        link: String,
    },
    /// A configuration value is out of range or not finite.
    #[error("{what}: {reason}")]
    BadParameter {
        /// The parameter (e.g. "control point \"tool\" radius_m").
        what: String,
        /// What is wrong.
        reason: String,
    },
}
