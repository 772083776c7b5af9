//! `ca-daemon render` end to end: the PNG and INFO.json a user gets, checked by reading them
//! back with an independent back-projection.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use ca_depth::DepthFrame;
use nalgebra::{Matrix4, Point3, Vector3, Vector4};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn render(dir: &Path, name: &str, time_s: &str, extra: &[&str]) -> std::process::Output {
    let out = dir.join(format!("{name}.png"));
    let info = dir.join(format!("{name}.json"));
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(root())
        .args(["render", "config/lab.toml", "--time-s", time_s, "--out"])
        .arg(&out)
        .arg("--info-json")
        .arg(&info)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn noise_free_render_puts_table_pixels_on_the_table_plane() {
    let dir = tempfile::tempdir().unwrap();
    let run = render(dir.path(), "frame", "7.0", &["--no-noise"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["frame_index"], 210);
    let frame = DepthFrame::load_png_mm(&dir.path().join("frame.png")).unwrap();
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("frame.json")).unwrap())
            .unwrap();
    let (w, h) = (
        info["width"].as_u64().unwrap() as u32,
        info["height"].as_u64().unwrap() as u32,
    );
    assert_eq!((frame.width(), frame.height()), (w, h));
    let [fx, fy, cx, cy] = ["fx", "fy", "cx", "cy"].map(|k| info[k].as_f64().unwrap());
    let rows = info["world_from_camera"].as_array().unwrap();
    let m = Matrix4::from_fn(|r, c| rows[r][c].as_f64().unwrap());
    assert_eq!(m.row(3), Vector4::new(0.0, 0.0, 0.0, 1.0).transpose());

    // Table top of config/lab.toml: z = 0, x ∈ [−0.4, 0.4], y ∈ [−0.5, 0.5]; stay 2 cm
    // inside its edges.
    let on_top = |p: &Point3<f64>| p.x.abs() < 0.38 && p.y.abs() < 0.48;
    let origin = Point3::from(m.fixed_view::<3, 1>(0, 3).into_owned());
    let (mut table, mut top_rays, mut behind) = (0, 0, 0);
    for v in 0..h {
        for u in 0..w {
            let d = f64::from(frame.depth_m()[(v * w + u) as usize]);
            let ray = Vector3::new((f64::from(u) - cx) / fx, (f64::from(v) - cy) / fy, 1.0);
            let ray_world = m.fixed_view::<3, 3>(0, 0) * ray;
            // Analytic hit of this pixel's ray with the table-top plane: planar depth s.
            let s = -origin.z / ray_world.z;
            let hit = origin + ray_world * s;
            if s > 0.0 && on_top(&hit) {
                top_rays += 1;
                // Nothing behind the table top can be seen through it (1 mm: PNG rounding).
                if d == 0.0 || d > s + 1e-3 {
                    behind += 1;
                }
            }
            if d == 0.0 {
                continue;
            }
            let p = origin + ray_world * d;
            if on_top(&p) && p.z.abs() < 0.02 {
                // Back-projected table pixel: on the plane up to the 0.5 mm PNG rounding.
                assert!(p.z.abs() < 7e-4, "pixel ({u}, {v}) at z = {} m", p.z);
                table += 1;
            }
        }
    }
    assert_eq!(behind, 0);
    assert!(table > 5_000, "{table} table pixels");
    // Most of the table top is in view; the rest is hidden by the arm and the human.
    assert!(
        table as f64 > 0.7 * top_rays as f64,
        "{table} of {top_rays}"
    );
}

#[test]
fn same_config_renders_the_same_bytes_and_noise_changes_them() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["a", "b"] {
        assert!(render(dir.path(), name, "6.5", &[]).status.success());
    }
    assert!(render(dir.path(), "c", "6.5", &["--no-noise"])
        .status
        .success());
    let read = |n: &str| std::fs::read(dir.path().join(format!("{n}.png"))).unwrap();
    assert_eq!(read("a"), read("b"));
    assert_ne!(read("a"), read("c"));
}

#[test]
fn bad_input_is_one_error_line_and_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let missing = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(root())
        .args(["render", "no/such.toml", "--out"])
        .arg(dir.path().join("x.png"))
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(
        stderr.starts_with("ca-daemon: error:") && stderr.contains("no/such.toml"),
        "{stderr}"
    );
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[camera]\nfx = 500.0\nfocal_px = 3\n").unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(root())
        .args(["render"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.path().join("x.png"))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("focal_px"));
}
