//! Shared test data and helpers for the ca-record integration tests.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use ca_record::{
    CameraInfoRecord, ControlPointDistance, ControlStateRecord, DepthImageRecord, DistancesRecord,
    FaultRecord, GroundTruthRecord, JointStateRecord, JointTopic, MarkerKind, MarkerRecord,
    MarkersRecord, MaskRecord, Record, Recorder, RecorderConfig, TfRecord, TransformRecord,
};

pub const W: u32 = 64;
pub const H: u32 = 48;

/// Depth pattern in mm for frame `k` (includes 0 = invalid and values > 32767).
pub fn depth_mm(k: u32) -> Vec<u16> {
    (0..W * H)
        .map(|i| {
            if i % 17 == 0 {
                0
            } else {
                (500 + 37 * i + 1000 * k) as u16 ^ 0x8000
            }
        })
        .collect()
}

pub fn joint_position(k: u64) -> [f64; 7] {
    std::array::from_fn(|j| 0.1 * j as f64 + 1e-3 * k as f64 - 0.3)
}

pub fn control_point_names() -> Vec<String> {
    vec!["tool".into(), "elbow".into()]
}

/// A small but complete session: every record kind, interleaved like the daemon does.
pub fn sample_records() -> Vec<Record> {
    let mut out = vec![
        Record::Tf(TfRecord {
            stamp_ns: 0,
            is_static: true,
            transforms: vec![TransformRecord {
                parent_frame: "world".into(),
                child_frame: "camera_depth_optical_frame".into(),
                translation_m: [2.0, 0.1, 1.2],
                rotation_xyzw: [0.5, -0.5, 0.5, -0.5],
            }],
        }),
        Record::CameraInfo(CameraInfoRecord {
            stamp_ns: 0,
            width: W,
            height: H,
            fx: 575.8,
            fy: 575.25,
            cx: 31.5,
            cy: 23.5,
        }),
    ];
    for k in 0..60u64 {
        let stamp_ns = k * 1_000_000; // 1 kHz
        out.push(Record::JointState(JointStateRecord {
            topic: JointTopic::Measured,
            stamp_ns,
            position_rad: joint_position(k),
            velocity_rad_s: [0.01 * k as f64; 7],
            effort_nm: (k % 2 == 0).then_some([1.5; 7]),
        }));
        out.push(Record::JointState(JointStateRecord {
            topic: JointTopic::Command,
            stamp_ns,
            position_rad: joint_position(k + 1),
            velocity_rad_s: [0.0; 7],
            effort_nm: None,
        }));
        if k % 20 == 5 {
            let f = (k / 20) as u32;
            out.push(Record::DepthImage(DepthImageRecord {
                stamp_ns: stamp_ns - 3_000_000, // capture time, before the cycle: out of order
                width: W,
                height: H,
                mm: depth_mm(f),
            }));
            out.push(Record::Mask(MaskRecord {
                stamp_ns: stamp_ns - 3_000_000,
                width: W,
                height: H,
                data: (0..W * H).map(|i| u8::from(i % 5 == 0)).collect(),
            }));
            out.push(Record::Distances(DistancesRecord {
                stamp_ns: stamp_ns - 3_000_000,
                points: vec![
                    ControlPointDistance {
                        min_distance_m: Some(0.25 + f64::from(f)),
                        closest_point_in_world_m: [0.5, -0.25, 0.75],
                        repulsive_in_world_m_s: [0.0, 0.125, -0.5],
                        obstacle_velocity_in_world_m_s: [0.3, 0.0, 0.0],
                        pixels_in_range: 1234,
                    },
                    ControlPointDistance {
                        min_distance_m: None,
                        ..Default::default()
                    },
                ],
            }));
            out.push(Record::Markers(MarkersRecord {
                stamp_ns,
                markers: vec![
                    MarkerRecord {
                        ns: "control_points".into(),
                        id: 0,
                        kind: MarkerKind::Sphere,
                        position_in_world_m: [0.1, 0.2, 0.9 + f64::from(f)],
                        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
                        scale_m: [0.14, 0.14, 0.14],
                        color_rgba: [0.0, 1.0, 0.0, 0.5],
                        arrow_in_world_m: [[0.0; 3]; 2],
                        lifetime_ns: 0,
                    },
                    MarkerRecord {
                        ns: "repulsion".into(),
                        id: 7,
                        kind: MarkerKind::Arrow,
                        position_in_world_m: [0.0; 3],
                        orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
                        scale_m: [0.01, 0.02, 0.03],
                        color_rgba: [1.0, 0.0, 0.0, 1.0],
                        arrow_in_world_m: [[0.1, 0.2, 0.9], [0.1, 0.3, 0.5]],
                        lifetime_ns: 100_000_000,
                    },
                ],
            }));
        }
        if k % 10 == 3 {
            out.push(Record::ControlState(control_state(k)));
        }
        out.push(Record::GroundTruth(GroundTruthRecord {
            stamp_ns,
            human_m: (k > 10).then_some(0.5 - 1e-3 * k as f64),
            ball_m: None,
            table_m: 0.2,
            floor_m: 1.0,
            collision: k == 42,
        }));
    }
    out.push(Record::Fault(FaultRecord {
        stamp_ns: 30_000_000,
        kind: "stale_depth".into(),
        message: "no depth frame for 120 ms".into(),
        active: true,
    }));
    out.push(Record::Tf(TfRecord {
        stamp_ns: 31_000_000,
        is_static: false,
        transforms: vec![TransformRecord {
            parent_frame: "world".into(),
            child_frame: "lwr_tool".into(),
            translation_m: [0.4, 0.0, 0.8],
            rotation_xyzw: [0.0, 1.0, 0.0, 0.0],
        }],
    }));
    out
}

/// A control state for cycle `k` (hold and fault bits vary, NaN-free values with fractions).
pub fn control_state(k: u64) -> ControlStateRecord {
    let x = k as f64;
    ControlStateRecord {
        stamp_ns: k * 1_000_000,
        frame_stamp_ns: if k < 5 { 0 } else { 2_000_000 + k * 999 },
        hold: k % 20 == 13,
        fault_bits: if k % 20 == 13 {
            ControlStateRecord::FAULT_STALE_SENSOR | ControlStateRecord::FAULT_BACKEND
        } else {
            0
        },
        repulsive_ee_in_world_m_s: [0.125 * x, -0.25, 1.0 / 3.0],
        tool_in_world_m: [0.5, 0.1 + 1e-3 * x, 0.75],
        tool_displacement_m: 1e-4 * x,
        desired_velocity_rad_s: std::array::from_fn(|j| 0.01 * j as f64 - 1e-3 * x),
    }
}

/// The session metadata the sample recording carries (like the daemon's `ca_config`).
pub fn sample_metadata() -> Vec<(String, std::collections::BTreeMap<String, String>)> {
    vec![
        (
            "ca_config".into(),
            [(
                "toml".to_string(),
                "[perception]\nrho_m = 0.4 # m\n\n[camera]\nfx = 575.8\n".to_string(),
            )]
            .into_iter()
            .collect(),
        ),
        (
            "ca_session".into(),
            [
                ("seed".to_string(), "7".to_string()),
                ("clock".to_string(), "lockstep".to_string()),
            ]
            .into_iter()
            .collect(),
        ),
    ]
}

pub fn config(path: &Path) -> RecorderConfig {
    let mut c = RecorderConfig::new(path);
    c.control_point_names = control_point_names();
    c.metadata = sample_metadata();
    c
}

/// Records `records` to `path` through the real threaded recorder; asserts nothing dropped.
pub fn record(path: &Path, records: &[Record], mut config: RecorderConfig) {
    config.path = path.to_path_buf();
    config.queue_capacity = records.len() + 1;
    let recorder = Recorder::start(config).unwrap();
    let tx = recorder.sender();
    for r in records {
        assert_eq!(tx.try_send(r.clone()), ca_record::SendStatus::Queued);
    }
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.dropped, 0);
    assert_eq!(stats.messages_written, records.len() as u64);
}

pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `tests/python/<script> args…` with the tests' own Python environment (made under
/// `target/` on first need, see `ca_testkit::python`) and parses its stdout as JSON. Fails,
/// never skips, when the environment cannot be made.
pub fn python(script: &str, args: &[&Path]) -> serde_json::Value {
    let script_path = repo_root().join("tests/python").join(script);
    let interpreter = ca_testkit::python();
    let output = Command::new(interpreter)
        .arg(&script_path)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {} ({e})", interpreter.display()));
    assert!(
        output.status.success(),
        "{} failed ({}):\n{}",
        script_path.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "{script} printed invalid JSON ({e}): {}",
            String::from_utf8_lossy(&output.stdout)
        )
    })
}
