//! The CDR encoding of the recording, for a live ROS 2 wire (ca-ros2): one encoder for the
//! MCAP files and the DDS topics, so a message on the wire has the bytes of the same message
//! in a recording. Also the payload decoders a ROS 2 subscriber needs, and the `.msg` text of
//! our own types (the `ros2/ca_msgs` interface package is checked against it).

pub use crate::cdr::{CdrFault, CdrReader, CdrWriter};
use crate::msgs::{encode, Names};
use crate::{CameraInfoInput, JointStateInput, JointTopic, Record};

/// Frame ids and names a record is encoded with (what [`crate::RecorderConfig`] holds for a
/// recording).
#[derive(Debug, Clone, Copy)]
pub struct WireNames<'a> {
    /// World (robot base) frame id.
    pub world_frame: &'a str,
    /// Camera optical frame id.
    pub camera_frame: &'a str,
    /// Joint names in URDF order.
    pub joint_names: &'a [String; 7],
    /// Control point names (distances).
    pub control_point_names: &'a [String],
}

/// Serialises `record` into `buf` (cleared first) as CDR with its encapsulation header,
/// exactly as the recorder writes it.
pub fn encode_record(record: &Record, names: &WireNames<'_>, buf: &mut Vec<u8>) {
    let names = Names {
        world_frame: names.world_frame,
        camera_frame: names.camera_frame,
        joint_names: names.joint_names,
        control_point_names: names.control_point_names,
    };
    encode(record, &names, buf);
}

/// Decodes a `sensor_msgs/msg/JointState` payload (log time 0).
pub fn decode_joint_state(data: &[u8]) -> Result<JointStateInput, CdrFault> {
    crate::decode::joint_state(data, 0, JointTopic::Measured)
}

/// Decodes a `sensor_msgs/msg/CameraInfo` payload (log time 0).
pub fn decode_camera_info(data: &[u8]) -> Result<CameraInfoInput, CdrFault> {
    crate::decode::camera_info(data, 0)
}

/// The ros2msg text of `type_name` (`pkg/msg/Type`) with its dependencies, as in the MCAP
/// schema records; `None` for a type the recorder does not write.
pub fn schema_text(type_name: &str) -> Option<String> {
    crate::schema::definition(type_name)
}

/// Our own message types, `ca_msgs/msg/<Name>`, with the names of their `.msg` files.
pub const CA_MSGS: [&str; 5] = [
    "ControlPointDistance",
    "ControlPointDistances",
    "GroundTruth",
    "Fault",
    "ControlState",
];

/// The `.msg` file text of `ca_msgs/msg/<name>`: the type's own part of the schema text
/// (before the first dependency), with `pkg/Type` references as colcon expects them.
pub fn ca_msg_file(name: &str) -> Option<String> {
    let text = if name == "ControlPointDistance" {
        // Only a dependency in the schemas: taken from the one that embeds it.
        let all = schema_text("ca_msgs/msg/ControlPointDistances")?;
        let marker = "MSG: ca_msgs/ControlPointDistance\n";
        let start = all.find(marker)? + marker.len();
        let rest = &all[start..];
        rest[..rest.find(&"=".repeat(80)).unwrap_or(rest.len())].to_string()
    } else {
        let all = schema_text(&format!("ca_msgs/msg/{name}"))?;
        all[..all.find(&"=".repeat(80)).unwrap_or(all.len())].to_string()
    };
    Some(text)
}
