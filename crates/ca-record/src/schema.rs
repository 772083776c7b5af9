//! ROS 2 message definitions (`ros2msg` schema text) and the session's topic names.
//!
//! The standard definitions follow ROS 2 Humble (`sensor_msgs`, `geometry_msgs`,
//! `std_msgs`, `tf2_msgs`, `visualization_msgs` 4.2); the schema of each channel is the
//! root definition followed by every dependency, each after a line of 80 `=` and a
//! `MSG: pkg/Type` line, as `rosbag2`'s MCAP storage plugin writes it.

/// Depth image, `sensor_msgs/msg/Image`, encoding `16UC1`, millimetres (REP 118), 0 = invalid.
pub const TOPIC_DEPTH: &str = "/camera/depth/image_raw";
/// Depth camera intrinsics, `sensor_msgs/msg/CameraInfo`.
pub const TOPIC_CAMERA_INFO: &str = "/camera/depth/camera_info";
/// Measured joint state, `sensor_msgs/msg/JointState` (rad, rad/s, N·m).
pub const TOPIC_JOINT_STATES: &str = "/joint_states";
/// Commanded joint state sent to the backend, `sensor_msgs/msg/JointState`.
pub const TOPIC_JOINT_COMMAND: &str = "/ca/joint_command";
/// Dynamic transforms, `tf2_msgs/msg/TFMessage`.
pub const TOPIC_TF: &str = "/tf";
/// Static transforms (camera mount), `tf2_msgs/msg/TFMessage`, transient-local QoS.
pub const TOPIC_TF_STATIC: &str = "/tf_static";
/// Control spheres and repulsive arrows, `visualization_msgs/msg/MarkerArray`.
pub const TOPIC_MARKERS: &str = "/ca/markers";
/// Per-frame control-point distances, `ca_msgs/msg/ControlPointDistances`.
pub const TOPIC_DISTANCES: &str = "/ca/distances";
/// Simulator ground truth per control cycle, `ca_msgs/msg/GroundTruth`.
pub const TOPIC_GROUND_TRUTH: &str = "/sim/ground_truth";
/// Fault transitions, `ca_msgs/msg/Fault`.
pub const TOPIC_FAULTS: &str = "/ca/faults";
/// Self-filter mask, `sensor_msgs/msg/Image` `mono8`, 255 = robot pixel, 0 = other.
pub const TOPIC_MASK: &str = "/ca/self_filter/mask";
/// Per-control-cycle controller state, `ca_msgs/msg/ControlState`.
pub const TOPIC_CONTROL_STATE: &str = "/ca/control_state";
/// Speed and separation monitoring per control cycle, `ca_msgs/msg/SafetyState`.
pub const TOPIC_SAFETY: &str = "/ca/safety";

pub(crate) const IMAGE: &str = "sensor_msgs/msg/Image";
pub(crate) const CAMERA_INFO: &str = "sensor_msgs/msg/CameraInfo";
pub(crate) const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
pub(crate) const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
pub(crate) const MARKER_ARRAY: &str = "visualization_msgs/msg/MarkerArray";
pub(crate) const DISTANCES: &str = "ca_msgs/msg/ControlPointDistances";
pub(crate) const GROUND_TRUTH: &str = "ca_msgs/msg/GroundTruth";
pub(crate) const FAULT: &str = "ca_msgs/msg/Fault";
pub(crate) const CONTROL_STATE: &str = "ca_msgs/msg/ControlState";
pub(crate) const SAFETY: &str = "ca_msgs/msg/SafetyState";

const TIME: (&str, &str) = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n");
const DURATION: (&str, &str) = ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n");
const HEADER: (&str, &str) = (
    "std_msgs/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
);
const POINT: (&str, &str) = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n");
const VECTOR3: (&str, &str) = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n");
const QUATERNION: (&str, &str) = (
    "geometry_msgs/Quaternion",
    "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
);
const POSE: (&str, &str) = (
    "geometry_msgs/Pose",
    "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
);
const TRANSFORM: (&str, &str) = (
    "geometry_msgs/Transform",
    "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
);
const TRANSFORM_STAMPED: (&str, &str) = (
    "geometry_msgs/TransformStamped",
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
);
const COLOR: (&str, &str) = (
    "std_msgs/ColorRGBA",
    "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
);
const ROI: (&str, &str) = (
    "sensor_msgs/RegionOfInterest",
    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
);
const COMPRESSED_IMAGE: (&str, &str) = (
    "sensor_msgs/CompressedImage",
    "std_msgs/Header header\nstring format\nuint8[] data\n",
);
const UV: (&str, &str) = ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n");
const MESH_FILE: (&str, &str) = (
    "visualization_msgs/MeshFile",
    "string filename\nuint8[] data\n",
);
const MARKER: (&str, &str) = (
    "visualization_msgs/Marker",
    "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
     int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
     int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n\
     int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
     std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
     geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
     builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
     std_msgs/ColorRGBA[] colors\nstring texture_resource\n\
     sensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\n\
     string text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\n\
     bool mesh_use_embedded_materials\n",
);
const CONTROL_POINT_DISTANCE: (&str, &str) = (
    "ca_msgs/ControlPointDistance",
    "# One control sphere of the robot (SPEC section 3). World = robot base frame, metres.\n\
     string name\n\
     # Minimum distance from the sphere surface to an obstacle pixel within rho [m]; NaN when none.\n\
     float64 min_distance_m\n\
     # Closest obstacle point, world frame [m] (zero when min_distance_m is NaN).\n\
     geometry_msgs/Point closest_point_in_world\n\
     # Repulsive velocity, world frame [m/s] (zero when min_distance_m is NaN).\n\
     geometry_msgs/Vector3 repulsive_in_world\n\
     # Estimated obstacle velocity, world frame [m/s] (zero when unknown).\n\
     geometry_msgs/Vector3 obstacle_velocity_in_world\n\
     # Obstacle pixels within rho of the sphere surface.\n\
     uint32 pixels_in_range\n",
);

const POINT_SAFETY: (&str, &str) = (
    "ca_msgs/PointSafety",
    "# Speed and separation monitoring of one control point (ISO/TS 15066 5.5.4).\n\
     string name\n\
     # An obstacle is within rho of the point; the figures below are NaN when not.\n\
     bool active\n\
     # Separation: the point's perceived distance [m].\n\
     float64 separation_m\n\
     # Protective separation distance S_p at the point's current approach speed [m].\n\
     float64 protective_separation_m\n\
     # Largest approach speed v with S_p(v) <= separation [m/s].\n\
     float64 allowed_speed_m_s\n\
     # The point's speed toward its obstacle [m/s] (negative = moving away).\n\
     float64 approach_speed_m_s\n",
);

/// (type name, full ros2msg text) of every schema the recorder writes.
pub(crate) fn definition(type_name: &str) -> Option<String> {
    let (root, deps): (&str, &[(&str, &str)]) = match type_name {
        IMAGE => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
             uint8 is_bigendian\nuint32 step\nuint8[] data\n",
            &[HEADER, TIME],
        ),
        CAMERA_INFO => (
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n\
             float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n\
             uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
            &[HEADER, TIME, ROI],
        ),
        JOINT_STATE => (
            "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n\
             float64[] effort\n",
            &[HEADER, TIME],
        ),
        TF_MESSAGE => (
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                TRANSFORM_STAMPED,
                HEADER,
                TIME,
                TRANSFORM,
                VECTOR3,
                QUATERNION,
            ],
        ),
        MARKER_ARRAY => (
            "visualization_msgs/Marker[] markers\n",
            &[
                MARKER,
                HEADER,
                TIME,
                POSE,
                POINT,
                QUATERNION,
                VECTOR3,
                COLOR,
                DURATION,
                COMPRESSED_IMAGE,
                UV,
                MESH_FILE,
            ],
        ),
        DISTANCES => (
            "# Distances of every control point for one depth frame (stamp = capture time,\n\
             # frame_id = world).\n\
             std_msgs/Header header\nca_msgs/ControlPointDistance[] points\n",
            &[HEADER, TIME, CONTROL_POINT_DISTANCE, POINT, VECTOR3],
        ),
        GROUND_TRUTH => (
            "# Simulator ground truth for one control cycle; distances in metres between the\n\
             # robot collision geometry and each obstacle, negative = penetration, NaN = absent.\n\
             std_msgs/Header header\nfloat64 human_m\nfloat64 ball_m\nfloat64 table_m\n\
             float64 floor_m\nbool collision\n",
            &[HEADER, TIME],
        ),
        FAULT => (
            "# A fault becoming active or clearing (SPEC section 5, step 6).\n\
             std_msgs/Header header\nstring kind\nstring message\nbool active\n",
            &[HEADER, TIME],
        ),
        SAFETY => (
            "# Speed and separation monitoring in one control cycle (issue 18).\n\
             uint8 STATE_OFF=0\n\
             uint8 STATE_MONITORING=1\n\
             uint8 STATE_REDUCED=2\n\
             uint8 STATE_PROTECTIVE_STOP=3\n\
             # stamp = control cycle time, frame_id = world.\n\
             std_msgs/Header header\n\
             uint8 state\n\
             ca_msgs/PointSafety[] points\n",
            &[HEADER, TIME, POINT_SAFETY],
        ),
        CONTROL_STATE => (
            "# One control cycle of the daemon (SPEC section 5). World = robot base frame.\n\
             # Bits of fault_bits (a cycle may have several):\n\
             uint32 FAULT_STALE_SENSOR=1\n\
             uint32 FAULT_PERCEPTION_OVERRUN=2\n\
             uint32 FAULT_NAN=4\n\
             uint32 FAULT_BACKEND=8\n\
             # stamp = control cycle time, frame_id = world.\n\
             std_msgs/Header header\n\
             # Capture time of the depth frame whose perception result this cycle used; 0 = none yet.\n\
             builtin_interfaces/Time frame_stamp\n\
             # True while the arm is stopping or held because of a fault.\n\
             bool hold\n\
             uint32 fault_bits\n\
             # Repulsive velocity applied at the end effector, world frame [m/s].\n\
             geometry_msgs/Vector3 repulsive_ee_in_world\n\
             # Tool point, world frame [m].\n\
             geometry_msgs/Point tool_in_world\n\
             # Distance of the tool point from its held (task) position [m].\n\
             float64 tool_displacement_m\n\
             # Joint velocities the control law asked for this cycle, before the trajectory stage [rad/s].\n\
             float64[7] desired_velocity\n",
            &[HEADER, TIME, VECTOR3, POINT],
        ),
        _ => return None,
    };
    let mut text = String::from(root);
    for (name, body) in deps {
        text.push_str(&"=".repeat(80));
        text.push_str("\nMSG: ");
        text.push_str(name);
        text.push('\n');
        text.push_str(body);
    }
    Some(text)
}

/// The type names in canonical `pkg/msg/Type` form (accepts `pkg/Type` too).
pub(crate) fn normalise_type(name: &str) -> String {
    match name.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => name.to_string(),
    }
}

/// The `offered_qos_profiles` YAML rosbag2 stores per channel (reliable, keep-all record).
pub(crate) fn qos_yaml(transient_local: bool) -> String {
    let durability = if transient_local { 1 } else { 2 };
    format!(
        "- history: 3\n  depth: 0\n  reliability: 1\n  durability: {durability}\n  deadline:\n    \
         sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    \
         nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    \
         sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false"
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn every_dependency_is_separated_by_80_equals_and_msg_line() {
        let text = definition(MARKER_ARRAY).unwrap();
        let sep = format!("{}\nMSG: ", "=".repeat(80));
        assert_eq!(text.matches(&sep).count(), 12);
        assert!(text.contains("MSG: visualization_msgs/Marker\n"));
    }

    #[test]
    fn type_names_normalise() {
        assert_eq!(normalise_type("sensor_msgs/Image"), IMAGE);
        assert_eq!(normalise_type(IMAGE), IMAGE);
    }
}
