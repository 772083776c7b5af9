//! `ca-daemon distance`: JSON output on the committed fixture, one-line errors with exit 2.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/depth_frames")
        .join(name)
}

fn run(depth: &Path, query: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .arg("distance")
        .arg("--depth")
        .arg(depth)
        .arg("--query")
        .arg(query)
        .args(extra)
        .output()
        .unwrap()
}

/// Exit code 2, nothing on stdout, exactly one line on stderr containing `needle`.
fn assert_one_line_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(out.stdout.is_empty());
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(err.contains(needle), "{err:?} lacks {needle:?}");
    assert!(!err.contains("panicked"));
}

fn query_json(points: &str, width: u32) -> String {
    format!(
        r#"{{"camera": {{"width": {width}, "height": 480, "fx": 575.8, "fy": 575.8, "cx": 314.5, "cy": 235.5}},
           "rho_m": 0.4, "alpha": 6.0, "v_max_m_s": 0.5, "points": [{points}]}}"#
    )
}

#[test]
fn fixture_query_prints_the_documented_json() {
    let out = run(
        &fixture("lab_person_vga.png"),
        &fixture("lab_person_vga_query.json"),
        &["--repeat", "3"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 9);
    assert_eq!(points[0]["name"], "ee");
    for p in points {
        assert!(p["min_distance_m"].is_f64());
        assert_eq!(p["closest_point_in_camera_m"].as_array().unwrap().len(), 3);
        assert_eq!(p["repulsive_in_camera_m_s"].as_array().unwrap().len(), 3);
        assert!(p["pixels_in_range"].as_u64().unwrap() > 0);
    }
    assert!(v["kernel_time_us"].as_f64().unwrap() > 0.0);
}

#[test]
fn no_pixel_in_range_gives_null_and_zero_vector() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("q.json");
    // 0.6 m in front of the camera, well clear of everything in the lab frame (≥ 0.7 m).
    let point = r#"{"name": "free", "center_in_camera_m": [0.0, -0.5, 0.6], "radius_m": 0.01}"#;
    std::fs::write(&q, query_json(point, 640)).unwrap();
    let out = run(&fixture("lab_person_vga.png"), &q, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let p = &v["points"][0];
    assert!(p["min_distance_m"].is_null(), "{p}");
    assert_eq!(
        p["repulsive_in_camera_m_s"],
        serde_json::json!([0.0, 0.0, 0.0])
    );
    assert_eq!(p["pixels_in_range"], 0);
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let good_point = r#"{"name": "ee", "center_in_camera_m": [0.0, 0.0, 1.5], "radius_m": 0.08}"#;
    let q = dir.path().join("q.json");
    std::fs::write(&q, query_json(good_point, 640)).unwrap();
    let png = fixture("lab_person_vga.png");

    // Missing depth file.
    assert_one_line_error(&run(&dir.path().join("nope.png"), &q, &[]), "nope.png");
    // Missing query file.
    assert_one_line_error(&run(&png, &dir.path().join("nope.json"), &[]), "nope.json");

    // An 8-bit PNG (committed fixture: 640x480 greyscale, 8 bit).
    assert_one_line_error(&run(&fixture("grey8_vga.png"), &q, &[]), "16-bit");

    // Size mismatch between frame and camera.
    let q320 = dir.path().join("q320.json");
    std::fs::write(&q320, query_json(good_point, 320)).unwrap();
    assert_one_line_error(&run(&png, &q320, &[]), "640x480");

    // Malformed JSON.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"camera\": {\"width\": 640,\n\"height\": }").unwrap();
    assert_one_line_error(&run(&png, &bad, &[]), "malformed query JSON");

    // A point behind the camera names the point.
    let behind = dir.path().join("behind.json");
    let point = r#"{"name": "elbow", "center_in_camera_m": [0.0, 0.0, -0.3], "radius_m": 0.08}"#;
    std::fs::write(&behind, query_json(point, 640)).unwrap();
    assert_one_line_error(&run(&png, &behind, &[]), "\"elbow\"");
    assert_one_line_error(&run(&png, &behind, &[]), "behind the camera");

    // --repeat 0.
    assert_one_line_error(&run(&png, &q, &["--repeat", "0"]), "--repeat");
}

/// Issue 20, reproduced 1: `distance` on a ~80-byte PNG whose IHDR claims 30000 × 2147483647
/// pixels aborted ("memory allocation of 128849018820000 bytes failed"); 60000 × 60000 got a
/// 7.2 GB allocation. Now: exit 2 from the header, within seconds.
#[test]
fn a_png_claiming_a_huge_size_is_one_line_and_exit_2_within_seconds() {
    let dir = tempfile::tempdir().unwrap();
    let good_point = r#"{"name": "ee", "center_in_camera_m": [0.0, 0.0, 1.5], "radius_m": 0.08}"#;
    let q = dir.path().join("q.json");
    std::fs::write(&q, query_json(good_point, 640)).unwrap();
    for (w, h) in [(30_000u32, 2_147_483_647u32), (60_000, 60_000)] {
        let png = dir.path().join(format!("huge_{w}x{h}.png"));
        std::fs::write(&png, ca_testkit::crafted::png_claiming(w, h)).unwrap();
        let started = std::time::Instant::now();
        let out = run(&png, &q, &[]);
        assert_one_line_error(&out, &format!("{w}x{h}"));
        assert!(
            started.elapsed().as_secs_f64() < 5.0,
            "{:?}",
            started.elapsed()
        );
    }
}
