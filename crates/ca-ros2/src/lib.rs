//! ca as a ROS 2 participant without a ROS install: DDS through `ros2-client` on RustDDS
//! (Jazzy wire format), on its own thread; ca-control's [`DepthSource`](ca_control::DepthSource)
//! ([`DdsDepthSource`]) and [`RobotBackend`](ca_control::RobotBackend) ([`DdsRobot`]) over
//! it, fed through bounded channels and wait-free rings. Messages are CDR bytes of
//! ca-record's encoder (one encoder for recordings and the wire); received payloads are
//! copied once into recycled buffers and decoded straight into frames and joint vectors.
//!
//! ```
//! use ca_ros2::{dds_topic, dds_type, DiscoveryRange, Ros2Config};
//! let config = Ros2Config::default();
//! assert_eq!(config.discovery_range, DiscoveryRange::Localhost);
//! assert_eq!(dds_topic(&config.joint_states_topic), "rt/joint_states");
//! assert_eq!(dds_type("std_msgs/msg/Float64MultiArray"), "std_msgs::msg::dds_::Float64MultiArray_");
//! assert!(config.validate(1000.0).is_ok());
//! ```
#![warn(missing_docs)]

mod commands;
mod config;
mod discovery;
mod error;
mod image;
mod inputs;
mod joints;
mod node;
mod peer;
mod robot;
mod source;
mod wire;

pub use commands::{float64_multi_array, joint_trajectory, CommandType};
pub use config::Ros2Config;
pub use discovery::{effective, participant, DiscoveryRange};
pub use error::Ros2Error;
pub use image::{decode_depth, ImageHeader, ImageRefusal};
pub use inputs::{InputFault, InputFaults};
pub use joints::positions_by_name;
pub use node::{CaNode, FirstInputs};
pub use peer::{Peer, Pump, ReaderEnd, Started, TopicSpec};
pub use robot::{CommandOut, DdsRobot, JointInput};
pub use source::{ros_now_ns, DdsDepthSource};
pub use wire::{dds_topic, dds_type, Encoded, Payload};
