//! The live view (issue 16) against a real Foxglove WebSocket client: Python `websockets`
//! speaking the foxglove.sdk.v1 protocol, decoding the CDR with `mcap-ros2-support` from
//! the schema text the server advertised (tests/python/live_client.py). Each session runs
//! inside its own network namespace (`unshare -n`, only `lo` up): all traffic stays on
//! 127.0.0.1 and the port is the free one the daemon picked (`--live 127.0.0.1:0`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs a realtime lab session of `duration_s` with one client (`read` or `stall` for
/// `client_s`); returns (the client's result, the session summary).
fn live_session(client: &str, client_s: f64, duration_s: f64) -> (Value, Value) {
    live_session_of("config/lab.toml", client, client_s, duration_s)
}

/// One realtime session at a time: two at once on the 2-core test machine miss the camera
/// rate the tests check.
static ONE_SESSION: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// [`live_session`] of the session config `config`.
fn live_session_of(config: &str, client: &str, client_s: f64, duration_s: f64) -> (Value, Value) {
    let _turn = ONE_SESSION.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let python = ca_testkit::python();
    let out = Command::new("unshare")
        .current_dir(workspace())
        .args([
            "-n",
            "--",
            "sh",
            "-c",
            "ip link set lo up && exec \"$@\"",
            "sh",
        ])
        .arg(python)
        .args([
            "tests/python/live_session.py",
            client,
            &client_s.to_string(),
        ])
        .arg(&summary)
        .arg("--")
        .arg(env!("CARGO_BIN_EXE_ca-daemon"))
        .args([config, "--clock", "realtime", "--no-record", "-q"])
        .args(["--duration-s", &duration_s.to_string()])
        // No real-time priority: the test machine may not grant it, and its absence
        // changes nothing the assertions look at.
        .args(["--set", "session.realtime_priority=0"])
        // The control thread's allocations after its first second, with the view on.
        .args(["--set", "session.count_allocations=true"])
        .output()
        .expect("run unshare (util-linux) with the live session");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "live_session.py failed: {stderr}");
    let result: Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    assert_eq!(result["exit"], 0, "the session failed: {stderr}");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    (result["client"].clone(), summary)
}

fn stamps(topic: &Value) -> Vec<u64> {
    topic["stamps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect()
}

#[test]
fn a_reading_client_gets_the_recordings_channels_at_the_camera_rate() {
    let read_s = 3.0;
    let (client, summary) = live_session("read", read_s, 5.0);
    // Every channel of the recording, same topic names.
    let mut expected: Vec<&str> = ca_record::CHANNELS.iter().map(|c| c.topic).collect();
    expected.sort_unstable();
    let advertised: Vec<&str> = client["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert_eq!(advertised, expected);
    let topics = &client["topics"];
    // The lab camera: 640×480 at 30 Hz, depth 16UC1 (2 bytes a pixel), mask mono8.
    let depth = &topics["/camera/depth/image_raw"];
    assert_eq!(
        (&depth["width"], &depth["height"]),
        (&640.into(), &480.into())
    );
    assert_eq!(depth["encoding"], "16UC1");
    assert_eq!(
        (&depth["step"], &depth["data_len"]),
        (&1280.into(), &614_400.into())
    );
    let mask = &topics["/ca/self_filter/mask"];
    assert_eq!(mask["encoding"], "mono8");
    assert_eq!(mask["data_len"], 307_200);
    // At least 0.9× the camera rate over the time the client read (its first frame may
    // come a moment after it subscribed), and the stamps one frame period apart.
    let depth_stamps = stamps(depth);
    let frames = depth_stamps.len() as f64;
    assert!(
        frames >= 0.9 * 30.0 * (read_s - 0.2),
        "{frames} frames in {read_s} s"
    );
    let span_s = (depth_stamps[depth_stamps.len() - 1] - depth_stamps[0]) as f64 * 1e-9;
    assert!(
        (frames - 1.0) / span_s >= 0.9 * 30.0,
        "{frames} frames over {span_s} s"
    );
    // The mask of every frame, stamped like its depth image.
    assert_eq!(stamps(mask), depth_stamps);
    // tf: every link of the arm; the camera mount sent to this (new) subscriber.
    let links = topics["/tf"]["children"].as_array().unwrap();
    for link in ["lwr_link_1", "lwr_link_7", "lwr_tool"] {
        assert!(links.iter().any(|l| l == link), "{link} not in {links:?}");
    }
    assert_eq!(
        topics["/tf_static"]["children"],
        serde_json::json!(["camera_depth_optical_frame"])
    );
    // Markers: the control spheres and the repulsion arrows of every control point.
    let markers = &topics["/ca/markers"];
    assert_eq!(
        markers["namespaces"],
        serde_json::json!(["control_points", "repulsion"])
    );
    let points = topics["/ca/distances"]["points"].as_u64().unwrap();
    assert_eq!(markers["markers"].as_u64().unwrap(), 2 * points);
    // Joint states decimated to about 50 Hz (1 kHz in the recording).
    let joints = stamps(&topics["/joint_states"]);
    let joint_hz =
        (joints.len() - 1) as f64 / ((joints[joints.len() - 1] - joints[0]) as f64 * 1e-9);
    assert!((40.0..=51.0).contains(&joint_hz), "{joint_hz} Hz");
    assert!(summary["live_dropped"].is_u64(), "{summary}");
    // Serving a subscribed client allocated nothing on the control thread.
    assert_eq!(summary["control_thread_allocations"], 0, "{summary}");
}

/// With two cameras (issue 17) the view also serves camera 1's depth image, camera info and
/// mask on `/camera_1/...`, as the recording holds them: its own frames (captured half a
/// period after camera 0's), its mount on `/tf_static`.
#[test]
fn a_second_camera_has_its_own_live_channels() {
    let read_s = 2.5;
    let config = "config/scenarios/touch-two-cameras.toml";
    let (client, summary) = live_session_of(config, "read", read_s, 4.0);
    let mut expected: Vec<String> = ca_record::CHANNELS
        .iter()
        .map(|c| c.topic.to_string())
        .chain(ca_record::camera_channels(1).map(|c| c.0))
        .collect();
    expected.sort_unstable();
    assert_eq!(client["channels"], serde_json::json!(expected));
    let topics = &client["topics"];
    let (depth0, depth1) = (
        &topics["/camera/depth/image_raw"],
        &topics["/camera_1/depth/image_raw"],
    );
    assert_eq!(
        (&depth1["width"], &depth1["height"], &depth1["encoding"]),
        (&640.into(), &480.into(), &"16UC1".into())
    );
    let (stamps0, stamps1) = (stamps(depth0), stamps(depth1));
    // Not the measured rate (two cameras on a loaded test machine): frames keep coming.
    assert!(
        stamps1.len() as f64 >= 0.5 * 30.0 * read_s,
        "{} frames",
        stamps1.len()
    );
    // Its own frames, not camera 0's (the cameras are half a period apart; under load a
    // late capture can land on the other camera's cycle, so not every stamp differs).
    let shared = stamps1.iter().filter(|t| stamps0.contains(t)).count();
    assert!(shared * 2 < stamps1.len(), "{shared} of {stamps1:?}");
    // Each mask is one of camera 1's frames (a client that does not keep up with two
    // cameras' images loses some: the SDK drops a full queue's oldest).
    let masks1 = stamps(&topics["/camera_1/self_filter/mask"]);
    assert!(!masks1.is_empty() && masks1.iter().all(|t| stamps1.contains(t)));
    assert_eq!(topics["/camera_1/self_filter/mask"]["encoding"], "mono8");
    assert_eq!(
        topics["/tf_static"]["children"],
        serde_json::json!(["camera_depth_optical_frame", "camera_depth_optical_frame_1"])
    );
    assert_eq!(summary["cameras"], 2, "{summary}");
    assert_eq!(summary["control_thread_allocations"], 0, "{summary}");
}

#[test]
fn a_stalled_client_loses_messages_and_the_session_completes() {
    let duration_s = 4.0;
    let (client, summary) = live_session("stall", duration_s, duration_s);
    assert_eq!(client["stalled"], true);
    // The whole session ran (cycles of 1 ms; a blocked loop would have far fewer).
    let cycles = summary["cycles"].as_u64().unwrap() as f64;
    assert!(cycles >= 0.5 * duration_s * 1000.0, "{summary}");
    assert!(summary["live_dropped"].as_u64().unwrap() > 0, "{summary}");
}

#[test]
fn a_bad_live_address_or_backlog_is_exit_2_naming_the_key() {
    for (args, key) in [
        (&["--live", "nowhere"][..], "live.address"),
        (
            &["--set", "live.client_backlog=0"][..],
            "live.client_backlog",
        ),
        (
            &["--set", "live.state_rate_hz=-5"][..],
            "live.state_rate_hz",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(workspace())
            .args([
                "config/lab.toml",
                "--clock",
                "realtime",
                "--no-record",
                "-q",
            ])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        let line = err.trim().lines().last().unwrap_or_default();
        assert!(line.contains(&format!("key `{key}`")), "{args:?}: {err}");
    }
}
