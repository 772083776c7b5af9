//! Interop with real third-party readers and writers (Python `mcap` + `mcap-ros2-support`,
//! `rosbags`), run in the tests' own Python environment (`ca_testkit::python`: made under
//! `target/` from the pinned requirements on first need). These tests fail, never skip, when
//! python3, its venv module or the package index is missing.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::collections::BTreeMap;

use ca_record::{InputMessage, JointTopic, Record, SessionReader, TopicSelection};
use common::*;
use serde_json::Value;

fn f(v: &Value) -> f64 {
    match v {
        // Floats travel as their exact IEEE-754 bits (see tests/python/_common.py).
        Value::String(s) if s.starts_with("b:") => {
            f64::from_bits(u64::from_str_radix(&s[2..], 16).unwrap_or_else(|e| panic!("{s}: {e}")))
        }
        _ => v.as_f64().unwrap_or_else(|| panic!("not a number: {v}")),
    }
}

fn xyz(v: &Value) -> [f64; 3] {
    [f(&v["x"]), f(&v["y"]), f(&v["z"])]
}

fn stamp_ns(header: &Value) -> u64 {
    header["stamp"]["sec"].as_u64().unwrap() * 1_000_000_000
        + header["stamp"]["nanosec"].as_u64().unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

fn topic_of(record: &Record) -> &'static str {
    match record {
        Record::DepthImage(_) => ca_record::TOPIC_DEPTH,
        Record::Mask(_) => ca_record::TOPIC_MASK,
        Record::CameraInfo(_) => ca_record::TOPIC_CAMERA_INFO,
        Record::JointState(j) if j.topic == JointTopic::Measured => ca_record::TOPIC_JOINT_STATES,
        Record::JointState(_) => ca_record::TOPIC_JOINT_COMMAND,
        Record::Tf(t) if t.is_static => ca_record::TOPIC_TF_STATIC,
        Record::Tf(_) => ca_record::TOPIC_TF,
        Record::Markers(_) => ca_record::TOPIC_MARKERS,
        Record::Distances(_) => ca_record::TOPIC_DISTANCES,
        Record::GroundTruth(_) => ca_record::TOPIC_GROUND_TRUTH,
        Record::Fault(_) => ca_record::TOPIC_FAULTS,
        Record::ControlState(_) => ca_record::TOPIC_CONTROL_STATE,
        _ => panic!("record kind not covered by the interop test"),
    }
}

/// Checks one reader's decoded topics against the records we wrote.
fn check_decoded(reader: &str, topics: &Value, records: &[Record]) {
    let mut next: BTreeMap<&str, usize> = BTreeMap::new();
    for record in records {
        let topic = topic_of(record);
        let i = next.entry(topic).or_insert(0);
        let list = topics[topic]
            .as_array()
            .unwrap_or_else(|| panic!("{reader}: no {topic}"));
        let e = list
            .get(*i)
            .unwrap_or_else(|| panic!("{reader}: too few on {topic}"));
        *i += 1;
        assert_eq!(
            e["log_time"].as_u64(),
            Some(record.stamp_ns()),
            "{reader}: {topic}"
        );
        let m = &e["msg"];
        match record {
            Record::DepthImage(r) => check_depth_image(reader, m, r),
            Record::Mask(r) => check_mask(reader, m, r),
            Record::CameraInfo(r) => check_camera_info(reader, m, r),
            Record::JointState(r) => check_joint_state(reader, m, r),
            Record::Tf(r) => check_tf(reader, m, r),
            Record::Markers(r) => check_markers(reader, m, r),
            Record::Distances(r) => check_distances(reader, m, r),
            Record::GroundTruth(r) => check_ground_truth(reader, m, r),
            Record::Fault(r) => check_fault(reader, m, r),
            Record::ControlState(r) => check_control_state(reader, m, r),
            _ => unreachable!(),
        }
    }
    for (topic, n) in next {
        assert_eq!(
            topics[topic].as_array().unwrap().len(),
            n,
            "{reader}: extra on {topic}"
        );
    }
}

fn check_depth_image(reader: &str, m: &Value, r: &ca_record::DepthImageRecord) {
    assert_eq!(stamp_ns(&m["header"]), r.stamp_ns);
    assert_eq!(m["header"]["frame_id"], "camera_depth_optical_frame");
    assert_eq!(m["encoding"], "16UC1", "{reader}");
    assert_eq!(m["step"].as_u64(), Some(u64::from(r.width) * 2), "{reader}");
    assert_eq!(
        (m["width"].as_u64(), m["height"].as_u64()),
        (Some(64), Some(48))
    );
    assert_eq!(m["is_bigendian"].as_u64(), Some(0));
    let bytes: Vec<u8> = r.mm.iter().flat_map(|v| v.to_le_bytes()).collect();
    let got: Vec<u8> = serde_json::from_value(m["data"].clone()).unwrap();
    assert_eq!(got, bytes, "{reader}: depth image bytes");
}

fn check_mask(reader: &str, m: &Value, r: &ca_record::MaskRecord) {
    assert_eq!(m["encoding"], "mono8");
    assert_eq!(m["step"].as_u64(), Some(u64::from(r.width)));
    let want: Vec<u8> = r
        .data
        .iter()
        .map(|&b| if b != 0 { 255 } else { 0 })
        .collect();
    let got: Vec<u8> = serde_json::from_value(m["data"].clone()).unwrap();
    assert_eq!(got, want, "{reader}: mask bytes");
}

fn check_camera_info(_reader: &str, m: &Value, r: &ca_record::CameraInfoRecord) {
    assert_eq!(m["width"].as_u64(), Some(u64::from(r.width)));
    assert_eq!(m["height"].as_u64(), Some(u64::from(r.height)));
    assert_eq!(
        f64s(&m["k"]),
        [r.fx, 0.0, r.cx, 0.0, r.fy, r.cy, 0.0, 0.0, 1.0]
    );
    assert_eq!(
        f64s(&m["p"]),
        [r.fx, 0.0, r.cx, 0.0, 0.0, r.fy, r.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    );
    assert_eq!(m["distortion_model"], "plumb_bob");
}

fn check_joint_state(reader: &str, m: &Value, r: &ca_record::JointStateRecord) {
    assert_eq!(stamp_ns(&m["header"]), r.stamp_ns);
    let names: Vec<String> = serde_json::from_value(m["name"].clone()).unwrap();
    assert_eq!(names[0], "lwr_joint_1");
    assert_eq!(names.len(), 7);
    assert_eq!(
        f64s(&m["position"]),
        r.position_rad,
        "{reader}: joint positions"
    );
    assert_eq!(f64s(&m["velocity"]), r.velocity_rad_s);
    assert_eq!(
        f64s(&m["effort"]),
        r.effort_nm.map(Vec::from).unwrap_or_default()
    );
}

fn check_tf(_reader: &str, m: &Value, r: &ca_record::TfRecord) {
    let t = &m["transforms"][0];
    assert_eq!(
        t["header"]["frame_id"],
        r.transforms[0].parent_frame.as_ref()
    );
    assert_eq!(t["child_frame_id"], r.transforms[0].child_frame.as_ref());
    assert_eq!(
        xyz(&t["transform"]["translation"]),
        r.transforms[0].translation_m
    );
    assert_eq!(
        f(&t["transform"]["rotation"]["w"]),
        r.transforms[0].rotation_xyzw[3]
    );
}

fn check_markers(reader: &str, m: &Value, r: &ca_record::MarkersRecord) {
    for (got, want) in m["markers"].as_array().unwrap().iter().zip(&r.markers) {
        assert_eq!(got["ns"], want.ns.as_ref());
        assert_eq!(got["id"].as_i64(), Some(i64::from(want.id)));
        assert_eq!(
            xyz(&got["pose"]["position"]),
            want.position_in_world_m,
            "{reader}"
        );
        assert_eq!(
            f(&got["pose"]["orientation"]["w"]),
            want.orientation_xyzw[3]
        );
        assert_eq!(xyz(&got["scale"]), want.scale_m);
        assert_eq!(f(&got["color"]["a"]), f64::from(want.color_rgba[3]));
        let points = got["points"].as_array().unwrap();
        if want.kind == ca_record::MarkerKind::Arrow {
            assert_eq!(got["type"].as_i64(), Some(0));
            assert_eq!(xyz(&points[0]), want.arrow_in_world_m[0]);
            assert_eq!(xyz(&points[1]), want.arrow_in_world_m[1]);
        } else {
            assert_eq!(got["type"].as_i64(), Some(2));
            assert!(points.is_empty());
        }
    }
}

fn check_distances(_reader: &str, m: &Value, r: &ca_record::DistancesRecord) {
    assert_eq!(stamp_ns(&m["header"]), r.stamp_ns);
    let points = m["points"].as_array().unwrap();
    assert_eq!(points.len(), r.points.len());
    for ((got, want), name) in points.iter().zip(&r.points).zip(control_point_names()) {
        assert_eq!(got["name"], name.as_str());
        assert!(same(
            f(&got["min_distance_m"]),
            want.min_distance_m.unwrap_or(f64::NAN)
        ));
        assert_eq!(
            xyz(&got["closest_point_in_world"]),
            want.closest_point_in_world_m
        );
        assert_eq!(xyz(&got["repulsive_in_world"]), want.repulsive_in_world_m_s);
        assert_eq!(
            xyz(&got["obstacle_velocity_in_world"]),
            want.obstacle_velocity_in_world_m_s
        );
        assert_eq!(
            got["pixels_in_range"].as_u64(),
            Some(u64::from(want.pixels_in_range))
        );
    }
}

fn check_ground_truth(_reader: &str, m: &Value, r: &ca_record::GroundTruthRecord) {
    assert!(same(f(&m["human_m"]), r.human_m.unwrap_or(f64::NAN)));
    assert!(f(&m["ball_m"]).is_nan());
    assert_eq!((f(&m["table_m"]), f(&m["floor_m"])), (r.table_m, r.floor_m));
    assert_eq!(m["collision"].as_bool(), Some(r.collision));
}

fn check_fault(_reader: &str, m: &Value, r: &ca_record::FaultRecord) {
    assert_eq!(m["kind"], r.kind.as_ref());
    assert_eq!(m["message"], r.message.as_ref());
    assert_eq!(m["active"].as_bool(), Some(r.active));
}

fn check_control_state(reader: &str, m: &Value, r: &ca_record::ControlStateRecord) {
    assert_eq!(stamp_ns(&m["header"]), r.stamp_ns, "{reader}");
    assert_eq!(m["header"]["frame_id"], "world");
    let frame = &m["frame_stamp"];
    assert_eq!(
        frame["sec"].as_u64().unwrap() * 1_000_000_000 + frame["nanosec"].as_u64().unwrap(),
        r.frame_stamp_ns
    );
    assert_eq!(m["hold"].as_bool(), Some(r.hold), "{reader}");
    assert_eq!(m["fault_bits"].as_u64(), Some(u64::from(r.fault_bits)));
    assert_eq!(
        xyz(&m["repulsive_ee_in_world"]),
        r.repulsive_ee_in_world_m_s,
        "{reader}"
    );
    assert_eq!(xyz(&m["tool_in_world"]), r.tool_in_world_m);
    assert_eq!(f(&m["tool_displacement_m"]), r.tool_displacement_m);
    assert_eq!(f64s(&m["desired_velocity"]), r.desired_velocity_rad_s);
}

#[test]
fn our_recording_decodes_in_mcap_and_rosbags_with_the_values_written() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("session.mcap");
    let records = sample_records();
    record(&path, &records, config(&path));
    let v = python("check_ca_recording.py", &[&path]);

    let m = &v["mcap"];
    assert_eq!(m["profile"], "ros2");
    for (name, schema) in m["schemas"].as_object().unwrap() {
        assert_eq!(schema["encoding"], "ros2msg", "{name}");
    }
    assert!(m["schemas"]["sensor_msgs/msg/Image"]["text"]
        .as_str()
        .unwrap()
        .contains(&format!("{}\nMSG: std_msgs/Header\n", "=".repeat(80))));
    for (topic, ch) in m["channels"].as_object().unwrap() {
        assert_eq!(ch["message_encoding"], "cdr", "{topic}");
        let qos = ch["metadata"]["offered_qos_profiles"].as_str().unwrap();
        assert!(qos.contains("reliability: 1"), "{topic}: {qos}");
    }
    let cs = m["schemas"]["ca_msgs/msg/ControlState"]["text"]
        .as_str()
        .unwrap();
    assert!(cs.contains("uint32 FAULT_BACKEND=8\n"), "{cs}");
    // Session metadata, in the order written, as the Python mcap reader sees it.
    let want: Vec<Value> = sample_metadata()
        .into_iter()
        .map(|(name, map)| serde_json::json!({ "name": name, "metadata": map }))
        .collect();
    assert_eq!(m["metadata"], Value::Array(want));
    check_decoded("mcap+mcap_ros2", &m["topics"], &records);
    check_decoded("rosbags", &v["rosbags"]["topics"], &records);
}

#[test]
fn our_cdr_is_byte_identical_to_rosbags_serializer_for_every_type() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("session.mcap");
    let records = sample_records();
    record(&path, &records, config(&path));
    let v = python("check_ca_recording.py", &[&path]);
    let r = &v["rosbags"];
    assert_eq!(
        r["cdr_different"],
        serde_json::json!({}),
        "rosbags re-serialised differently"
    );
    let identical: u64 = r["cdr_identical"]
        .as_object()
        .unwrap()
        .values()
        .map(|n| n.as_u64().unwrap())
        .sum();
    assert_eq!(identical, records.len() as u64);
    assert_eq!(
        r["cdr_identical"].as_object().unwrap().len(),
        12,
        "every topic/type covered"
    );
}

fn read_all(path: &std::path::Path, sel: &TopicSelection) -> Vec<InputMessage> {
    SessionReader::open(path, sel)
        .unwrap()
        .map(|m| m.unwrap())
        .collect()
}

#[test]
fn rosbags_written_bag_reads_with_the_same_values() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    let expected = python("write_rosbags_bag.py", &[&bag]);
    check_rosbags_bag(&bag, &expected);
}

#[test]
fn committed_rosbags_fixture_reads_with_the_same_values() {
    let bag = repo_root().join("fixtures/bags/rosbags_depth");
    let expected: Value =
        serde_json::from_slice(&std::fs::read(bag.join("expected.json")).unwrap()).unwrap();
    check_rosbags_bag(&bag, &expected);
}

fn check_rosbags_bag(bag: &std::path::Path, expected: &Value) {
    // Default selection: topics found by type; the 16UC1 depth topic is picked.
    let msgs = read_all(bag, &TopicSelection::default());
    let reader = SessionReader::open(bag, &TopicSelection::default()).unwrap();
    assert_eq!(
        reader.topics().depth.as_deref(),
        Some("/camera/depth/image_rect_raw")
    );
    assert_eq!(
        reader.topics().joint_states.as_deref(),
        Some("/joint_states")
    );
    let log_times: Vec<u64> = msgs.iter().map(InputMessage::log_time_ns).collect();
    assert!(log_times.windows(2).all(|w| w[0] <= w[1]), "log-time order");
    compare_depth(&msgs, &expected["depth_u16"], 1e-3);
    compare_camera_info(&msgs, &expected["camera_info"]);
    let joints: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let InputMessage::JointState(j) = m {
                Some(j)
            } else {
                None
            }
        })
        .collect();
    let want = expected["joint_states"].as_array().unwrap();
    assert_eq!(joints.len(), want.len());
    for (got, want) in joints.iter().zip(want) {
        assert_eq!(got.stamp_ns, want["stamp_ns"].as_u64().unwrap());
        assert_eq!(
            got.names,
            serde_json::from_value::<Vec<String>>(want["name"].clone()).unwrap()
        );
        assert_eq!(got.position_rad, f64s(&want["position"]));
        assert_eq!(got.velocity_rad_s, f64s(&want["velocity"]));
        assert_eq!(got.role, JointTopic::Measured);
    }
    // Named 32FC1 topic.
    let sel = TopicSelection {
        depth: Some("/camera/depth_f32/image".into()),
        ..Default::default()
    };
    let msgs = read_all(bag, &sel);
    compare_depth(&msgs, &expected["depth_f32"], 1.0);
}

fn compare_depth(msgs: &[InputMessage], want: &Value, scale: f64) {
    let frames: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let InputMessage::Depth(d) = m {
                Some(d)
            } else {
                None
            }
        })
        .collect();
    let want = want.as_array().unwrap();
    assert_eq!(frames.len(), want.len());
    for (got, want) in frames.iter().zip(want) {
        assert_eq!(got.stamp_ns, want["stamp_ns"].as_u64().unwrap());
        assert_eq!(got.log_time_ns, want["log_time_ns"].as_u64().unwrap());
        assert_eq!(u64::from(got.width), want["width"].as_u64().unwrap());
        assert_eq!(u64::from(got.height), want["height"].as_u64().unwrap());
        let values = f64s(&want["values"]);
        assert_eq!(got.depth_m.len(), values.len());
        for (g, w) in got.depth_m.iter().zip(values) {
            // 16UC1: mm → m with the documented expression; 32FC1: bad values → 0.
            let w = if scale == 1.0 {
                if w.is_finite() && w > 0.0 {
                    w as f32
                } else {
                    0.0
                }
            } else {
                (w as u16) as f32 * 1e-3
            };
            assert_eq!(*g, w);
        }
    }
}

fn compare_camera_info(msgs: &[InputMessage], want: &Value) {
    let infos: Vec<_> = msgs
        .iter()
        .filter_map(|m| {
            if let InputMessage::CameraInfo(c) = m {
                Some(c)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(infos.len(), 1);
    let k = f64s(&want["k"]);
    assert_eq!(
        (infos[0].fx, infos[0].fy, infos[0].cx, infos[0].cy),
        (k[0], k[4], k[2], k[5])
    );
    assert_eq!(u64::from(infos[0].width), want["width"].as_u64().unwrap());
}

/// `/ca/safety` (issue 18), on only with `safety_channel`: both Python readers decode the
/// values written, rosbags re-serialises the exact bytes; without the flag the channel is
/// absent and a safety record is dropped, not written.
#[test]
fn safety_channel_decodes_in_mcap_and_rosbags() {
    use ca_record::{PointSafetyRecord, SafetyStateRecord};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("safety.mcap");
    let mut r = SafetyStateRecord {
        stamp_ns: 5_000_000,
        state: SafetyStateRecord::REDUCED,
        count: 2,
        ..Default::default()
    };
    r.points[0] = PointSafetyRecord {
        active: true,
        separation_m: 0.25,
        protective_separation_m: 0.5,
        allowed_speed_m_s: 0.0,
        approach_speed_m_s: -0.125,
    };
    let mut c = config(&path);
    c.safety_channel = true;
    record(&path, &[Record::Safety(r)], c);
    let v = python("check_ca_recording.py", &[&path]);
    for reader in ["mcap", "rosbags"] {
        let m = &v[reader]["topics"]["/ca/safety"][0]["msg"];
        assert_eq!(m["state"].as_u64(), Some(2), "{reader}: {m}");
        let points = m["points"].as_array().unwrap();
        assert_eq!(points.len(), 2, "{reader}");
        assert_eq!(points[0]["name"], "tool");
        assert_eq!(points[0]["active"], true);
        assert_eq!(f(&points[0]["separation_m"]), 0.25, "{reader}: {m}");
        assert_eq!(f(&points[0]["protective_separation_m"]), 0.5);
        assert_eq!(f(&points[0]["allowed_speed_m_s"]), 0.0);
        assert_eq!(f(&points[0]["approach_speed_m_s"]), -0.125);
        assert_eq!(points[1]["name"], "elbow");
        assert_eq!(points[1]["active"], false);
        assert!(f(&points[1]["separation_m"]).is_nan(), "inactive: NaN");
    }
    assert_eq!(v["rosbags"]["cdr_different"], serde_json::json!({}));

    let off = dir.path().join("off.mcap");
    let recorder = ca_record::Recorder::start({
        let mut c = config(&off);
        c.path = off.clone();
        c
    })
    .unwrap();
    recorder.sender().try_send(Record::Safety(r));
    let stats = recorder.finish().unwrap();
    assert_eq!((stats.messages_written, stats.dropped), (0, 1));
}

/// Camera 1's channels (issue 17) in both third-party readers: `mcap` + `mcap-ros2-support`
/// and `rosbags` decode `/camera_1/depth/image_raw`, its camera info and its mask with the
/// size, stamps and frame id written, and rosbags re-serialises each message to the same
/// bytes; camera 0's depth keeps its topic and frame id.
#[test]
fn camera_1_channels_decode_in_mcap_and_rosbags() {
    use ca_record::{CameraInfoRecord, CameraRecord, DepthImageRecord, MaskRecord};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cams.mcap");
    let image = |stamp_ns, k| DepthImageRecord {
        stamp_ns,
        width: 64,
        height: 48,
        mm: common::depth_mm(k),
    };
    let info = CameraInfoRecord {
        stamp_ns: 0,
        width: 64,
        height: 48,
        fx: 50.0,
        fy: 51.0,
        cx: 31.5,
        cy: 23.5,
    };
    let mask = MaskRecord {
        stamp_ns: 20,
        width: 64,
        height: 48,
        data: (0..64 * 48).map(|i| u8::from(i % 3 == 0)).collect(),
    };
    let records = vec![
        Record::Camera(1, CameraRecord::Info(info)),
        Record::DepthImage(image(10, 0)),
        Record::Camera(1, CameraRecord::Depth(image(20, 1))),
        Record::Camera(1, CameraRecord::Mask(mask)),
        Record::Camera(1, CameraRecord::Depth(image(53, 2))),
    ];
    let mut c = config(&path);
    c.extra_cameras = 1;
    record(&path, &records, c);
    let v = python("check_ca_recording.py", &[&path]);
    for reader in ["mcap", "rosbags"] {
        let topics = &v[reader]["topics"];
        let depth = topics["/camera_1/depth/image_raw"].as_array().unwrap();
        let stamps: Vec<u64> = depth
            .iter()
            .map(|m| stamp_ns(&m["msg"]["header"]))
            .collect();
        assert_eq!(stamps, [20, 53], "{reader}");
        for (m, k) in depth.iter().zip([1, 2]) {
            let m = &m["msg"];
            assert_eq!(m["header"]["frame_id"], "camera_depth_optical_frame_1");
            assert_eq!(
                (m["width"].as_u64(), m["height"].as_u64()),
                (Some(64), Some(48))
            );
            let bytes: Vec<u8> = common::depth_mm(k)
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect();
            let got: Vec<u8> = serde_json::from_value(m["data"].clone()).unwrap();
            assert_eq!(got, bytes, "{reader}");
        }
        let info = &topics["/camera_1/depth/camera_info"][0]["msg"];
        assert_eq!(f64s(&info["k"])[..3], [50.0, 0.0, 31.5], "{reader}");
        let mask = &topics["/camera_1/self_filter/mask"][0]["msg"];
        assert_eq!(mask["encoding"], "mono8", "{reader}");
        let d0 = &topics["/camera/depth/image_raw"][0]["msg"]["header"];
        assert_eq!(d0["frame_id"], "camera_depth_optical_frame", "{reader}");
    }
    assert_eq!(v["rosbags"]["cdr_different"], serde_json::json!({}));
    assert_eq!(
        v["rosbags"]["cdr_identical"]["/camera_1/depth/image_raw"],
        2
    );
}
