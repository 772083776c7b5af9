//! `ca-daemon fk`: JSON shape and values against ca-kin and the published link lengths;
//! bad input → one-line error, exit 2.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::{Command, Output};

fn model() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lwr4.urdf")
}

fn fk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .arg("fk")
        .args(args)
        .output()
        .expect("ca-daemon runs")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn fk_at_zero_puts_the_tip_at_the_summed_link_lengths() {
    let urdf = model();
    let out = json(&fk(&[
        "--q",
        "0,0,0,0,0,0,0",
        "--urdf",
        urdf.to_str().unwrap(),
    ]));
    assert_eq!(out["tip_link"], "lwr_tool");
    let p = floats(&out["tip_position_m"]);
    assert!((p[0]).abs() < 1e-12 && p[1].abs() < 1e-12 && (p[2] - 1.1785).abs() < 1e-12);
    let rot = out["tip_rotation"].as_array().unwrap();
    for (r, row) in rot.iter().enumerate() {
        let row = floats(row);
        for (c, v) in row.iter().enumerate() {
            assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
    let jac = out["jacobian"].as_array().unwrap();
    assert_eq!(jac.len(), 6);
    assert!(jac.iter().all(|row| floats(row).len() == 7));
    let links = out["link_origins_m"].as_object().unwrap();
    assert_eq!(links.len(), 9);
    assert!((floats(&links["lwr_link_4"])[2] - 0.7105).abs() < 1e-12);
}

#[test]
fn fk_matches_the_library_at_a_bent_configuration() {
    let q = [0.3, -0.7, 1.1, 1.4, -0.5, 0.9, 2.0];
    let q_text: Vec<String> = q.iter().map(|v| v.to_string()).collect();
    let urdf = model();
    let out = json(&fk(&[
        "--q",
        &q_text.join(","),
        "--urdf",
        urdf.to_str().unwrap(),
    ]));
    let chain = ca_kin::Chain::from_urdf_path(&urdf).unwrap();
    let mut poses = ca_kin::LinkPoses::new(&chain);
    chain.forward(&q, &mut poses);
    let jac = chain.tool_jacobian(&poses);
    for (r, row) in out["jacobian"].as_array().unwrap().iter().enumerate() {
        for (c, v) in floats(row).iter().enumerate() {
            assert!((v - jac[(r, c)]).abs() < 1e-12);
        }
    }
    let p = floats(&out["tip_position_m"]);
    assert!((p[2] - poses.world_from_tool().translation.z).abs() < 1e-12);
}

fn assert_one_line_error(out: &Output, needle: &str) {
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("ca-daemon: error:"), "{err}");
    assert!(err.contains(needle), "{err:?} lacks {needle:?}");
    assert!(!err.contains("panicked"));
}

#[test]
fn bad_input_gives_one_line_error_and_exit_2() {
    let urdf = model();
    let urdf = urdf.to_str().unwrap();
    assert_one_line_error(&fk(&["--q", "0,0,0", "--urdf", urdf]), "7");
    assert_one_line_error(&fk(&["--q", "0,0,0,0,0,0,0,0", "--urdf", urdf]), "7");
    assert_one_line_error(
        &fk(&["--q", "0,0,x,0,0,0,0", "--urdf", urdf]),
        "not a finite number",
    );
    assert_one_line_error(
        &fk(&["--q", "0,0,0,0,0,0,nan", "--urdf", urdf]),
        "not a finite number",
    );
    assert_one_line_error(
        &fk(&["--q", "0,0,0,0,0,0,0", "--urdf", "/no/such.urdf"]),
        "/no/such.urdf",
    );

    let dir = tempfile::tempdir().unwrap();
    let malformed = dir.path().join("malformed.urdf");
    std::fs::write(&malformed, "<robot name=\"x\"><link name=").unwrap();
    assert_one_line_error(
        &fk(&[
            "--q",
            "0,0,0,0,0,0,0",
            "--urdf",
            malformed.to_str().unwrap(),
        ]),
        "malformed",
    );

    // The shipped model with a camera link hung off link 3: a branch, not a serial chain.
    let text = std::fs::read_to_string(model()).unwrap().replace(
        "</robot>",
        "<link name=\"cam\"/><joint name=\"cam_joint\" type=\"fixed\"><parent link=\"lwr_link_3\"/>\
         <child link=\"cam\"/></joint></robot>",
    );
    let branched = dir.path().join("branched.urdf");
    std::fs::write(&branched, text).unwrap();
    assert_one_line_error(
        &fk(&["--q", "0,0,0,0,0,0,0", "--urdf", branched.to_str().unwrap()]),
        "serial",
    );
}
