//! Per-cycle distances in a session (issue 19): with `perception.distance_rate_hz` at the
//! control rate every cycle after the first result is evaluated at its own measured pose
//! (pose age 0), at a quarter of it every fourth and on each new frame, and with 0 the distances are the frame's,
//! at the capture-time pose (age: the lockstep latency and more).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A short lockstep lab session (person already in the cell) with `extra`; its summary.
fn run(dir: &Path, name: &str, extra: &[&str]) -> serde_json::Value {
    let sum = dir.join(format!("{name}.json"));
    let mut args = vec![
        "config/lab.toml",
        "--clock",
        "lockstep",
        "-q",
        "--no-record",
        "--duration-s",
        "0.6",
        "--set",
        "human.enter_time_s=0.0",
        "--summary-json",
        sum.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args(&args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(sum).unwrap()).unwrap()
}

#[test]
fn distances_are_evaluated_at_the_rate_and_the_pose_age_follows() {
    let dir = tempfile::tempdir().unwrap();
    let every = run(dir.path(), "every", &[]);
    let quarter = run(
        dir.path(),
        "quarter",
        &["--set", "perception.distance_rate_hz=250"],
    );
    let off = run(
        dir.path(),
        "off",
        &["--set", "perception.distance_rate_hz=0"],
    );
    let updates = |s: &serde_json::Value| s["distance_updates"].as_u64().unwrap();
    let age = |s: &serde_json::Value, k: &str| s["distance_pose_age_us"][k].as_f64().unwrap();
    // The first result is usable at 33.3 ms + 10 ms latency: cycles 44..600.
    let usable: u64 = 600 - 44;
    assert!(
        updates(&every) + 2 >= usable && updates(&every) <= usable + 1,
        "{}",
        updates(&every)
    );
    // Every fourth cycle, and at once on each new frame (17 frames, 13 usable).
    let q = updates(&quarter);
    assert!((usable / 4..=usable / 4 + 14).contains(&q), "{q}");
    assert_eq!(updates(&off), 0);
    // Histogram bins of 1 µs, reported at their upper edge.
    assert!(age(&every, "p50") <= 1.0, "{every}");
    assert!(
        age(&quarter, "p99") <= 4001.0 && age(&quarter, "p50") >= 1000.0,
        "{quarter}"
    );
    assert!(age(&off, "p50") >= 10_000.0, "{off}");
}
