//! Speed and separation monitoring (issue 18) in the lockstep scenarios, judged by the
//! simulator's ground truth: each SSM scenario in both modes, the empty scene with SSM on,
//! and the same person without SSM as the contrast that shows the check can fail.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `config/scenarios/{name}.toml` in lockstep, unrecorded, and returns its summary.
fn run(name: &str, extra: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let config = format!("config/scenarios/{name}.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args([config.as_str(), "-q", "--no-record", "--summary-json"])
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

/// The done-when for one run: no ground-truth violation, and whenever the person
/// touches the arm (true distance < 2 cm) the arm is not moving toward them.
fn assert_ssm_holds(name: &str, s: &serde_json::Value) {
    assert_eq!(s["ground_truth_ssm_violations"], 0, "{name}: {s}");
    assert!(
        f(s, "contact_approach_speed_max_m_s") <= 0.05,
        "{name}: {s}"
    );
    assert_eq!(s["faults"]["total"], 0, "{name}: {s}");
    // Every contact is the person walking into an arm that was not moving toward them.
    assert_eq!(
        s["collisions"], s["collisions_arm_not_approaching"],
        "{name}: {s}"
    );
}

#[test]
fn touch_ssm_holds_in_both_modes() {
    let avoid = run("touch-ssm", &[]);
    assert_ssm_holds("touch-ssm avoid", &avoid);
    assert!(f(&avoid, "ssm_reduced_s") > 0.1, "never reduced: {avoid}");
    let stop = run("touch-ssm", &["--set", "safety.mode=stop"]);
    assert_ssm_holds("touch-ssm stop", &stop);
    assert!(
        stop["ssm_protective_stops"].as_u64().unwrap() >= 1,
        "{stop}"
    );
    assert_eq!(f(&stop, "ssm_reduced_s"), 0.0, "{stop}");
}

#[test]
fn walk_in_ssm_holds_in_both_modes_and_the_task_returns() {
    let avoid = run("walk-in-ssm", &[]);
    assert_ssm_holds("walk-in-ssm avoid", &avoid);
    // It evades, if little: the cap forbids every approach, so the tool moves a few
    // centimetres (0.065 m with per-frame distances, 0.050 m with per-cycle ones), where the
    // run without SSM flees about 1 m.
    assert!(
        f(&avoid, "max_tool_displacement_m") > 0.03,
        "never evaded: {avoid}"
    );
    assert!(f(&avoid, "final_tool_position_error_m") < 0.01, "{avoid}");
    let stop = run("walk-in-ssm", &["--set", "safety.mode=stop"]);
    assert_ssm_holds("walk-in-ssm stop", &stop);
    assert!(
        stop["ssm_protective_stops"].as_u64().unwrap() >= 1,
        "{stop}"
    );
    assert!(f(&stop, "final_tool_position_error_m") < 0.01, "{stop}");
}

/// Without SSM the same person produces violations: the ground-truth check can fail.
#[test]
fn walk_in_without_ssm_violates() {
    let s = run("walk-in-ssm", &["--set", "safety.enabled=false"]);
    assert!(
        s["ground_truth_ssm_violations"].as_u64().unwrap() > 0,
        "{s}"
    );
    assert_eq!(f(&s, "ssm_reduced_s"), 0.0, "{s}");
    assert_eq!(s["ssm_protective_stops"], 0, "{s}");
}

#[test]
fn rush_stop_mode_holds() {
    let stop = run("rush", &["--set", "safety.mode=stop"]);
    assert_ssm_holds("rush stop", &stop);
    assert!(
        stop["ssm_protective_stops"].as_u64().unwrap() >= 1,
        "{stop}"
    );
}

/// Mode avoid in the rush: no ground-truth violation (the link surface around the shoulder
/// sphere turning about A1/A2 was the last one, `ssm_extent.rs`), no approach at contact.
#[test]
fn rush_avoid_mode_holds() {
    let avoid = run("rush", &[]);
    assert_ssm_holds("rush avoid", &avoid);
    assert!(f(&avoid, "ssm_reduced_s") > 0.1, "never reduced: {avoid}");
}

#[test]
fn empty_with_ssm_is_never_reduced_or_stopped() {
    for mode in ["avoid", "stop"] {
        let s = run(
            "empty",
            &[
                "--set",
                "safety.enabled=true",
                "--set",
                &format!("safety.mode={mode}"),
            ],
        );
        assert_eq!(f(&s, "ssm_reduced_s"), 0.0, "{mode}: {s}");
        assert_eq!(s["ssm_protective_stops"], 0, "{mode}: {s}");
        assert!(f(&s, "max_tool_displacement_m") < 0.001, "{mode}: {s}");
    }
}

/// `/ca/safety` is recorded every cycle with SSM on (and decodes with the state and the
/// points), not at all with it off; the report draws `safety.png` only for the former.
#[test]
fn safety_is_recorded_and_reported_only_when_on() {
    use ca_record::{InputMessage, SessionReader, TopicSelection};
    let dir = tempfile::tempdir().unwrap();
    for (on, name) in [(true, "on"), (false, "off")] {
        let file = dir.path().join(format!("{name}.mcap"));
        let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(workspace())
            .args(["config/scenarios/touch-ssm.toml", "-q", "--duration-s", "3"])
            .args(["--set", &format!("safety.enabled={on}"), "--record"])
            .arg(&file)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (mut safety, mut reduced, mut commands) = (0u64, 0u64, 0u64);
        for m in SessionReader::open(&file, &TopicSelection::default()).unwrap() {
            match m.unwrap() {
                InputMessage::Safety(s) => {
                    safety += 1;
                    assert_eq!(s.names.len(), 10, "the default control points");
                    assert_eq!(s.names[0], "tool");
                    reduced += u64::from(s.state.state == 2);
                }
                InputMessage::ControlState(_) => commands += 1,
                _ => {}
            }
        }
        let report = dir.path().join(format!("report-{name}"));
        let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(workspace())
            .arg("report")
            .arg(&file)
            .arg("--out")
            .arg(&report)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
        if on {
            assert_eq!(safety, commands, "one /ca/safety per /ca/control_state");
            assert!(reduced > 0, "never reduced in 3 s of touch");
            assert!(report.join("safety.png").exists());
            assert!(md.contains("safety.png"), "{md}");
        } else {
            assert_eq!(safety, 0);
            assert!(!report.join("safety.png").exists());
            assert!(!md.contains("safety.png"), "{md}");
        }
    }
}
