//! The session's channels and the one CDR encoder of its messages: the MCAP writer and any
//! other consumer (the daemon's live view) publish the same topics, schemas and bytes.

use crate::msgs::{encode, CameraRecord, JointTopic, Names, Record};
use crate::schema::{self, definition};
use crate::RecorderConfig;

/// One channel of a session: topic, `ros2msg` schema name, and whether ROS 2 would offer
/// it transient-local (late joiners get the last message: `/tf_static`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channel {
    /// Topic name.
    pub topic: &'static str,
    /// ROS 2 type name, e.g. `sensor_msgs/msg/Image`.
    pub schema_name: &'static str,
    /// Transient-local QoS (late subscribers must get the last message).
    pub transient_local: bool,
}

const fn channel(topic: &'static str, schema_name: &'static str, latched: bool) -> Channel {
    Channel {
        topic,
        schema_name,
        transient_local: latched,
    }
}

/// Every channel, in a fixed order (the recorder registers them in it: deterministic ids);
/// [`channel_index`] gives a record's position.
pub const CHANNELS: [Channel; 13] = [
    channel(schema::TOPIC_DEPTH, schema::IMAGE, false),
    channel(schema::TOPIC_CAMERA_INFO, schema::CAMERA_INFO, false),
    channel(schema::TOPIC_JOINT_STATES, schema::JOINT_STATE, false),
    channel(schema::TOPIC_JOINT_COMMAND, schema::JOINT_STATE, false),
    channel(schema::TOPIC_TF, schema::TF_MESSAGE, false),
    channel(schema::TOPIC_TF_STATIC, schema::TF_MESSAGE, true),
    channel(schema::TOPIC_MARKERS, schema::MARKER_ARRAY, false),
    channel(schema::TOPIC_DISTANCES, schema::DISTANCES, false),
    channel(schema::TOPIC_GROUND_TRUTH, schema::GROUND_TRUTH, false),
    channel(schema::TOPIC_FAULTS, schema::FAULT, false),
    channel(schema::TOPIC_MASK, schema::IMAGE, false),
    channel(schema::TOPIC_CONTROL_STATE, schema::CONTROL_STATE, false),
    channel(schema::TOPIC_SAFETY, schema::SAFETY, false),
];

/// The channels of camera `k` ≥ 1 (issue 17), in slot order: depth image, camera info,
/// self-filter mask (`/camera_k/depth/image_raw`, `/camera_k/depth/camera_info`,
/// `/camera_k/self_filter/mask`). Camera 0 keeps [`CHANNELS`]' topics.
pub fn camera_channels(k: usize) -> [(String, &'static str); CAMERA_CHANNELS] {
    [
        (format!("/camera_{k}/depth/image_raw"), schema::IMAGE),
        (
            format!("/camera_{k}/depth/camera_info"),
            schema::CAMERA_INFO,
        ),
        (format!("/camera_{k}/self_filter/mask"), schema::IMAGE),
    ]
}

/// Channels per camera beyond the first ([`camera_channels`]).
pub const CAMERA_CHANNELS: usize = 3;

/// Position of `record`'s channel: in [`CHANNELS`], or for camera `k` ≥ 1's records
/// `CHANNELS.len() + CAMERA_CHANNELS·(k − 1)` + its position in [`camera_channels`]
/// (`Record::Camera(0, …)` is camera 0's channel).
pub fn channel_index(record: &Record) -> usize {
    match record {
        // Camera 0 as a camera record: its usual channels.
        Record::Camera(0, CameraRecord::Depth(_)) => 0,
        Record::Camera(0, CameraRecord::Info(_)) => 1,
        Record::Camera(0, CameraRecord::Mask(_)) => 10,
        Record::Camera(k, c) => {
            let kind = match c {
                CameraRecord::Depth(_) => 0,
                CameraRecord::Info(_) => 1,
                CameraRecord::Mask(_) => 2,
            };
            CHANNELS
                .len()
                .saturating_add(CAMERA_CHANNELS.saturating_mul(k - 1))
                + kind
        }
        Record::DepthImage(_) => 0,
        Record::CameraInfo(_) => 1,
        Record::JointState(j) if j.topic == JointTopic::Measured => 2,
        Record::JointState(_) => 3,
        Record::Tf(t) if !t.is_static => 4,
        Record::Tf(_) => 5,
        Record::Markers(_) => 6,
        Record::Distances(_) => 7,
        Record::GroundTruth(_) => 8,
        Record::Fault(_) => 9,
        Record::Mask(_) => 10,
        Record::ControlState(_) => 11,
        Record::Safety(_) => 12,
    }
}

/// The `ros2msg` schema text of a channel (root definition and every dependency, as
/// rosbag2 writes it); empty for a name that is not one of [`CHANNELS`]'.
pub fn schema_text(schema_name: &str) -> String {
    definition(schema_name).unwrap_or_default()
}

/// Serialises records as CDR with a session's frame ids and names.
#[derive(Debug, Clone, PartialEq)]
pub struct Encoder {
    world_frame: String,
    camera_frame: String,
    joint_names: [String; 7],
    control_point_names: Vec<String>,
}

impl Encoder {
    /// The encoder of a recording made with `config` (its frames and names).
    pub fn new(config: &RecorderConfig) -> Self {
        Self {
            world_frame: config.world_frame.clone(),
            camera_frame: config.camera_frame.clone(),
            joint_names: config.joint_names.clone(),
            control_point_names: config.control_point_names.clone(),
        }
    }

    /// Writes the CDR payload of `record` into `buf` (cleared first; no allocation once
    /// `buf` has the capacity) and returns its channel's position in [`CHANNELS`].
    pub fn encode(&self, record: &Record, buf: &mut Vec<u8>) -> usize {
        let names = Names {
            world_frame: &self.world_frame,
            camera_frame: &self.camera_frame,
            joint_names: &self.joint_names,
            control_point_names: &self.control_point_names,
        };
        encode(record, &names, buf);
        channel_index(record)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::msgs::{CameraInfoRecord, DepthImageRecord, MaskRecord};

    fn camera_records(k: usize) -> [Record; 3] {
        let depth = DepthImageRecord {
            stamp_ns: 5,
            width: 2,
            height: 1,
            mm: vec![1, 2],
        };
        let info = CameraInfoRecord {
            stamp_ns: 5,
            width: 2,
            height: 1,
            fx: 1.0,
            fy: 1.0,
            cx: 0.5,
            cy: 0.5,
        };
        let mask = MaskRecord {
            stamp_ns: 5,
            width: 2,
            height: 1,
            data: vec![0, 1],
        };
        [
            Record::Camera(k, CameraRecord::Depth(depth)),
            Record::Camera(k, CameraRecord::Info(info)),
            Record::Camera(k, CameraRecord::Mask(mask)),
        ]
    }

    /// Camera k ≥ 1's records land on [`camera_channels`]`(k)` in the slots the writer
    /// registers them in (after [`CHANNELS`], three per camera); camera 0's on its own
    /// topics, encoded as the plain records are.
    #[test]
    fn camera_records_map_to_their_channels() {
        for k in 1..4 {
            for (r, (topic, _)) in camera_records(k).iter().zip(camera_channels(k)) {
                let slot = channel_index(r) - CHANNELS.len();
                assert_eq!(
                    (slot / CAMERA_CHANNELS + 1, slot % CAMERA_CHANNELS),
                    (
                        k,
                        camera_channels(k)
                            .iter()
                            .position(|c| c.0 == topic)
                            .unwrap()
                    )
                );
            }
        }
        let topics: Vec<&str> = camera_records(0)
            .iter()
            .map(|r| CHANNELS[channel_index(r)].topic)
            .collect();
        assert_eq!(
            topics,
            [
                schema::TOPIC_DEPTH,
                schema::TOPIC_CAMERA_INFO,
                schema::TOPIC_MASK
            ]
        );
        let encoder = Encoder::new(&RecorderConfig::new("unused.mcap"));
        let [Record::Camera(_, CameraRecord::Depth(d)), ..] = camera_records(0) else {
            unreachable!()
        };
        let (mut a, mut b) = (Vec::new(), Vec::new());
        encoder.encode(&camera_records(0)[0], &mut a);
        encoder.encode(&Record::DepthImage(d), &mut b);
        assert_eq!(a, b);
        let mut c = Vec::new();
        encoder.encode(&camera_records(1)[0], &mut c);
        assert_ne!(a, c, "camera 1's frame id differs");
    }
}
