//! Several cameras (issue 17) through the daemon: an obstacle only the second camera sees is
//! still avoided; `render --camera N` renders that camera.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn summary(config: &str, sets: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("summary.json");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ca-daemon"));
    cmd.current_dir(workspace())
        .args([config, "-q", "--no-record", "--summary-json"])
        .arg(&path);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// The touch scene with camera 0 turned away from the person (it sees the floor beside the
/// arm, never the person): alone, it lets the hand reach the held arm; with the lab's Kinect
/// as camera 1 the arm gives way and nothing touches it.
#[test]
fn an_obstacle_only_the_second_camera_sees_is_avoided() {
    let away = [
        "session.duration_s=5",
        "camera.position_m=[-0.3, -1.8, 1.2]",
        "camera.look_at_m=[-0.3, -4.0, 0.8]",
    ];
    let alone = summary("config/scenarios/touch.toml", &away);
    assert!(alone["collisions"].as_u64().unwrap() >= 1, "{alone}");
    let mut sets = away.to_vec();
    sets.push("extra_cameras=[{seed = 2, phase_ms = 10.0}]");
    let both = summary("config/scenarios/touch.toml", &sets);
    assert_eq!(both["collisions"], 0, "{both}");
    assert!(both["ground_truth_min_distance_m"].as_f64().unwrap() > 0.03, "{both}");
    assert!(both["max_tool_displacement_m"].as_f64().unwrap() > 0.2, "{both}");
    assert_eq!(both["frames"], 2 * alone["frames"].as_u64().unwrap(), "{both}");
}

/// `render --camera 1` writes camera 1's frame and its pose; a camera the config lacks is
/// an error, not a panic.
#[test]
fn render_takes_the_camera_index() {
    let dir = tempfile::tempdir().unwrap();
    let run = |camera: &str| {
        Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(workspace())
            .args(["render", "config/scenarios/touch-two-cameras.toml", "--camera", camera])
            .arg("--out")
            .arg(dir.path().join(format!("cam{camera}.png")))
            .arg("--info-json")
            .arg(dir.path().join(format!("cam{camera}.json")))
            .output()
            .unwrap()
    };
    for camera in ["0", "1"] {
        let out = run(camera);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let info = |c: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.path().join(format!("cam{c}.json"))).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    // Camera 1 stands at (−0.6, 2.0, 1.6) m (the scenario file); camera 0 at the lab's place.
    let t1: Vec<f64> = (0..3)
        .map(|r| info("1")["world_from_camera"][r][3].as_f64().unwrap())
        .collect();
    assert!((t1[0] + 0.6).abs() < 1e-9 && (t1[1] - 2.0).abs() < 1e-9 && (t1[2] - 1.6).abs() < 1e-9);
    assert!((info("0")["world_from_camera"][0][3].as_f64().unwrap() + 2.0).abs() < 1e-9);
    let bad = run("2");
    assert_eq!(bad.status.code(), Some(2), "{}", String::from_utf8_lossy(&bad.stderr));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--camera 2"));
}

#[test]
fn touch_with_two_cameras_sees_past_the_person() {
    let s = summary("config/scenarios/touch-two-cameras.toml", &[]);
    assert_eq!(s["collisions"], 0, "{s}");
    assert!(s["ground_truth_min_distance_m"].as_f64().unwrap() > 0.03, "{s}");
    // One camera reads −r = −0.09 m here: the person's shadow assumed occupied.
    assert!(s["min_control_point_distance_m"].as_f64().unwrap() > -0.05, "{s}");
    assert_eq!(s["faults"]["total"], 0, "{s}");
}

#[test]
fn walk_in_with_two_cameras_no_collision() {
    let s = summary("config/scenarios/walk-in-two-cameras.toml", &[]);
    assert_eq!(s["collisions"], 0, "{s}");
}
