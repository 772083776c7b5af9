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
fn wrong_type_in_set_override_names_the_key_and_exits_2() {
    for (item, key) in [
        ("session.duration_s=\"long\"", "session.duration_s"),
        (
            "perception.velocity_rotation=\"yes\"",
            "perception.velocity_rotation",
        ),
    ] {
        let out = daemon(&["config/lab.toml", "--set", item]);
        assert_eq!(out.status.code(), Some(2));
        let err = stderr(&out);
        let line = err.lines().last().unwrap_or_default();
        assert!(line.contains(&format!("key `{key}`")), "{err}");
        assert!(line.contains("--set"), "{err}");
    }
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

/// The controller adds control point 0's repulsion to the tool's velocity: a configured list
/// that does not start with the tool point is a config error, not an elbow driving the tool.
#[test]
fn control_points_not_starting_with_the_tool_are_rejected() {
    let points = "perception.control_points=[\
        { name = \"elbow\", link = \"lwr_link_4\", offset_in_link_m = [0.0, 0.0, 0.0], radius_m = 0.1 }, \
        { name = \"tool\", link = \"lwr_tool\", offset_in_link_m = [0.0, 0.0, 0.0], radius_m = 0.1 }]";
    let out = daemon(&[
        "config/lab.toml",
        "--clock",
        "lockstep",
        "--duration-s",
        "0.1",
        "-q",
        "--set",
        points,
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    let errors: Vec<&str> = err.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains("perception.control_points"), "{err}");
    assert!(
        errors[0].contains("elbow") && errors[0].contains("lwr_tool"),
        "{err}"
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

/// Without a recording the lockstep driver perceives each frame on a second thread while
/// the cycles before its result is due run (`lockstep.rs`); with one it perceives at the
/// capture cycle. Both must give the same session: every summary value but the timings.
#[test]
fn pipelined_lockstep_gives_the_results_of_the_recording_run() {
    let dir = tempfile::tempdir().unwrap();
    let two_cameras = "extra_cameras=[{position_m=[1.2, -1.6, 1.8], \
                       look_at_m=[-0.4, -0.2, 0.4], phase_ms=16.7, seed=2}]";
    let cases: [&[&str]; 3] = [
        &["human.enter_time_s=0.0"],
        &["human.enter_time_s=0.0", two_cameras],
        // A stall (no frame from some captures) and per-frame distances only.
        &[
            "human.enter_time_s=0.0",
            "faults.inject_stall_start_s=0.8",
            "faults.inject_stall_duration_s=0.3",
            "perception.distance_rate_hz=0",
        ],
    ];
    for (i, sets) in cases.iter().enumerate() {
        let mut extra = vec!["--duration-s", "2.0"];
        for set in *sets {
            extra.extend(["--set", set]);
        }
        let (_, recorded) = lockstep(dir.path(), &format!("rec{i}"), &extra);
        let sum = dir.path().join(format!("pipe{i}.json"));
        let mut args = vec![
            "config/lab.toml",
            "--clock",
            "lockstep",
            "-q",
            "--no-record",
        ];
        args.extend(["--summary-json", sum.to_str().unwrap()]);
        args.extend_from_slice(&extra);
        let out = daemon(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        let pipelined = summary(&sum);
        let timing = ["speed_factor", "perception_time_us", "recording"];
        let keys = recorded.as_object().unwrap().keys();
        for key in keys.filter(|k| !timing.contains(&k.as_str())) {
            assert_eq!(recorded[key], pipelined[key], "case {i}: `{key}`");
        }
        assert!(
            recorded["frames"].as_u64().unwrap() > 40,
            "case {i}: {recorded}"
        );
    }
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
        "max_control_point_speed_m_s",
        "distance_updates",
        "distance_pose_age_us",
    ] {
        assert!(s.get(key).is_some(), "missing key {key}");
    }
    for key in ["p50", "p99", "max"] {
        assert!(s["loop_period_us"].get(key).is_some());
        assert!(s["perception_time_us"].get(key).is_some());
    }
    assert_eq!(s["cycles"], 500);
    assert_eq!(s["frames"], 14); // first capture one frame period in
}

/// The `kind` fault edges (time, raised?) and the commands (time, positions, velocities) of
/// a recording.
type CommandRow = (f64, Vec<f64>, Vec<f64>);
fn faults_and_commands(rec: &Path, kind: &str) -> (Vec<(f64, bool)>, Vec<CommandRow>) {
    use ca_record::{InputMessage, JointTopic, SessionReader, TopicSelection};
    let mut edges = Vec::new();
    let mut commands = Vec::new();
    for m in SessionReader::open(rec, &TopicSelection::default()).unwrap() {
        match m.unwrap() {
            InputMessage::Fault(f) if f.kind == kind => {
                edges.push((f.stamp_ns as f64 * 1e-9, f.active));
            }
            InputMessage::JointState(j) if j.role == JointTopic::Command => {
                commands.push((j.stamp_ns as f64 * 1e-9, j.position_rad, j.velocity_rad_s));
            }
            _ => {}
        }
    }
    (edges, commands)
}

/// NaN frames from 2.0 s to 2.5 s of the touch session (the arm is evading the hand): one
/// NaN fault for the whole stretch, and the arm at rest and holding its position from the
/// jerk-limited stopping bound until the frames are good again, also with
/// `faults.resume_after_ms = 0` (where the command check used to clear the frame fault in
/// the cycle that raised it, so the arm moved on with its repulsion zeroed).
fn nan_frames_hold(resume_ms: &str) {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("nan.mcap");
    let sum = dir.path().join("nan.json");
    let resume = format!("faults.resume_after_ms={resume_ms}");
    let out = daemon(&[
        "config/scenarios/touch.toml",
        "--duration-s",
        "3.0",
        "-q",
        "--set",
        "faults.inject_nan_start_s=2.0",
        "--set",
        "faults.inject_nan_duration_s=0.5",
        "--set",
        &resume,
        "--record",
        rec.to_str().unwrap(),
        "--summary-json",
        sum.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&sum);
    assert_eq!(s["faults"]["nan"], 1, "one fault for one cause: {s}");
    // No collision check: a held arm cannot evade, and the touch scenario's hand pursues it
    // through the 0.5 s blind stretch and the resume delay (with the speed bound of issue 21
    // the arm is near enough at 2.0 s that the hand reaches it at ~2.6 s, while held). What
    // the arm does next to a person while it cannot see is SSM's question (issue 18).
    let (edges, commands) = faults_and_commands(&rec, "nan");
    assert_eq!(edges.len(), 2, "{edges:?}");
    let ((raised, up), (cleared, down)) = (edges[0], edges[1]);
    assert!(up && !down, "{edges:?}");
    // First NaN frame: the first capture at or after 2.0 s, used 10 ms later.
    assert!((2.0..2.05).contains(&raised), "raised at {raised}");
    assert!((2.5..2.56).contains(&cleared), "cleared at {cleared}");
    // Independent stopping bound from the lab limits (see the sensor-stall test).
    let accel = [6.0, 6.0, 7.0, 7.0, 10.0, 10.0, 10.0];
    let jerk = [60.0, 60.0, 70.0, 70.0, 100.0, 100.0, 100.0];
    let at_fault = &commands.iter().find(|(t, _, _)| *t >= raised).unwrap().2;
    let moving = at_fault.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(moving > 1e-3, "the arm was not moving: {at_fault:?}");
    let bound = (0..7)
        .map(|j| at_fault[j].abs() / accel[j] + 3.5 * accel[j] / jerk[j])
        .fold(0.0, f64::max);
    let held: Vec<&CommandRow> = commands
        .iter()
        .filter(|(t, _, _)| *t > raised + bound && *t < cleared)
        .collect();
    assert!(held.len() > 40, "{} held cycles", held.len());
    for (t, q, v) in &held {
        let speed = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(speed < 1e-9, "moving at {t} s: {speed} rad/s");
        assert_eq!(q, &held[0].1, "position changed at {t} s");
    }
}

#[test]
fn nan_frames_raise_a_fault_and_hold() {
    nan_frames_hold("300.0");
}

#[test]
fn nan_frames_hold_with_an_immediate_resume() {
    nan_frames_hold("0.0");
}

/// A ball 0.2–0.4 m in front of the Kinect (nearer than its 0.5 m minimum range: it reads
/// 0) hides the tool and most of the arm but leaves more than the blind-frame share of the
/// image valid. Regression: the hidden windows counted as free space and the arm was free
/// to move; now the points that cannot see raise a blind-window fault and the arm holds.
#[test]
fn a_blocker_nearer_than_the_minimum_range_is_a_blind_window_fault() {
    let dir = tempfile::tempdir().unwrap();
    let blocker =
        "scene.spheres=[{ name = \"blocker\", center_m = [-1.74, 0.0, 1.05], radius_m = 0.1 }]";
    let (rec, s) = lockstep(
        dir.path(),
        "blocker",
        &["--duration-s", "0.5", "--set", blocker],
    );
    assert_eq!(s["faults"]["nan"], 0, "not a blind frame: {s}");
    assert_eq!(s["faults"]["blind_window"], 1, "{s}");
    let (edges, _) = faults_and_commands(&rec, "blind_window");
    // Raised with the first frame's result (capture at 1/30 s, used 10 ms later), never
    // cleared.
    assert_eq!(edges.len(), 1, "{edges:?}");
    assert!(edges[0].1 && edges[0].0 < 0.05, "{edges:?}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: &str, name: &str| {
        let rec = dir.path().join(name);
        let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(workspace())
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "config/scenarios/touch.toml",
                "--duration-s",
                "2.0",
                "-q",
                "--record",
            ])
            .arg(&rec)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", stderr(&out));
        std::fs::read(rec).unwrap()
    };
    let one = run("1", "one.mcap");
    let two = run("2", "two.mcap");
    assert!(
        one == two,
        "recordings differ between 1 and 2 rayon threads"
    );
}

#[test]
fn replay_check_passes_on_a_lockstep_recording_and_catches_a_change() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, _) = lockstep(
        dir.path(),
        "replay",
        &[
            "--duration-s",
            "2.0",
            "--set",
            "human.enter_time_s=-1.2",
            "--set",
            "human.hand.start_s=0.5",
        ],
    );
    let ok = daemon(&["replay", rec.to_str().unwrap(), "--check"]);
    assert!(ok.status.success(), "{}", stderr(&ok));
    assert!(String::from_utf8_lossy(&ok.stdout).contains("match the recording"));
    // A different control gain must be caught, and named.
    let dir2 = tempfile::tempdir().unwrap();
    let cfg = dir2.path().join("changed.toml");
    let mut text = std::fs::read_to_string(workspace().join("config/lab.toml")).unwrap();
    text = text.replace("position_gain_per_s = 2.0", "position_gain_per_s = 2.5");
    std::fs::write(&cfg, text).unwrap();
    let bad = daemon(&[
        "replay",
        rec.to_str().unwrap(),
        "--check",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(1), "{}", stderr(&bad));
    assert!(stderr(&bad).contains("command at t ="), "{}", stderr(&bad));
}

#[test]
fn replay_of_a_truncated_file_uses_the_readable_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let (rec, _) = lockstep(dir.path(), "trunc", &["--duration-s", "2.0"]);
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = daemon(&["replay", cut.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stderr(&out).contains("readable prefix"), "{}", stderr(&out));
    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, b"this is not an mcap file at all").unwrap();
    let out = daemon(&["replay", garbage.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

/// A sensor stall mid-session: the stale-sensor fault is raised, every joint is at rest
/// within the jerk-limited stopping bound, the arm holds, and it moves again after the
/// frames return.
#[test]
fn sensor_stall_stops_within_the_bound_and_resumes() {
    use ca_record::{InputMessage, JointTopic, SessionReader, TopicSelection};
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("stall.mcap");
    let out = daemon(&[
        "config/scenarios/touch.toml",
        "--duration-s",
        "4.0",
        "-q",
        "--set",
        "faults.inject_stall_start_s=2.0",
        "--set",
        "faults.inject_stall_duration_s=0.5",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut raised = None;
    let mut cleared = None;
    let mut commands: Vec<(f64, Vec<f64>)> = Vec::new();
    for m in SessionReader::open(&rec, &TopicSelection::default()).unwrap() {
        match m.unwrap() {
            InputMessage::Fault(f) if f.kind == "stale_sensor" => {
                let t = f.stamp_ns as f64 * 1e-9;
                if f.active {
                    raised.get_or_insert(t);
                } else {
                    cleared.get_or_insert(t);
                }
            }
            InputMessage::JointState(j) if j.role == JointTopic::Command => {
                commands.push((j.stamp_ns as f64 * 1e-9, j.velocity_rad_s.clone()));
            }
            _ => {}
        }
    }
    let raised = raised.expect("no stale-sensor fault");
    let cleared = cleared.expect("the fault never cleared");
    // Last frame before the stall at 2.0 s is captured at 59/30 s; stale after 150 ms.
    assert!((2.0..2.2).contains(&raised), "raised at {raised}");
    assert!(cleared > 2.5 && cleared < 2.6, "cleared at {cleared}");
    // Independent stopping bound from the lab limits, per joint, with the velocity v
    // commanded when the fault rose and the worst acceleration a = A along it: the
    // acceleration first ramps to 0 (A/J, while v grows by A²/2J), then the speed
    // v + A²/2J is braked at most at A with a ramp in and out (its /A plus 2·A/J at most):
    // v/A + A/(2J) + 3·A/J. (v/A + 2·A/J alone covers only a stop begun at a ≤ 0.)
    let accel = [6.0, 6.0, 7.0, 7.0, 10.0, 10.0, 10.0];
    let jerk = [60.0, 60.0, 70.0, 70.0, 100.0, 100.0, 100.0];
    let at_fault = &commands.iter().find(|(t, _)| *t >= raised).unwrap().1;
    let moving = at_fault.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(
        moving > 1e-3,
        "the arm was not moving when the stall hit: {at_fault:?}"
    );
    let bound = (0..7)
        .map(|j| at_fault[j].abs() / accel[j] + 3.5 * accel[j] / jerk[j])
        .fold(0.0, f64::max);
    for (t, v) in &commands {
        if *t > raised + bound && *t < cleared {
            let speed = v.iter().map(|x| x.abs()).fold(0.0, f64::max);
            assert!(
                speed < 1e-9,
                "still moving at {t} s ({speed} rad/s), bound {bound} s"
            );
        }
    }
    let resumed = commands
        .iter()
        .filter(|(t, _)| *t > cleared + 0.31)
        .any(|(_, v)| v.iter().any(|x| x.abs() > 1e-3));
    assert!(resumed, "the arm never moved again after the fault cleared");
}

/// A realtime session of `config/scenarios/empty.toml` for `duration_s` in a child process
/// (output piped), recording to `rec`, with `extra` flags.
fn spawn_realtime_empty(duration_s: &str, rec: &Path, extra: &[&Path]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args([
            "config/scenarios/empty.toml",
            "--clock",
            "realtime",
            "--duration-s",
            duration_s,
            "-q",
            "--record",
        ])
        .arg(rec)
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// Sends `sig` (e.g. `-TERM`) to `child` with kill(1).
fn signal(child: &std::process::Child, sig: &str) {
    let status = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn sigterm_ends_a_realtime_session_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("term.mcap");
    let child = spawn_realtime_empty("60", &rec, &[]);
    std::thread::sleep(std::time::Duration::from_millis(2500));
    signal(&child, "-TERM");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("session summary"));
    let reader =
        ca_record::SessionReader::open(&rec, &ca_record::TopicSelection::default()).unwrap();
    let mut n = 0;
    for m in reader {
        m.expect("a clean recording has no errors");
        n += 1;
    }
    assert!(n > 100, "only {n} messages");
}

/// The whole process stopped (SIGSTOP) for 0.5 s mid-session, as a stalled control thread
/// would be: session time is the monotonic clock, so on waking up the newest depth result
/// is 0.5 s old and the stale-sensor fault trips. Regression: session time was the cycle
/// count, which a stall does not advance, so no staleness was ever seen.
#[test]
fn a_stalled_realtime_process_trips_staleness() {
    let dir = tempfile::tempdir().unwrap();
    let sum = dir.path().join("stop.json");
    let summary_flag = Path::new("--summary-json");
    let child = spawn_realtime_empty("3", &dir.path().join("stop.mcap"), &[summary_flag, &sum]);
    std::thread::sleep(std::time::Duration::from_millis(1200));
    signal(&child, "-STOP");
    std::thread::sleep(std::time::Duration::from_millis(500));
    signal(&child, "-CONT");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&sum);
    assert!(s["faults"]["stale_sensor"].as_u64().unwrap() >= 1, "{s}");
    assert!(s["duration_s"].as_f64().unwrap() <= 3.01, "{s}");
}

/// `ca-daemon replay RECORDING [flags] --summary-json …`, which must succeed; its summary.
fn replay_summary(recording: &str, flags: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let summary_path = dir.path().join("s.json");
    let mut args = vec!["replay", recording];
    args.extend_from_slice(flags);
    args.extend(["--summary-json", summary_path.to_str().unwrap()]);
    let out = daemon(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    summary(&summary_path)
}

/// The committed recorded session replays and reproduces every recorded distance and
/// command (see fixtures/depth_frames/README.md to regenerate it after a deliberate change).
#[test]
fn committed_fixture_session_replays_exactly() {
    let s = replay_summary("fixtures/depth_frames/touch_1s.mcap", &["--check"]);
    assert_eq!(s["frames"], 29); // captures at k/30 s, k = 1..=29
    assert_eq!(s["cycles"], 1000);
}

/// A bag written by a third-party tool (rosbags: 16UC1 depth with padded rows, camera info,
/// joint states, its own epoch) replays: every frame perceived, no spurious stale fault.
#[test]
fn third_party_bag_replays() {
    let s = replay_summary("fixtures/bags/rosbags_depth", &[]);
    assert_eq!(s["frames"], 3, "{s}");
    assert_eq!(s["faults"]["total"], 0, "{s}");
    assert!(s["duration_s"].as_f64().unwrap() < 1.0, "{s}");
    assert!(s["min_control_point_distance_m"].is_number(), "{s}");
}

/// A realtime session reports what each pipeline thread was granted: the configured
/// SCHED_FIFO priority (control above sensor above perception), or normal priority with a
/// note saying why (not permitted here); lockstep reports none.
#[test]
fn realtime_summary_reports_each_threads_scheduling() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("rt.json");
    let out = daemon(&[
        "config/scenarios/empty.toml",
        "--clock",
        "realtime",
        "--duration-s",
        "1",
        "--no-record",
        "-q",
        "--set",
        "session.perception_cpus=[0]",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&json);
    let threads = s["scheduling"]["threads"].as_object().unwrap();
    let pool: Vec<&String> = threads
        .keys()
        .filter(|k| k.starts_with("perception-"))
        .collect();
    assert!(
        !pool.is_empty(),
        "no perception worker reported: {threads:?}"
    );
    let expected = [("control", 80), ("sensor", 70)]
        .into_iter()
        .chain(pool.iter().map(|k| (k.as_str(), 60)));
    for (role, priority) in expected {
        let g = &threads[role];
        let policy = g["policy"].as_str().unwrap();
        let note = g["note"].as_str().unwrap();
        assert!(
            policy == format!("SCHED_FIFO {priority}") || (policy == "normal" && !note.is_empty()),
            "{role}: {g}"
        );
    }
    assert_eq!(threads["perception-0"]["cpus"], serde_json::json!([0]));
    let (_, lock) = lockstep(dir.path(), "ls", &["--duration-s", "0.2"]);
    assert!(lock["scheduling"].is_null());
}

/// With `session.count_allocations`, the realtime lab session reports the allocations its
/// control thread made after its first second, counted by the global allocator: none (the
/// per-cycle path, Ruckig included, allocates nothing). The person walks in, so perception
/// results, repulsion, faults-free evasion and recording all run. Without the key: null.
#[test]
fn the_realtime_control_thread_allocates_nothing_after_its_first_second() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("alloc.json");
    let rec = dir.path().join("alloc.mcap");
    let out = daemon(&[
        "config/lab.toml",
        "--duration-s",
        "4",
        "-q",
        "--set",
        "session.count_allocations=true",
        "--set",
        "human.enter_time_s=0",
        "--set",
        "human.hand.start_s=1.0",
        "--record",
        rec.to_str().unwrap(),
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let s = summary(&json);
    assert!(s["frames"].as_u64().unwrap() > 60, "{s}");
    assert_eq!(s["control_thread_allocations"], 0, "{s}");
    let (_, lock) = lockstep(dir.path(), "noalloc", &["--duration-s", "0.2"]);
    assert!(lock["control_thread_allocations"].is_null());
}
