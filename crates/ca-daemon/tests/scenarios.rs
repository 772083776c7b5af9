//! The paper's claims as scenario tests (SPEC §9, issue 8). Each scenario's thresholds are
//! stated in its file under config/scenarios/ and checked here from `--summary-json`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs a scenario in lockstep without recording and returns its summary.
fn scenario(name: &str, extra: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let config = format!("config/scenarios/{name}.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args([config.as_str(), "--no-record", "-q", "--summary-json"])
        .arg(&summary)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap()
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

#[test]
fn touch_no_collision_and_the_tool_returns() {
    let s = scenario("touch", &[]);
    assert_eq!(s["collisions"], 0, "{s}");
    assert!(f(&s, "ground_truth_min_distance_m") > 0.03, "{s}");
    assert!(
        f(&s, "max_tool_displacement_m") > 0.05,
        "the arm never evaded: {s}"
    );
    assert!(f(&s, "final_tool_position_error_m") < 0.01, "{s}");
    assert_eq!(s["faults"]["total"], 0, "{s}");
}

#[test]
fn sweep_collides_without_rotation_and_avoids_with_it() {
    let off = scenario("sweep", &["--set", "perception.velocity_rotation=false"]);
    assert!(
        off["collisions"].as_u64().unwrap() >= 1,
        "rotation off: {off}"
    );
    let on = scenario("sweep", &[]);
    assert_eq!(on["collisions"], 0, "rotation on: {on}");
    assert!(f(&on, "ground_truth_min_distance_m") > 0.0, "{on}");
}

#[test]
fn empty_scene_does_not_move_the_arm() {
    let s = scenario("empty", &[]);
    assert!(f(&s, "max_tool_displacement_m") < 0.001, "{s}");
    assert!(
        s["min_control_point_distance_m"].is_null(),
        "something repelled: {s}"
    );
}

#[test]
fn walk_in_no_collision() {
    let s = scenario("walk-in", &[]);
    assert_eq!(s["collisions"], 0, "{s}");
}
