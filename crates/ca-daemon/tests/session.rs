//! End-to-end tests of `ca-daemon CONFIG`: config errors, lockstep determinism, fault
//! handling. Sessions are short lockstep runs (a few simulated seconds).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn daemon(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args(args)
        .output()
        .expect("run ca-daemon")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn summary(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn unknown_config_key_names_key_and_line_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(
        &cfg,
        "[session]\nduration_s = 1.0\n\n[perception]\nrho = 0.4\n",
    )
    .unwrap();
    let out = daemon(&[cfg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("bad.toml:5"), "{err}");
    assert!(err.contains("perception.rho"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn wrong_type_in_set_override_is_rejected() {
    let out = daemon(&["config/lab.toml", "--set", "session.duration_s=\"long\""]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--set"), "{}", stderr(&out));
}

#[test]
fn missing_config_file_is_a_clear_error() {
    let out = daemon(&["config/does-not-exist.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("does-not-exist.toml"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn print_default_config_is_a_valid_config() {
    let out = daemon(&["--print-default-config"]);
    assert!(out.status.success());
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("default.toml");
    std::fs::write(&cfg, &out.stdout).unwrap();
    let check = daemon(&[
        cfg.to_str().unwrap(),
        "--clock",
        "lockstep",
        "--duration-s",
        "0.2",
        "--no-record",
        "-q",
    ]);
    assert!(check.status.success(), "{}", stderr(&check));
}

fn lockstep(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, serde_json::Value) {
    let rec = dir.join(format!("{name}.mcap"));
    let sum = dir.join(format!("{name}.json"));
    let mut args = vec![
        "config/lab.toml",
        "--clock",
        "lockstep",
        "-q",
        "--record",
        rec.to_str().unwrap(),
        "--summary-json",
        sum.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = daemon(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    (rec, summary(&sum))
}

#[test]
fn two_lockstep_runs_record_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let extra = ["--duration-s", "1.5", "--set", "human.enter_time_s=0.0"];
    let (a, sa) = lockstep(dir.path(), "a", &extra);
    let (b, _) = lockstep(dir.path(), "b", &extra);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ba.len() > 10_000);
    assert!(
        ba == bb,
        "lockstep recordings differ ({} vs {} bytes)",
        ba.len(),
        bb.len()
    );
    assert_eq!(sa["records_dropped"], 0);
}

#[test]
fn summary_json_has_every_key() {
    let dir = tempfile::tempdir().unwrap();
    let (_, s) = lockstep(dir.path(), "keys", &["--duration-s", "0.5"]);
    for key in [
        "duration_s",
        "frames",
        "cycles",
        "deadline_misses",
        "loop_period_us",
        "perception_time_us",
        "min_control_point_distance_m",
        "ground_truth_min_distance_m",
        "collisions",
        "faults",
        "records_dropped",
        "max_tool_displacement_m",
        "final_tool_position_error_m",
    ] {
        assert!(s.get(key).is_some(), "missing key {key}");
    }
    for key in ["p50", "p99", "max"] {
        assert!(s["loop_period_us"].get(key).is_some());
        assert!(s["perception_time_us"].get(key).is_some());
    }
    assert_eq!(s["cycles"], 500);
    assert_eq!(s["frames"], 15);
}

#[test]
fn nan_frames_raise_a_fault_and_hold() {
    let dir = tempfile::tempdir().unwrap();
    let (_, s) = lockstep(
        dir.path(),
        "nan",
        &[
            "--duration-s",
            "1.5",
            "--set",
            "faults.inject_nan_start_s=0.5",
            "--set",
            "faults.inject_nan_duration_s=0.3",
        ],
    );
    assert!(s["faults"]["nan"].as_u64().unwrap() >= 1, "{s}");
    assert_eq!(s["collisions"], 0);
}
