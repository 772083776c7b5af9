//! The joint-position commands ros2_control takes, in ca-record's CDR encoder:
//! `std_msgs/msg/Float64MultiArray` (forward_command_controller) or a one-point
//! `trajectory_msgs/msg/JointTrajectory` (joint_trajectory_controller).

use ca_record::wire::CdrWriter;
use serde::{Deserialize, Serialize};

/// Which command message the node publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandType {
    /// `std_msgs/msg/Float64MultiArray`, 7 positions in URDF joint order.
    #[default]
    ForwardPosition,
    /// `trajectory_msgs/msg/JointTrajectory` with one point (positions and velocities).
    JointTrajectory,
}

impl CommandType {
    /// The ROS type name.
    pub fn ros_type(self) -> &'static str {
        match self {
            CommandType::ForwardPosition => "std_msgs/msg/Float64MultiArray",
            CommandType::JointTrajectory => "trajectory_msgs/msg/JointTrajectory",
        }
    }
}

/// `Float64MultiArray` with an empty layout (what `ros2 topic pub` and MoveIt Servo send).
pub fn float64_multi_array(values: &[f64], buf: &mut Vec<u8>) {
    let mut w = CdrWriter::new(buf);
    // MultiArrayLayout: dim[] (empty), data_offset.
    w.seq_len(0);
    w.u32(0);
    w.f64_seq(values);
}

/// A one-point `JointTrajectory`: header stamp 0 (= start now), the joint names, one
/// point reached `time_from_start_ns` from now.
pub fn joint_trajectory(
    names: &[String; 7],
    position_rad: &[f64; 7],
    velocity_rad_s: &[f64; 7],
    time_from_start_ns: u64,
    buf: &mut Vec<u8>,
) {
    let mut w = CdrWriter::new(buf);
    w.header(0, "");
    w.seq_len(names.len());
    for n in names {
        w.string(n);
    }
    w.seq_len(1);
    w.f64_seq(position_rad);
    w.f64_seq(velocity_rad_s);
    w.f64_seq(&[]); // accelerations
    w.f64_seq(&[]); // effort
    w.time(time_from_start_ns); // builtin_interfaces/Duration has Time's layout
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use ca_record::wire::CdrReader;

    #[test]
    fn float64_multi_array_layout_is_header_empty_dims_offset_then_data() {
        let mut buf = Vec::new();
        float64_multi_array(&[1.5, -2.0], &mut buf);
        // header, dim count 0, data_offset 0, count 2, pad to 8, two f64.
        assert_eq!(buf.len(), 4 + 4 + 4 + 4 + 4 + 16);
        let mut r = CdrReader::new(&buf).unwrap();
        assert_eq!(r.u32().unwrap(), 0);
        assert_eq!(r.u32().unwrap(), 0);
        assert_eq!(r.f64_seq().unwrap(), vec![1.5, -2.0]);
    }

    #[test]
    fn joint_trajectory_has_names_one_point_and_its_time_from_start() {
        let names: [String; 7] = std::array::from_fn(|i| format!("j{i}"));
        let q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7];
        let v = [1.0; 7];
        let mut buf = Vec::new();
        joint_trajectory(&names, &q, &v, 2_500_000, &mut buf);
        let mut r = CdrReader::new(&buf).unwrap();
        assert_eq!(r.header().unwrap(), (0, String::new()));
        assert_eq!(r.seq_len(4).unwrap(), 7);
        for n in &names {
            assert_eq!(&r.string().unwrap(), n);
        }
        assert_eq!(r.seq_len(1).unwrap(), 1);
        assert_eq!(r.f64_seq().unwrap(), q.to_vec());
        assert_eq!(r.f64_seq().unwrap(), v.to_vec());
        assert!(r.f64_seq().unwrap().is_empty());
        assert!(r.f64_seq().unwrap().is_empty());
        assert_eq!((r.i32().unwrap(), r.u32().unwrap()), (0, 2_500_000));
    }
}
