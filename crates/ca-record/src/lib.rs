//! Session recording and replay input for `ca`: MCAP files with the ROS 2 profile (SPEC §8).
//!
//! # Files
//! Profile `ros2`; every schema is `ros2msg` text with its dependencies (each after 80 `=`
//! and `MSG: pkg/Type`); every message is `cdr` (little-endian, 4-byte encapsulation header,
//! values aligned to their size from after the header); every channel carries rosbag2's
//! `offered_qos_profiles` metadata. Chunks are zstd-compressed on the writer thread and
//! closed at [`RecorderConfig::chunk_size_bytes`] or every
//! [`RecorderConfig::chunk_interval_ns`] of log time, so a killed process leaves a readable
//! prefix. Log time = publish time = the record's `stamp_ns` (injected clock), and nothing
//! in the file comes from the wall clock: the same records give the same bytes.
//!
//! | topic | type | record |
//! |---|---|---|
//! | `/camera/depth/image_raw` | `sensor_msgs/msg/Image` `16UC1` mm | [`Record::DepthImage`] |
//! | `/camera/depth/camera_info` | `sensor_msgs/msg/CameraInfo` | [`Record::CameraInfo`] |
//! | `/joint_states` | `sensor_msgs/msg/JointState` (measured) | [`Record::JointState`] |
//! | `/ca/joint_command` | `sensor_msgs/msg/JointState` (command) | [`Record::JointState`] |
//! | `/tf`, `/tf_static` | `tf2_msgs/msg/TFMessage` | [`Record::Tf`] |
//! | `/ca/markers` | `visualization_msgs/msg/MarkerArray` | [`Record::Markers`] |
//! | `/ca/distances` | `ca_msgs/msg/ControlPointDistances` | [`Record::Distances`] |
//! | `/sim/ground_truth` | `ca_msgs/msg/GroundTruth` | [`Record::GroundTruth`] |
//! | `/ca/faults` | `ca_msgs/msg/Fault` | [`Record::Fault`] |
//! | `/ca/self_filter/mask` | `sensor_msgs/msg/Image` `mono8`, 255 = robot | [`Record::Mask`] |
//! | `/ca/control_state` | `ca_msgs/msg/ControlState` (per control cycle) | [`Record::ControlState`] |
//! | `/ca/safety` | `ca_msgs/msg/SafetyState` (per control cycle, SSM on) | [`Record::Safety`] |
//!
//! Session metadata ([`RecorderConfig::metadata`]) goes into MCAP Metadata records right
//! after the header (the daemon: name `ca_config`, key `toml` = its effective config);
//! [`read_metadata`] reads them back, also from a truncated file.
//!
//! Our custom messages (the schema text in the file is the definition):
//! ```text
//! # ca_msgs/msg/ControlPointDistances
//! std_msgs/Header header                 # stamp = depth frame capture time, frame_id = world
//! ca_msgs/ControlPointDistance[] points
//! # ca_msgs/ControlPointDistance (world = robot base frame, metres)
//! string name
//! float64 min_distance_m                 # NaN when no obstacle pixel within rho
//! geometry_msgs/Point closest_point_in_world          # m
//! geometry_msgs/Vector3 repulsive_in_world            # m/s
//! geometry_msgs/Vector3 obstacle_velocity_in_world    # m/s, zero when unknown
//! uint32 pixels_in_range
//! # ca_msgs/msg/GroundTruth (m; negative = penetration; NaN = obstacle absent)
//! std_msgs/Header header
//! float64 human_m
//! float64 ball_m
//! float64 table_m
//! float64 floor_m
//! bool collision
//! # ca_msgs/msg/Fault
//! std_msgs/Header header
//! string kind
//! string message
//! bool active
//! # ca_msgs/msg/ControlState (one control cycle; world = robot base frame)
//! uint32 FAULT_STALE_SENSOR=1            # fault_bits bit 0 (ControlStateRecord::FAULT_*)
//! uint32 FAULT_PERCEPTION_OVERRUN=2      # bit 1
//! uint32 FAULT_NAN=4                     # bit 2
//! uint32 FAULT_BACKEND=8                 # bit 3
//! std_msgs/Header header                 # stamp = control cycle time, frame_id = world
//! builtin_interfaces/Time frame_stamp    # capture time of the perception result used; 0 = none yet
//! bool hold                              # arm stopping/held because of a fault
//! uint32 fault_bits
//! geometry_msgs/Vector3 repulsive_ee_in_world   # m/s
//! geometry_msgs/Point tool_in_world              # m
//! float64 tool_displacement_m            # tool distance from its held position, m
//! float64[7] desired_velocity            # rad/s, the control law's joint velocities
//! # ca_msgs/msg/SafetyState (speed and separation monitoring, one control cycle)
//! uint8 STATE_OFF=0                      # SafetyStateRecord::OFF …
//! uint8 STATE_MONITORING=1
//! uint8 STATE_REDUCED=2                  # an approach speed capped (mode avoid)
//! uint8 STATE_PROTECTIVE_STOP=3          # mode stop
//! std_msgs/Header header                 # stamp = control cycle time, frame_id = world
//! uint8 state
//! ca_msgs/PointSafety[] points
//! # ca_msgs/PointSafety (NaN figures when no obstacle within rho)
//! string name
//! bool active
//! float64 separation_m                   # perceived distance, m
//! float64 protective_separation_m        # S_p, m
//! float64 allowed_speed_m_s              # largest approach speed with S_p <= separation
//! float64 approach_speed_m_s             # toward the obstacle, m/s
//! ```
//!
//! # Writing
//! [`Recorder::start`] creates the file and spawns the thread `ca-recorder`; producers hold
//! a [`RecordSender`] whose [`RecordSender::try_send`] never blocks: when the bounded queue
//! is full the record is dropped and counted ([`Recorder::dropped`]).
//! [`RecordSender::send_blocking`] waits for room instead (lockstep runs: nothing dropped,
//! byte-identical files). Joint states, ground truth and control states are `Copy` arrays
//! (`[f64; 7]`), names are fixed in the config, so the 1 kHz loop sends without
//! allocating; images and distances carry a `Vec` per frame.
//!
//! # Reading
//! [`SessionReader`] delivers depth (as `f32` metres), camera info, joint states,
//! distances, ground truth, faults, control states and masks in log-time order from our
//! files or any ROS 2 MCAP bag (topics not in the file are simply not delivered). Errors: an empty
//! file, a non-MCAP file, a missing named topic → `Err` from `open`; a truncated or
//! corrupt file → the readable prefix, then one [`RecordError::Corrupt`] naming the file
//! and the byte offset; a message that does not decode → one `Err` item, reading goes on.
//! Nothing panics on file data.
//!
//! ```
//! use ca_record::{
//!     CameraInfoRecord, DepthImageRecord, InputMessage, Record, Recorder, RecorderConfig,
//!     SessionReader, TopicSelection,
//! };
//! # fn main() -> Result<(), ca_record::RecordError> {
//! let dir = tempfile::tempdir().map_err(|e| ca_record::RecordError::Io { path: "tmp".into(), source: e })?;
//! let path = dir.path().join("session.mcap");
//! let mut config = RecorderConfig::new(&path);
//! let toml = [("toml".to_string(), "[perception]\nrho_m = 0.4\n".to_string())];
//! config.metadata = vec![("ca_config".to_string(), toml.into_iter().collect())];
//! let recorder = Recorder::start(config)?;
//! let tx = recorder.sender();
//! tx.try_send(Record::CameraInfo(CameraInfoRecord {
//!     stamp_ns: 0, width: 2, height: 1, fx: 575.8, fy: 575.8, cx: 0.5, cy: 0.0,
//! }));
//! tx.try_send(Record::DepthImage(DepthImageRecord {
//!     stamp_ns: 33_000_000, width: 2, height: 1, mm: vec![1500, 0],
//! }));
//! let stats = recorder.finish()?;
//! assert_eq!((stats.messages_written, stats.dropped), (2, 0));
//!
//! let mut depth = Vec::new();
//! for message in SessionReader::open(&path, &TopicSelection::default())? {
//!     if let InputMessage::Depth(frame) = message? {
//!         depth = frame.depth_m;
//!     }
//! }
//! assert_eq!(depth, vec![1500.0 * 1e-3, 0.0]); // f32 metres, 0 = invalid
//! let metadata = ca_record::read_metadata(&path)?;
//! assert_eq!(metadata[0].0, "ca_config");
//! assert!(metadata[0].1["toml"].contains("rho_m"));
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]

mod cdr;
mod decode;
mod encoder;
mod error;
mod metadata;
mod msgs;
mod reader;
mod schema;
pub mod wire;
mod writer;

pub use decode::{
    CameraInfoInput, CameraInput, ControlStateInput, DepthEncoding, DepthInput, DistancesInput,
    FaultInput, GroundTruthInput, InputMessage, JointStateInput, MaskInput, SafetyInput,
};
pub use encoder::{
    camera_channels, channel_index, schema_text, Channel, Encoder, CAMERA_CHANNELS, CHANNELS,
};
pub use error::RecordError;
pub use metadata::{read_metadata, SessionMetadata};
pub use msgs::{
    camera_frame_id, CameraInfoRecord, CameraRecord, ControlPointDistance, ControlStateRecord,
    DepthImageRecord, DistancesRecord, FaultRecord, GroundTruthRecord, JointStateRecord,
    JointTopic, MarkerKind, MarkerRecord, MarkersRecord, MaskRecord, PointSafetyRecord, Record,
    SafetyStateRecord, TfRecord, TransformRecord, SAFETY_MAX_POINTS,
};
pub use reader::{ResolvedTopics, SessionReader, TopicSelection, REORDER_LIMIT_BYTES};
pub use schema::{
    TOPIC_CAMERA_INFO, TOPIC_CONTROL_STATE, TOPIC_DEPTH, TOPIC_DISTANCES, TOPIC_FAULTS,
    TOPIC_GROUND_TRUTH, TOPIC_JOINT_COMMAND, TOPIC_JOINT_STATES, TOPIC_MARKERS, TOPIC_MASK,
    TOPIC_SAFETY, TOPIC_TF, TOPIC_TF_STATIC,
};
pub use writer::{RecordSender, RecordStats, Recorder, RecorderConfig, RingSender, SendStatus};

/// The payload decoders, for the fuzz targets (feature `fuzzing`; not a stable API).
#[cfg(feature = "fuzzing")]
#[doc(hidden)]
pub mod fuzzing {
    /// Runs every decoder the reader uses on `data` as one message payload.
    pub fn decode_all(data: &[u8]) {
        use crate::decode;
        let _ = decode::image_encoding(data);
        let _ = decode::depth(data, 0);
        let _ = decode::camera_info(data, 0);
        let _ = decode::joint_state(data, 0, crate::JointTopic::Measured);
        let _ = decode::distances(data, 0);
        let _ = decode::ground_truth(data, 0);
        let _ = decode::fault(data, 0);
        let _ = decode::control_state(data, 0);
        let _ = decode::mask(data, 0);
    }
}
