//! The paper's claims as scenario tests (SPEC §9, issue 8). Each scenario's thresholds are
//! stated in its file under config/scenarios/ and checked here from `--summary-json`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs a scenario in lockstep, recorded, and returns its summary after checking the
/// Cartesian speed bound (issue 21) on the recorded commands.
fn scenario(name: &str, extra: &[&str]) -> serde_json::Value {
    scenario_with_bound(name, extra, DEFAULT_MAX_POINT_SPEED_M_S)
}

/// [`scenario`] for a session whose `control.max_point_speed_m_s` is `bound`.
fn scenario_with_bound(name: &str, extra: &[&str], bound: f64) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let summary = dir.path().join("summary.json");
    let recording = dir.path().join("session.mcap");
    let config = format!("config/scenarios/{name}.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args([config.as_str(), "-q", "--summary-json"])
        .arg(&summary)
        .arg("--record")
        .arg(&recording)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    check_speed_bound(name, &recording, &s, bound);
    s
}

/// `control.max_point_speed_m_s` by default (no shipped scenario changes it).
const DEFAULT_MAX_POINT_SPEED_M_S: f64 = 1.0;

/// Largest control-point speed of the recorded joint commands, by the `k` crate's own
/// forward kinematics of models/lwr4.urdf (not ca-kin's), differenced over the stamps.
fn commanded_point_speed_m_s(recording: &Path) -> f64 {
    use ca_record::{InputMessage, JointTopic, SessionReader, TopicSelection};
    let robot = k::Chain::<f64>::from_urdf_file(workspace().join("models/lwr4.urdf")).unwrap();
    let arm = k::SerialChain::from_end(robot.find_link("lwr_tool").unwrap());
    assert_eq!(arm.dof(), 7);
    let points = ca_kin::default_control_points();
    let mut previous: Option<(u64, Vec<k::nalgebra::Point3<f64>>)> = None;
    let mut max_speed: f64 = 0.0;
    for m in SessionReader::open(recording, &TopicSelection::default()).unwrap() {
        let InputMessage::JointState(j) = m.unwrap() else {
            continue;
        };
        if j.role != JointTopic::Command {
            continue;
        }
        arm.set_joint_positions(&j.position_rad).unwrap();
        arm.update_transforms();
        let centers: Vec<_> = points
            .iter()
            .map(|p| {
                let t = robot.find_link(&p.link).unwrap().world_transform().unwrap();
                let [x, y, z] = p.offset_in_link_m;
                t * k::nalgebra::Point3::new(x, y, z)
            })
            .collect();
        if let Some((t0, c0)) = &previous {
            let dt = (j.stamp_ns - t0) as f64 * 1e-9;
            for (a, b) in centers.iter().zip(c0) {
                max_speed = max_speed.max((a - b).norm() / dt);
            }
        }
        previous = Some((j.stamp_ns, centers));
    }
    max_speed
}

/// Issue 21: every control point within the bound + 2 %, recomputed from the commands with
/// an independent FK; the summary's value (from the measured joints) agrees with it.
fn check_speed_bound(name: &str, recording: &Path, s: &serde_json::Value, bound: f64) {
    let commanded = commanded_point_speed_m_s(recording);
    let measured = f(s, "max_control_point_speed_m_s");
    assert!(
        commanded <= bound * 1.02,
        "{name}: a control point commanded at {commanded:.4} m/s, bound {bound} m/s"
    );
    assert!(
        measured <= bound * 1.02,
        "{name}: a control point measured at {measured:.4} m/s, bound {bound} m/s"
    );
    assert!(
        (measured - commanded).abs() <= 0.01 * commanded.max(0.01),
        "{name}: measured {measured} m/s vs commanded {commanded} m/s"
    );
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

/// Issue 17: the empty scene with the second Kinect of the two-camera scenes, 2.5–2.8 m
/// from the table and the arm, steeply above them. Its noise there (σ_z ≈ 10–12 mm, half a
/// disparity step ≈ 9–11 mm) exceeds the support plane's 0.03 m height over the table top
/// and the self-filter's 0.04 m: with the margins as configured
/// (`perception.noise_margin_sigmas=0`) it read table pixels at z ≈ 0.03 m within 0.21 m of
/// the base, then single arm pixels 0.02–0.03 m from the arm's own control points, and
/// moved the tool 17 mm in 4 s. The same check as the one-camera empty scene.
#[test]
fn empty_scene_with_two_cameras_does_not_move_the_arm() {
    let s = scenario(
        "empty",
        &[
            "--set",
            "extra_cameras=[{position_m=[1.2, -1.6, 1.8], look_at_m=[-0.4, -0.2, 0.4], \
             phase_ms=16.7, seed=2}]",
        ],
    );
    assert_eq!(s["cameras"], 2, "{s}");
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

/// Issue 21: at the ISO 10218 reduced speed (0.25 m/s) every control point stays within it
/// while the arm still evades. (The pursuing hand, at 0.5 m/s, then catches the tool: the
/// bound trades the paper's avoidance for a known speed, so collisions are not asserted.)
#[test]
fn touch_at_the_reduced_speed_bound_stays_within_it() {
    let s = scenario_with_bound(
        "touch",
        &["--set", "control.max_point_speed_m_s=0.25"],
        0.25,
    );
    assert!(
        f(&s, "max_tool_displacement_m") > 0.05,
        "the arm never evaded: {s}"
    );
}
