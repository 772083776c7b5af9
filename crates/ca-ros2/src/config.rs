//! `[ros2]`: the node's name, discovery, topics, QoS and command output.

use serde::{Deserialize, Serialize};

use crate::{CommandType, DiscoveryRange};

/// The ROS 2 side of `ca-daemon node` and `sim-node` (config/node.toml documents each key).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Config {
    /// Node name (`ca` → `/ca` in `ros2 node list`).
    pub node_name: String,
    /// DDS domain, 0–232; `ROS_DOMAIN_ID` overrides it.
    pub domain_id: u16,
    /// `localhost`, `subnet` or `off`; `ROS_AUTOMATIC_DISCOVERY_RANGE` overrides it.
    pub discovery_range: DiscoveryRange,
    /// Depth image topic (`sensor_msgs/msg/Image`, 16UC1 mm or 32FC1 m).
    pub depth_topic: String,
    /// Camera info topic (`sensor_msgs/msg/CameraInfo`).
    pub camera_info_topic: String,
    /// Measured joint state topic (`sensor_msgs/msg/JointState`).
    pub joint_states_topic: String,
    /// `forward_position` or `joint_trajectory`.
    pub command_type: CommandType,
    /// Topic of `forward_position` commands (`std_msgs/msg/Float64MultiArray`).
    pub position_command_topic: String,
    /// Topic of `joint_trajectory` commands (`trajectory_msgs/msg/JointTrajectory`).
    pub trajectory_command_topic: String,
    /// Commands per second, ≤ the control rate (every n-th cycle's command is sent), Hz.
    pub command_rate_hz: f64,
    /// History depth of the best-effort subscriptions (keep last).
    pub sensor_qos_depth: u32,
    /// History depth of the reliable, volatile command publisher (keep last).
    pub command_qos_depth: u32,
    /// A joint state older than this is a fault (the arm is brought to rest), s.
    pub joint_state_timeout_s: f64,
    /// How long `node` waits at start for the first joint state, camera_info and depth
    /// frame before giving up, s.
    pub wait_for_inputs_s: f64,
    /// Also publish `/ca/control_state`, `/ca/faults`, `/ca/distances`, `/ca/markers`, `/tf`.
    pub publish_state: bool,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            node_name: "ca".into(),
            domain_id: 0,
            discovery_range: DiscoveryRange::Localhost,
            depth_topic: "/camera/depth/image_raw".into(),
            camera_info_topic: "/camera/depth/camera_info".into(),
            joint_states_topic: "/joint_states".into(),
            command_type: CommandType::ForwardPosition,
            position_command_topic: "/forward_position_controller/commands".into(),
            trajectory_command_topic: "/joint_trajectory_controller/joint_trajectory".into(),
            command_rate_hz: 1000.0,
            sensor_qos_depth: 1,
            command_qos_depth: 32,
            joint_state_timeout_s: 0.1,
            wait_for_inputs_s: 10.0,
            publish_state: true,
        }
    }
}

impl Ros2Config {
    /// The command topic for the configured command type.
    pub fn command_topic(&self) -> &str {
        match self.command_type {
            CommandType::ForwardPosition => &self.position_command_topic,
            CommandType::JointTrajectory => &self.trajectory_command_topic,
        }
    }

    /// Range checks, each error naming its key.
    pub fn validate(&self, control_rate_hz: f64) -> Result<(), String> {
        let checks: [(&str, f64, f64, f64); 4] = [
            (
                "ros2.command_rate_hz",
                self.command_rate_hz,
                1.0,
                control_rate_hz,
            ),
            (
                "ros2.joint_state_timeout_s",
                self.joint_state_timeout_s,
                0.001,
                10.0,
            ),
            (
                "ros2.wait_for_inputs_s",
                self.wait_for_inputs_s,
                0.1,
                3600.0,
            ),
            (
                "ros2.sensor_qos_depth",
                f64::from(self.sensor_qos_depth),
                1.0,
                1000.0,
            ),
        ];
        for (key, v, lo, hi) in checks {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!(
                    "key `{key}` must be a number from {lo} to {hi}, got {v}"
                ));
            }
        }
        if !(1..=1000).contains(&self.command_qos_depth) {
            return Err(format!(
                "key `ros2.command_qos_depth` must be 1 to 1000, got {}",
                self.command_qos_depth
            ));
        }
        if self.domain_id > 232 {
            return Err(format!(
                "key `ros2.domain_id` must be 0 to 232, got {}",
                self.domain_id
            ));
        }
        let name_ok = |s: &str| {
            !s.is_empty()
                && s.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/')
        };
        if !name_ok(&self.node_name) || self.node_name.contains('/') {
            return Err(format!(
                "key `ros2.node_name` must be a ROS name, got {:?}",
                self.node_name
            ));
        }
        for (key, t) in [
            ("ros2.depth_topic", &self.depth_topic),
            ("ros2.camera_info_topic", &self.camera_info_topic),
            ("ros2.joint_states_topic", &self.joint_states_topic),
            ("ros2.position_command_topic", &self.position_command_topic),
            (
                "ros2.trajectory_command_topic",
                &self.trajectory_command_topic,
            ),
        ] {
            if !name_ok(t) || !t.starts_with('/') {
                return Err(format!(
                    "key `{key}` must be an absolute ROS topic name, got {t:?}"
                ));
            }
        }
        Ok(())
    }
}
