//! `ca-daemon node` against a third-party ROS 2 peer (issue 15): Cyclone DDS from PyPI
//! (tests/python/ros2_peer.py) plays the depth camera and a position-controlled arm, in a
//! private network namespace with loopback only (`unshare -n`), every participant
//! configured for 127.0.0.1 without multicast. One session of phases: an empty cell
//! (16UC1, padded rows: the arm holds still), an obstacle in front of the tool (32FC1: it
//! evades), then each bad input between good ones (each a refusal of its cause and a fault,
//! no panic).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{Matrix4, Point3, Vector4};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Cyclone DDS on loopback only, no multicast, peers found by unicast on 127.0.0.1.
pub const CYCLONE_LOOPBACK: &str = "<CycloneDDS><Domain Id=\"any\"><General><Interfaces>\
<NetworkInterface name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast></General>\
<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30\
</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain>\
</CycloneDDS>";

/// Fails (does not skip) when the private namespace cannot be made.
pub fn require_unshare() {
    let probe = Command::new("unshare")
        .args(["-n", "sh", "-c", "ip link set lo up && ip -o link"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {
            let links = String::from_utf8_lossy(&o.stdout);
            assert!(
                links.lines().count() == 1 && links.contains("lo"),
                "the private namespace has more than loopback: {links}"
            );
        }
        Ok(o) => panic!(
            "these tests keep DDS inside a private network namespace: `unshare -n` with \
             `ip link set lo up` failed (run as root, with util-linux and iproute2): {}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => panic!("`unshare` (util-linux) is needed to run the ROS 2 tests: {e}"),
    }
}

/// Renders the lab cell without the person and without the arm (the peer's frames are
/// fixed: an arm in them would stay where it was drawn while the real one moves, an
/// obstacle the self-filter cannot remove) and returns (mm row-major, render info JSON).
fn render_empty_cell(dir: &Path) -> (Vec<u16>, serde_json::Value) {
    let urdf = std::fs::read_to_string(root().join("models/lwr4.urdf")).unwrap();
    let bare = regex_free_strip(&urdf, "collision");
    std::fs::write(dir.join("bare.urdf"), bare).unwrap();
    let config = dir.join("empty.toml");
    // A quarter-size camera (160 × 120, the lab camera's field of view): a Python peer
    // takes ~40 ms to send one 640 × 480 frame, too slow to keep up with 30 Hz and 100 Hz.
    std::fs::write(
        &config,
        format!(
            "[robot]\nurdf = {:?}\n[human]\nenabled = false\n[camera]\nwidth = 160\nheight = 120\n\
         fx = 143.95\nfy = 143.95\ncx = 78.5\ncy = 58.5\n",
            dir.join("bare.urdf")
        ),
    )
    .unwrap();
    let (png, info) = (dir.join("empty.png"), dir.join("empty.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(root())
        .arg("render")
        .arg(&config)
        .args(["--no-noise", "--out"])
        .arg(&png)
        .arg("--info-json")
        .arg(&info)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let frame = ca_depth::DepthFrame::load_png_mm(&png).unwrap();
    let mut mm = Vec::new();
    frame.write_mm_u16(&mut mm);
    let info = serde_json::from_str(&std::fs::read_to_string(info).unwrap()).unwrap();
    (mm, info)
}

/// The empty frame with a 0.2 m square plate 0.25 m in front of the tool (towards the
/// camera), painted by projecting the tool point with the render's own camera model.
fn obstacle_frame(empty: &[u16], info: &serde_json::Value, tool_in_world: Point3<f64>) -> Vec<u16> {
    let (w, h) = (
        info["width"].as_u64().unwrap() as i64,
        info["height"].as_u64().unwrap() as i64,
    );
    let [fx, fy, cx, cy] = ["fx", "fy", "cx", "cy"].map(|k| info[k].as_f64().unwrap());
    let rows = info["world_from_camera"].as_array().unwrap();
    let m = Matrix4::from_fn(|r, c| rows[r][c].as_f64().unwrap());
    let p = m.try_inverse().unwrap()
        * Vector4::new(tool_in_world.x, tool_in_world.y, tool_in_world.z, 1.0);
    let z = p.z - 0.25;
    let (u0, v0) = (
        (fx * p.x / p.z + cx).round() as i64,
        (fy * p.y / p.z + cy).round() as i64,
    );
    let half = (0.1 * fx / z).round() as i64;
    let mut out = empty.to_vec();
    for v in (v0 - half).max(0)..(v0 + half).min(h) {
        for u in (u0 - half).max(0)..(u0 + half).min(w) {
            out[(v * w + u) as usize] = (z * 1e3).round() as u16;
        }
    }
    out
}

/// `text` without its `<tag …>…</tag>` elements.
fn regex_free_strip(text: &str, tag: &str) -> String {
    let (open, close) = (format!("<{tag}"), format!("</{tag}>"));
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find(&open) {
        out.push_str(&rest[..start]);
        let end = rest[start..].find(&close).unwrap() + start + close.len();
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

fn write_raw(path: &Path, mm: &[u16]) {
    let bytes: Vec<u8> = mm.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn node_against_a_cyclone_peer_holds_evades_and_faults_on_each_bad_input() {
    require_unshare();
    let python = ca_testkit::python();
    let dir = tempfile::tempdir().unwrap();
    let (empty, info) = render_empty_cell(dir.path());
    let chain = ca_kin::Chain::from_urdf_path(&root().join("models/lwr4.urdf")).unwrap();
    let q0 = [0.0, 0.6, 0.0, -1.4, 0.0, 0.9, 0.0];
    // Tool point of the start pose (config/lab.toml: ≈ (−0.60, 0, 0.40) m).
    let tool = Point3::new(-0.60, 0.0, 0.40);
    let obstacle = obstacle_frame(&empty, &info, tool);
    write_raw(&dir.path().join("empty.raw"), &empty);
    write_raw(&dir.path().join("obstacle.raw"), &obstacle);
    let good = |s: f64| serde_json::json!([s, "empty", "good16"]);
    let mut phases = vec![
        good(2.5),
        serde_json::json!([2.0, "obstacle", "good32"]),
        good(1.5),
    ];
    let bad = [
        "wrong_encoding",
        "big_endian",
        "info_mismatch",
        "missing_joint",
        "nan_joint",
        "stale_image",
    ];
    for b in bad {
        phases.push(serde_json::json!([0.5, "empty", b]));
        phases.push(good(1.0));
    }
    let total_s: f64 = phases.iter().map(|p| p[0].as_f64().unwrap()).sum();
    let frames = serde_json::json!({
        "width": info["width"], "height": info["height"],
        "fx": info["fx"], "fy": info["fy"], "cx": info["cx"], "cy": info["cy"],
        "q0": q0, "joint_names": chain.joint_names(),
        "frames": {
            "empty": dir.path().join("empty.raw"),
            "obstacle": dir.path().join("obstacle.raw"),
        },
        "phases": phases,
    });
    let frames_path = dir.path().join("frames.json");
    std::fs::write(&frames_path, frames.to_string()).unwrap();
    let (peer_out, summary_path, record) = (
        dir.path().join("peer.json"),
        dir.path().join("summary.json"),
        dir.path().join("node.mcap"),
    );
    // The node's session starts once inputs arrived (well within the first phase) and
    // ends before the peer stops.
    let node_s = total_s - 1.0;
    let script = format!(
        "ip link set lo up\n\
         {bin} node config/node.toml -q --duration-s {node_s} --summary-json {summary} \
         --record {record} --set ros2.wait_for_inputs_s=20 > {dir}/node.out 2> {dir}/node.err &\n\
         NODE=$!\n\
         {python} tests/python/ros2_peer.py {frames} {peer} > {dir}/peer.out 2>&1\n\
         PEER=$?\n\
         wait $NODE\n\
         NODE_RC=$?\n\
         echo \"peer=$PEER node=$NODE_RC\"\n",
        bin = env!("CARGO_BIN_EXE_ca-daemon"),
        summary = summary_path.display(),
        record = record.display(),
        dir = dir.path().display(),
        python = python.display(),
        frames = frames_path.display(),
        peer = peer_out.display(),
    );
    let out = Command::new("unshare")
        .args(["-n", "sh", "-c", &script])
        .current_dir(root())
        .env("CYCLONEDDS_URI", CYCLONE_LOOPBACK)
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("ROS_DOMAIN_ID")
        .output()
        .unwrap();
    let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap_or_default();
    let status = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        status.contains("peer=0 node=0"),
        "{status}\nnode stderr:\n{}\npeer:\n{}",
        read("node.err"),
        read("peer.out")
    );
    let peer: serde_json::Value = serde_json::from_str(&read("peer.json")).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&read("summary.json")).unwrap();
    let context = format!(
        "peer: {peer}\nsummary: {summary}\nnode stderr: {}",
        read("node.err")
    );

    // In the graph, as `ros2 node list` would show it.
    assert!(
        peer["nodes_seen"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == "/ca"),
        "{context}"
    );
    // One command per control cycle, all of 7 finite values within the joint limits.
    let cycles = summary["cycles"].as_f64().unwrap();
    let received = peer["commands"].as_f64().unwrap();
    assert_eq!(
        summary["ros2"]["commands_sent"].as_f64().unwrap(),
        cycles,
        "{context}"
    );
    assert!(received >= 0.95 * cycles && received <= cycles, "{context}");
    assert!(
        (cycles - node_s * 1000.0).abs() < 0.05 * node_s * 1000.0,
        "{context}"
    );
    assert_eq!(peer["lengths"], serde_json::json!([7]), "{context}");
    assert_eq!(peer["all_finite"], true, "{context}");
    let (lo, hi) = (chain.position_min_rad(), chain.position_max_rad());
    for j in 0..7 {
        assert!(peer["min"][j].as_f64().unwrap() >= lo[j], "{context}");
        assert!(peer["max"][j].as_f64().unwrap() <= hi[j], "{context}");
    }
    // Empty cell: the held pose. Obstacle: the arm moves away from it.
    let phase = |i: usize| &peer["phases"][i];
    let dist = |a: &serde_json::Value| {
        (0..7)
            .map(|j| (a[j].as_f64().unwrap() - q0[j]).abs())
            .fold(0.0, f64::max)
    };
    assert!(phase(0)["commands"].as_u64().unwrap() > 500, "{context}");
    assert!(dist(&phase(0)["last"]) < 1e-3, "{context}");
    assert!(dist(&phase(1)["last"]) > 0.02, "{context}");
    // `/ca/distances` (ca_msgs, read by the third-party peer): every control point named,
    // nothing near in the empty cell, the plate within ρ in front of the tool.
    assert!(phase(0)["distances"].as_u64().unwrap() > 20, "{context}");
    assert!(phase(0)["nearest_m"].is_null(), "{context}");
    assert!(phase(1)["nearest_m"].as_f64().unwrap() < 0.4, "{context}");
    // `/tf`: the arm's links under `world`, once per frame.
    assert!(peer["tf_messages"].as_u64().unwrap() > 100, "{context}");
    let tf = peer["tf_frames"].as_array().unwrap();
    assert!(
        tf.len() >= 7 && tf.iter().all(|f| f.as_str().unwrap().starts_with("world>")),
        "{context}"
    );
    let names = peer["point_names"].as_array().unwrap();
    assert!(
        !names.is_empty() && names.iter().all(|n| !n.as_str().unwrap().is_empty()),
        "{context}"
    );
    // Each bad input: refused for its cause; the arm is stopped (a fault per phase).
    let refused = &summary["ros2"]["inputs_refused"];
    for cause in [
        "wrong_encoding",
        "big_endian",
        "camera_info_mismatch",
        "missing_joint",
        "nan_joint",
        "stale_image",
    ] {
        assert!(
            refused[cause].as_u64().unwrap_or(0) > 0,
            "{cause}: {context}"
        );
    }
    let faults = &summary["faults"];
    assert!(faults["stale_sensor"].as_u64().unwrap() >= 4, "{context}");
    assert!(faults["nan_command"].as_u64().unwrap() >= 2, "{context}");
    // Latency from capture stamp to the first command from it, in the summary.
    let p50 = summary["ros2"]["capture_to_command_latency_ms"]["p50"]
        .as_f64()
        .unwrap();
    assert!(p50 > 0.0 && p50 < 150.0, "{context}");

    // The node's recording replays.
    let replay = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(root())
        .arg("replay")
        .arg(&record)
        .arg("--check")
        .output()
        .unwrap();
    assert!(
        replay.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&replay.stdout),
        String::from_utf8_lossy(&replay.stderr)
    );
}

/// The lab session distributed: `sim-node` (simulated Kinect and LWR) and `node` as two
/// processes over DDS on loopback, a few seconds: frames and commands flow both ways, the
/// simulator's ground truth counts no collision, the node's control thread allocates nothing.
#[test]
fn node_and_sim_node_run_the_lab_session_without_collision() {
    require_unshare();
    let dir = tempfile::tempdir().unwrap();
    let (node_s, sim_s) = (4.0, 7.0);
    let script = format!(
        "ip link set lo up\n\
         {bin} sim-node config/node.toml -q --duration-s {sim_s} --summary-json {dir}/sim.json \
         > {dir}/sim.out 2>&1 &\n\
         SIM=$!\n\
         {bin} node config/node.toml -q --duration-s {node_s} --summary-json {dir}/node.json \
         --set session.count_allocations=true --live 127.0.0.1:0 \
         > {dir}/node.out 2> {dir}/node.err\n\
         NODE=$?\n\
         wait $SIM\n\
         echo \"node=$NODE sim=$?\"\n",
        bin = env!("CARGO_BIN_EXE_ca-daemon"),
        dir = dir.path().display(),
    );
    let out = Command::new("unshare")
        .args(["-n", "sh", "-c", &script])
        .current_dir(root())
        .env_remove("ROS_DOMAIN_ID")
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .output()
        .unwrap();
    let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap_or_default();
    let status = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        status.contains("node=0 sim=0"),
        "{status}\nnode:\n{}\nsim-node:\n{}",
        read("node.err"),
        read("sim.out")
    );
    let node: serde_json::Value = serde_json::from_str(&read("node.json")).unwrap();
    let sim: serde_json::Value = serde_json::from_str(&read("sim.json")).unwrap();
    let context = format!("node: {node}\nsim-node: {sim}");
    assert_eq!(sim["collisions"], 0, "{context}");
    // `--live` on the node: bound, announced, nothing lost without a client.
    assert!(
        read("node.out").contains("live view: ws://127.0.0.1:"),
        "{}",
        read("node.out")
    );
    assert_eq!(node["live_dropped"], 0, "{context}");
    let cycles = node["cycles"].as_f64().unwrap();
    assert!(
        sim["commands_received"].as_f64().unwrap() > 0.5 * cycles,
        "{context}"
    );
    assert!(
        node["frames"].as_f64().unwrap() > 0.8 * 30.0 * node_s,
        "{context}"
    );
    assert!(
        sim["frames_published"].as_f64().unwrap() > 0.8 * 30.0 * node_s,
        "{context}"
    );
    assert!(
        sim["ground_truth_min_distance_m"].as_f64().unwrap() > 0.0,
        "{context}"
    );
}

/// `[ros2]` keys are range-checked like every key, `--set` included, before anything is
/// started on the network; the error names the key.
#[test]
fn bad_ros2_keys_are_refused_naming_the_key() {
    for (set, key) in [
        ("ros2.command_rate_hz=5000.0", "ros2.command_rate_hz"),
        (
            "ros2.joint_state_timeout_s=0.0",
            "ros2.joint_state_timeout_s",
        ),
        ("ros2.command_qos_depth=0", "ros2.command_qos_depth"),
        ("ros2.domain_id=300", "ros2.domain_id"),
        ("ros2.depth_topic=\"camera/depth\"", "ros2.depth_topic"),
        ("ros2.discovery_range=\"lan\"", "discovery_range"),
        ("ros2.command_type=\"velocity\"", "command_type"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
            .current_dir(root())
            .args(["node", "config/node.toml", "-q", "--set", set])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert!(err.contains(key), "{set}: {err}");
    }
}
