//! Several cameras (issue 17) through the daemon: an obstacle only the second camera sees is
//! still avoided; `render --camera N` renders that camera; a two-camera recording holds
//! both cameras' channels and replays with `--check`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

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
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    assert!(
        both["ground_truth_min_distance_m"].as_f64().unwrap() > 0.03,
        "{both}"
    );
    assert!(
        both["max_tool_displacement_m"].as_f64().unwrap() > 0.2,
        "{both}"
    );
    assert_eq!(
        both["frames"],
        2 * alone["frames"].as_u64().unwrap(),
        "{both}"
    );
}

/// `render --camera 1` writes camera 1's frame and its pose; a camera the config lacks is
/// an error, not a panic.
#[test]
fn render_takes_the_camera_index() {
    let dir = tempfile::tempdir().unwrap();
    let run = |camera: &str| {
        Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(workspace())
            .args([
                "render",
                "config/scenarios/touch-two-cameras.toml",
                "--camera",
                camera,
            ])
            .arg("--out")
            .arg(dir.path().join(format!("cam{camera}.png")))
            .arg("--info-json")
            .arg(dir.path().join(format!("cam{camera}.json")))
            .output()
            .unwrap()
    };
    for camera in ["0", "1"] {
        let out = run(camera);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let info = |c: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.path().join(format!("cam{c}.json"))).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    // Camera 1 stands at (1.2, −1.6, 1.8) m (the scenario file); camera 0 at the lab's place.
    let t1: Vec<f64> = (0..3)
        .map(|r| info("1")["world_from_camera"][r][3].as_f64().unwrap())
        .collect();
    assert!((t1[0] - 1.2).abs() < 1e-9 && (t1[1] + 1.6).abs() < 1e-9 && (t1[2] - 1.8).abs() < 1e-9);
    assert!((info("0")["world_from_camera"][0][3].as_f64().unwrap() + 2.0).abs() < 1e-9);
    let bad = run("2");
    assert_eq!(
        bad.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--camera 2"));
}

#[test]
fn touch_with_two_cameras_sees_past_the_person() {
    let s = summary("config/scenarios/touch-two-cameras.toml", &[]);
    assert_eq!(s["collisions"], 0, "{s}");
    assert!(
        s["ground_truth_min_distance_m"].as_f64().unwrap() > 0.03,
        "{s}"
    );
    assert_eq!(s["frames"], 658, "{s}"); // 329 per camera
    assert_eq!(s["faults"]["total"], 0, "{s}");
    // The clearing rule's amendment: the point hidden from camera 0, whose centre camera 1
    // sees as arm, no longer reads −r. Bound: half the smallest control-point radius
    // (0.08 m); measured −0.013 m, −0.089 m without the amendment (one camera: −0.090 m).
    let perceived = s["min_control_point_distance_m"].as_f64().unwrap();
    assert!(perceived > -0.04, "perceived minimum {perceived}");
    // SPEC §9: back within 1 cm of its pose after the hand withdraws, as with one camera.
    // Measured 0.0032 m; 0.0164 m while camera 1's noise leaked past the filters
    // (`perception.noise_margin_sigmas=0`).
    let error = s["final_tool_position_error_m"].as_f64().unwrap();
    assert!(error < 0.01, "final tool error {error}: {s}");
    per_cycle_ran(&s);
}

/// Per-cycle distances (issues 19 + 17, on by default) ran with both cameras: every cycle
/// after the first frames evaluated its turn of points at its own pose
/// (`perception.multi_camera_distance_rate_hz` = 100 Hz: each point every 10 ms), so the
/// oldest point's pose is at most 10 cycles behind, plus the 10 ms latency of a frame's
/// own result just after it arrives (per frame only it is 10–26 ms).
fn per_cycle_ran(s: &Value) {
    let cycles = s["cycles"].as_u64().unwrap();
    let updates = s["distance_updates"].as_u64().unwrap();
    assert!(updates + 100 >= cycles, "{updates} of {cycles} cycles: {s}");
    let age = |q: &str| s["distance_pose_age_us"][q].as_f64().unwrap();
    assert!(age("p50") <= 10_001.0 && age("p99") <= 20_001.0, "{s}");
}

/// The hand reaches on keyframes to where the tool was at 1 s and holds there (it does not
/// pursue the tool): no collision with one camera or two; the second camera lowers the
/// tool's displacement and lifts the perceived minimum. Measured: displacement 0.692 m
/// (one) vs 0.625 m (two; 0.597 m before the filters followed camera 1's noise), 0.90×,
/// not the half — the hand stays where the tool was, so the arm must evade it
/// whatever it perceives (four cameras: 0.647 m); perceived minimum +0.006 m vs +0.040 m.
#[test]
fn touch_reach_with_two_cameras_evades_less() {
    let one = summary("config/scenarios/touch-reach.toml", &[]);
    let two = summary("config/scenarios/touch-reach-two-cameras.toml", &[]);
    for s in [&one, &two] {
        assert_eq!(s["collisions"], 0, "{s}");
        assert!(
            s["ground_truth_min_distance_m"].as_f64().unwrap() > 0.03,
            "{s}"
        );
        assert_eq!(s["faults"]["total"], 0, "{s}");
    }
    let value = |s: &Value, key: &str| s[key].as_f64().unwrap();
    let (d1, d2) = (
        value(&one, "max_tool_displacement_m"),
        value(&two, "max_tool_displacement_m"),
    );
    assert!(d2 < d1, "tool displacement: two cameras {d2} m, one {d1} m");
    let (p1, p2) = (
        value(&one, "min_control_point_distance_m"),
        value(&two, "min_control_point_distance_m"),
    );
    assert!(p2 > p1, "perceived minimum: two cameras {p2} m, one {p1} m");
}

#[test]
fn walk_in_with_two_cameras_no_collision() {
    let s = summary("config/scenarios/walk-in-two-cameras.toml", &[]);
    assert_eq!(s["collisions"], 0, "{s}");
    per_cycle_ran(&s);
}

/// `distance` with two `--depth` frames and the several-camera query of issue 17, on frames
/// `render` makes of the touch-two-cameras scene (no noise): with camera 1's frame blank
/// (all invalid: it clears nothing) the result is the one-frame `distance` of camera 0,
/// turned into the world frame; with camera 1's real frame its pixels and clearings change
/// the contributions, and the distance never drops (these frames are not self-filtered: camera
/// 1 sees the arm's surface in front of a point's own centre, and with no pixel removed the
/// amendment for assumed points inside the arm cannot fire; see
/// `distance_self_filters_the_frames_with_robot_q`).
#[test]
fn distance_takes_several_frames() {
    let dir = tempfile::tempdir().unwrap();
    let daemon = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ca-daemon"));
        c.current_dir(workspace());
        c
    };
    let mut infos = Vec::new();
    for cam in ["0", "1"] {
        let out = daemon()
            .args([
                "render",
                "config/scenarios/touch-two-cameras.toml",
                "--no-noise",
            ])
            .args(["--time-s", "3", "--camera", cam, "--out"])
            .arg(dir.path().join(format!("c{cam}.png")))
            .arg("--info-json")
            .arg(dir.path().join(format!("c{cam}.json")))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(dir.path().join(format!("c{cam}.json"))).unwrap();
        infos.push(serde_json::from_str::<serde_json::Value>(&text).unwrap());
    }
    // A blank camera-1 frame: 16-bit PNG of zeros.
    let blank = ca_depth::DepthFrame::new(640, 480);
    blank.save_png_mm(&dir.path().join("blank.png")).unwrap();
    // Control points around the lab start pose's tool, (−0.60, 0, 0.40) m.
    let centres = [[-0.6, 0.0, 0.4], [-0.45, 0.05, 0.5], [-0.3, 0.1, 0.55]];
    let cameras: Vec<serde_json::Value> = infos
        .iter()
        .map(|i| {
            serde_json::json!({"fx": i["fx"], "fy": i["fy"], "cx": i["cx"], "cy": i["cy"],
                "width": i["width"], "height": i["height"],
                "world_from_camera": i["world_from_camera"]})
        })
        .collect();
    let multi = serde_json::json!({
        "cameras": cameras, "rho_m": 0.4, "alpha": 6.0, "v_max_m_s": 1.0,
        "free_space_margin_m": 0.05,
        "points": centres.iter().map(|c| serde_json::json!({"center_in_world_m": c, "radius_m": 0.08})).collect::<Vec<_>>(),
    });
    std::fs::write(dir.path().join("multi.json"), multi.to_string()).unwrap();
    // The one-frame query of camera 0: the same points in its frame.
    let m = &infos[0]["world_from_camera"];
    let at = |r: usize, c: usize| m[r][c].as_f64().unwrap();
    let in_camera = |p: &[f64; 3]| -> Vec<f64> {
        let d = [p[0] - at(0, 3), p[1] - at(1, 3), p[2] - at(2, 3)];
        (0..3)
            .map(|c| (0..3).map(|r| at(r, c) * d[r]).sum())
            .collect()
    };
    let single = serde_json::json!({
        "camera": {"fx": infos[0]["fx"], "fy": infos[0]["fy"], "cx": infos[0]["cx"],
                   "cy": infos[0]["cy"], "width": 640, "height": 480},
        "rho_m": 0.4, "alpha": 6.0, "v_max_m_s": 1.0,
        "points": centres.iter().enumerate().map(|(i, c)| serde_json::json!({"name": format!("p{i}"), "center_in_camera_m": in_camera(c), "radius_m": 0.08})).collect::<Vec<_>>(),
    });
    std::fs::write(dir.path().join("single.json"), single.to_string()).unwrap();
    let run = |depths: &[&str], query: &str| -> serde_json::Value {
        let mut c = daemon();
        c.arg("distance");
        for d in depths {
            c.arg("--depth").arg(dir.path().join(d));
        }
        let out = c
            .arg("--query")
            .arg(dir.path().join(query))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let one = run(&["c0.png"], "single.json");
    let blanked = run(&["c0.png", "blank.png"], "multi.json");
    let both = run(&["c0.png", "c1.png"], "multi.json");
    let mut farther = 0; // points whose contributions camera 1 changes
    for i in 0..centres.len() {
        let (a, b, c) = (&one["points"][i], &blanked["points"][i], &both["points"][i]);
        let d1 = a["min_distance_m"].as_f64().unwrap();
        assert!(
            (b["min_distance_m"].as_f64().unwrap() - d1).abs() < 1e-6,
            "{a} vs {b}"
        );
        assert_eq!(a["pixels_in_range"], b["pixels_in_range"]);
        let d2 = c["min_distance_m"].as_f64().unwrap();
        assert!(
            d2 >= d1 - 1e-6,
            "point {i}: two cameras {d2} < one camera {d1}"
        );
        if c["pixels_in_range"] != b["pixels_in_range"] {
            farther += 1;
        }
    }
    assert!(farther >= 1, "camera 1 changed nothing: {blanked} {both}");
    // Frames and cameras must pair up.
    let out = daemon()
        .args(["distance", "--depth"])
        .arg(dir.path().join("c0.png"))
        .arg("--depth")
        .arg(dir.path().join("c1.png"))
        .arg("--query")
        .arg(dir.path().join("single.json"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// A two-camera lockstep recording: camera 1 on its own channels, read by a third-party
/// reader (`mcap` + `mcap-ros2-support`) with camera 1's size, frame id and clock (30 Hz,
/// phase 16.7 ms: the first capture at the first 1 kHz cycle at or after 50.03 ms, then
/// every 33.33 ms, rounded up to a cycle), camera 0 keeping today's topics; and
/// `replay --check` recomputes every frame of both cameras and every command. Two runs
/// record the same bytes.
#[test]
fn a_two_camera_recording_holds_both_cameras_and_replays_with_check() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("two.mcap");
    record_two_cameras(&rec);
    // Deterministic like one camera's: a second run records the same bytes.
    let again = dir.path().join("again.mcap");
    record_two_cameras(&again);
    assert!(std::fs::read(&rec).unwrap() == std::fs::read(&again).unwrap());
    let topics = camera_topics(&rec);
    let depth1 = topics["/camera_1/depth/image_raw"].as_array().unwrap();
    let (period, first) = (33_333_333u64, 33_333_333 + 16_700_000);
    // Cycles at 0, 1, …, 299 ms in a 0.3 s session.
    let want: Vec<u64> = (0..)
        .map(|i| (first + i * period).div_ceil(1_000_000) * 1_000_000)
        .take_while(|&t| t < 300_000_000)
        .collect();
    assert_eq!(want.len(), 8);
    let got: Vec<u64> = depth1
        .iter()
        .map(|m| m["stamp"].as_u64().unwrap())
        .collect();
    assert_eq!(got, want, "camera 1's capture times");
    for m in depth1 {
        assert_eq!(m["log_time"], m["stamp"]);
        assert_eq!(
            (m["width"].as_u64(), m["height"].as_u64()),
            (Some(640), Some(480))
        );
        assert_eq!(m["encoding"], "16UC1");
        assert_eq!(m["bytes"].as_u64(), Some(640 * 480 * 2));
        assert_eq!(m["frame_id"], "camera_depth_optical_frame_1");
    }
    let mask1 = topics["/camera_1/self_filter/mask"].as_array().unwrap();
    let mask_stamps: Vec<u64> = mask1.iter().map(|m| m["stamp"].as_u64().unwrap()).collect();
    assert_eq!(mask_stamps, want, "camera 1's masks");
    // Camera info: once at the start, then with every frame.
    let infos = topics["/camera_1/depth/camera_info"].as_array().unwrap();
    assert_eq!(infos.len(), 1 + want.len());
    assert_eq!(infos[0]["stamp"].as_u64(), Some(0));
    let depth0 = topics["/camera/depth/image_raw"].as_array().unwrap();
    assert_eq!(
        depth0[0]["stamp"].as_u64(),
        Some(34_000_000),
        "camera 0's clock"
    );
    assert_eq!(depth0[0]["frame_id"], "camera_depth_optical_frame");
    let children: Vec<&Value> = topics["/tf_static"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| m["children"].as_array().unwrap())
        .collect();
    assert_eq!(
        children,
        ["camera_depth_optical_frame", "camera_depth_optical_frame_1"]
    );

    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .arg("replay")
        .arg(&rec)
        .arg("--check")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A config with camera 0 only cannot replay camera 1's frames: a clear error, exit 2.
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .arg("replay")
        .arg(&rec)
        .args(["--config", "config/scenarios/touch.toml"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("frames of camera 1"), "{stderr}");
    let frames = depth0.len() + depth1.len();
    assert!(
        stdout.contains(&format!(
            "replay --check: {frames} frames and 300 commands match"
        )),
        "{stdout}"
    );
}

/// Records 0.3 s of the two-camera touch scenario (lockstep) to `rec`.
fn record_two_cameras(rec: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args([
            "config/scenarios/touch-two-cameras.toml",
            "-q",
            "--duration-s",
            "0.3",
        ])
        .arg("--record")
        .arg(rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// What `tests/python/camera_topics.py` (the Python `mcap` reader) decodes of `rec`'s
/// camera topics.
fn camera_topics(rec: &Path) -> Value {
    let out = Command::new(ca_testkit::python())
        .arg(workspace().join("tests/python/camera_topics.py"))
        .arg(rec)
        .args([
            "/camera/depth/image_raw",
            "/camera_1/depth/image_raw",
            "/camera_1/depth/camera_info",
            "/camera_1/self_filter/mask",
            "/tf_static",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The realtime driver takes several sources too: in 2 s at 30 Hz one camera delivers at
/// most 60 frames, two deliver about 118 (more than 70 asserted, so a loaded machine that
/// drops a few frames still passes, while camera 1 missing fails).
#[test]
fn realtime_runs_two_cameras() {
    let s = summary(
        "config/scenarios/touch-two-cameras.toml",
        &[
            "session.clock=\"realtime\"",
            "session.duration_s=2",
            "session.realtime_priority=0",
            "session.sensor_priority=0",
            "session.perception_priority=0",
            "session.lock_memory=false",
        ],
    );
    assert!(s["frames"].as_u64().unwrap() > 70, "{s}");
    assert_eq!(s["collisions"], 0, "{s}");
}

/// Renders both cameras of the touch-two-cameras scene at 1 s (the arm at its start pose,
/// the hand at rest) into `dir` (c0.png, c1.png), with or without the Kinect noise; the
/// query's camera entries from their info JSON (with its `depth_noise` if `noise_model`).
fn render_touch_cameras(dir: &Path, noise: bool, noise_model: bool) -> Vec<Value> {
    let mut cameras = Vec::new();
    for cam in ["0", "1"] {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ca-daemon"));
        c.current_dir(workspace())
            .args(["render", "config/scenarios/touch-two-cameras.toml"])
            .args(["--time-s", "1", "--camera", cam, "--out"])
            .arg(dir.join(format!("c{cam}.png")))
            .arg("--info-json")
            .arg(dir.join(format!("c{cam}.json")));
        if !noise {
            c.arg("--no-noise");
        }
        let out = c.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = std::fs::read_to_string(dir.join(format!("c{cam}.json"))).unwrap();
        let i: Value = serde_json::from_str(&text).unwrap();
        let mut camera = serde_json::json!({"fx": i["fx"], "fy": i["fy"], "cx": i["cx"],
            "cy": i["cy"], "width": i["width"], "height": i["height"],
            "world_from_camera": i["world_from_camera"]});
        if noise_model {
            assert!(i["depth_noise"].is_object(), "{i}");
            camera["depth_noise"] = i["depth_noise"].clone();
        }
        cameras.push(camera);
    }
    cameras
}

/// `distance` on dir's c0.png and c1.png for the tool point (−0.599, 0, 0.403) m, r = 0.08 m
/// (unless `extra` has its own `points`), with `extra`'s keys added to the query.
fn distance_touch_query(dir: &Path, cameras: &[Value], extra: Value) -> std::process::Output {
    let mut query = serde_json::json!({
        "cameras": cameras, "rho_m": 0.4, "alpha": 6.0, "v_max_m_s": 1.0,
        "free_space_margin_m": 0.05,
        "points": [{"name": "tool", "center_in_world_m": [-0.5991, 0.0, 0.4026], "radius_m": 0.08}],
    });
    query
        .as_object_mut()
        .unwrap()
        .extend(extra.as_object().unwrap().clone());
    std::fs::write(dir.join("q.json"), query.to_string()).unwrap();
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        .args(["distance", "--depth"])
        .arg(dir.join("c0.png"))
        .arg("--depth")
        .arg(dir.join("c1.png"))
        .arg("--query")
        .arg(dir.join("q.json"))
        .output()
        .unwrap()
}

/// The tool's `min_distance_m` of a successful `distance_touch_query` run.
fn tool_distance(out: &std::process::Output) -> f64 {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["points"][0]["min_distance_m"].as_f64().unwrap()
}

/// The arm's start pose in the touch scenes.
const TOUCH_START_Q: [f64; 7] = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];

/// `distance` with `robot_q_rad` self-filters every frame with the arm at that pose before the
/// kernel, as a session does. Frames `render` makes of the touch-two-cameras scene at 1 s (no
/// noise): the tool point reads its own image without the filter (≈ −r) and with it the
/// distance to the person's torso (axis at (−0.7, −0.45) m, radius 0.15 m: hand-computed
/// √(0.101² + 0.45²) − 0.15 − 0.08 = 0.231 m; the hand at rest and the upper arm are farther,
/// 0.40 m and 0.42 m). A `robot_q_rad` of the wrong length is a clear error.
#[test]
fn distance_self_filters_the_frames_with_robot_q() {
    let dir = tempfile::tempdir().unwrap();
    let cameras = render_touch_cameras(dir.path(), false, false);
    let distance = |extra: Value| tool_distance(&distance_touch_query(dir.path(), &cameras, extra));
    let raw = distance(serde_json::json!({}));
    assert!((raw + 0.08).abs() < 0.01, "unfiltered: {raw}");
    let filtered =
        distance(serde_json::json!({"robot_q_rad": TOUCH_START_Q, "self_filter_margin_m": 0.04}));
    assert!((filtered - 0.231).abs() < 0.02, "self-filtered: {filtered}");
    let bad = distance_touch_query(
        dir.path(),
        &cameras,
        serde_json::json!({"robot_q_rad": [0.0, 0.6]}),
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("query"));
}

/// With the Kinect noise on, the far camera (2.5–2.8 m from the arm) reads its own arm up to
/// Δz/2 + kσ_z in front of it, past the 0.04 m margin. With render's noise models in the
/// query the self-filter widens as a session's does: the point at the arm's shoulder
/// (link 2, r = 0.08 m) sees fewer pixels in range than without them (those arm pixels are
/// removed), while a point by the person, whose pixels are no robot, sees the same number.
/// An invalid model is a clear error.
#[test]
fn distance_widens_the_self_filter_to_the_cameras_noise() {
    let dir = tempfile::tempdir().unwrap();
    let points = serde_json::json!({
        "robot_q_rad": TOUCH_START_Q,
        "points": [
            {"name": "shoulder", "center_in_world_m": [0.0, 0.0, 0.31], "radius_m": 0.08},
            {"name": "person", "center_in_world_m": [-0.7, -0.2, 0.9], "radius_m": 0.05},
        ],
    });
    let in_range = |cameras: &[Value]| -> Vec<u64> {
        let out = distance_touch_query(dir.path(), cameras, points.clone());
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        let points = v["points"].as_array().unwrap();
        points
            .iter()
            .map(|p| p["pixels_in_range"].as_u64().unwrap())
            .collect()
    };
    let narrow = in_range(&render_touch_cameras(dir.path(), true, false));
    let cameras = render_touch_cameras(dir.path(), true, true);
    let widened = in_range(&cameras);
    assert!(
        widened[0] < narrow[0],
        "shoulder: {widened:?} vs {narrow:?}"
    );
    assert!(
        widened[1] > 0 && widened[1] == narrow[1],
        "person: {widened:?} vs {narrow:?}"
    );
    let mut bad = cameras.clone();
    bad[1]["depth_noise"]["disparity_scale_m"] = serde_json::json!(-1.0);
    let out = distance_touch_query(dir.path(), &bad, points.clone());
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("depth_noise"));
}
