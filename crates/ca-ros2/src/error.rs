//! The crate's error type.

/// What can go wrong setting up or running the ROS 2 side.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Ros2Error {
    /// RustDDS or ros2-client refused to create an entity.
    #[error("cannot create the DDS {what}: {message}")]
    Create {
        /// Participant, topic, reader, writer, node.
        what: &'static str,
        /// The library's message.
        message: String,
    },
    /// An environment variable or config value has no meaning here.
    #[error("{key} must be {expected}, got {value:?}")]
    Setting {
        /// Variable or config key.
        key: &'static str,
        /// What is accepted.
        expected: &'static str,
        /// What was found.
        value: String,
    },
    /// The DDS thread could not be started.
    #[error("cannot spawn the DDS thread: {0}")]
    Spawn(#[from] std::io::Error),
    /// The inputs did not all arrive in time.
    #[error("no {missing} within {waited_s} s (topics {topics})")]
    NoInput {
        /// What did not arrive.
        missing: String,
        /// How long we waited, s.
        waited_s: f64,
        /// The topics listened to.
        topics: String,
    },
}

impl Ros2Error {
    pub(crate) fn create(what: &'static str, e: impl std::fmt::Debug) -> Self {
        Ros2Error::Create {
            what,
            message: format!("{e:?}"),
        }
    }
}
