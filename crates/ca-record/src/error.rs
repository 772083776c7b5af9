//! The crate's error type.

use std::path::PathBuf;

/// Errors of recording and reading sessions.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The recorder config is unusable.
    #[error("invalid recorder config: {reason}")]
    Config {
        /// What is wrong.
        reason: String,
    },
    /// A file could not be opened, created or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The writer thread could not be spawned or died.
    #[error("recorder thread: {reason}")]
    Thread {
        /// What happened.
        reason: String,
    },
    /// The MCAP library refused to write.
    #[error("{}: writing MCAP failed: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The library error.
        #[source]
        source: mcap::McapError,
    },
    /// The file is empty.
    #[error("{}: file is empty, not an MCAP recording", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file does not start with the MCAP magic.
    #[error("{}: not an MCAP file (bad magic at byte offset 0)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file is truncated or corrupt at (or shortly before) a byte offset. Messages
    /// before that point were delivered; this is reported after them.
    #[error(
        "{}: truncated or corrupt MCAP at byte offset {offset} ({messages_before} messages \
         readable before it): {source}",
        path.display()
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Bytes of the file consumed when the problem was found.
        offset: u64,
        /// Selected messages readable before the problem.
        messages_before: u64,
        /// The library's diagnosis.
        #[source]
        source: mcap::McapError,
    },
    /// A message payload does not decode as its declared type.
    #[error(
        "{}: message on {topic} at log time {log_time_ns} ns: bad CDR at payload byte \
         {offset}: expected {what}",
        path.display()
    )]
    Decode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's log time, ns.
        log_time_ns: u64,
        /// Byte offset inside the payload.
        offset: usize,
        /// What was expected.
        what: &'static str,
    },
    /// A depth image has an encoding other than `16UC1`/`mono16` or `32FC1`.
    #[error("{}: image on {topic} has unsupported depth encoding {encoding:?}", path.display())]
    UnsupportedEncoding {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The encoding string found.
        encoding: String,
    },
    /// The file's messages are so far out of log-time order that delivering them in order
    /// would hold more than the reader's reorder limit in memory (found by the first pass,
    /// before anything is decoded).
    #[error(
        "{}: messages are too far out of log-time order: delivering them in order would hold \
         {held_bytes} bytes of payload back, the limit is {limit_bytes} bytes",
        path.display()
    )]
    OutOfOrder {
        /// The file.
        path: PathBuf,
        /// Largest payload held back at once, bytes.
        held_bytes: u64,
        /// The limit, bytes.
        limit_bytes: u64,
    },
    /// A requested topic is not in the file or has the wrong type.
    #[error("{}: topic {topic} not found with type {expected_type}", path.display())]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The type it must have.
        expected_type: &'static str,
    },
}
