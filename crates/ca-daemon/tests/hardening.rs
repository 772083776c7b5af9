//! Crafted input to the binary (issue 20): every bad input ends with exit 2 and one line
//! naming the problem, within seconds. Each test pins the exact input of the issue.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use ca_record::{CameraInfoRecord, DepthImageRecord, Record, Recorder, RecorderConfig};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the daemon; kills it and fails the test if it takes longer than `limit`.
fn daemon_within(args: &[&str], limit: Duration) -> Output {
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_ca-daemon"))
        .current_dir(workspace())
        // The "starting session" info line is not part of the error report.
        .env("RUST_LOG", "warn")
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run ca-daemon");
    while child.try_wait().unwrap().is_none() {
        if started.elapsed() > limit {
            child.kill().unwrap();
            let out = child.wait_with_output().unwrap();
            panic!(
                "still running after {limit:?}: {args:?}; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Exit 2, exactly one line on stderr containing every needle, no panic.
fn assert_one_line_error(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{err:?} lacks {needle:?}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

/// Writes `records` (and `metadata`) with the crate's own MCAP writer.
fn bag(path: &Path, records: Vec<Record>, metadata: Option<String>) {
    let mut config = RecorderConfig::new(path);
    config.queue_capacity = records.len() + 1;
    if let Some(toml) = metadata {
        config.metadata = vec![(
            "ca_config".into(),
            [("toml".to_string(), toml)].into_iter().collect(),
        )];
    }
    let recorder = Recorder::start(config).unwrap();
    let tx = recorder.sender();
    for r in records {
        assert_eq!(tx.try_send(r), ca_record::SendStatus::Queued);
    }
    recorder.finish().unwrap();
}

fn camera_info(width: u32, height: u32) -> Record {
    Record::CameraInfo(CameraInfoRecord {
        stamp_ns: 0,
        width,
        height,
        fx: 57.58,
        fy: 57.58,
        cx: 31.5,
        cy: 23.5,
    })
}

fn depth(stamp_ns: u64, width: u32, height: u32) -> Record {
    Record::DepthImage(DepthImageRecord {
        stamp_ns,
        width,
        height,
        mm: vec![2000; (width * height) as usize],
    })
}

const SECONDS: Duration = Duration::from_secs(20);

/// Reproduced 2: a realtime session with a jerk limit of 0 hung for ever (and ignored
/// SIGTERM); the same config in lockstep was an error. Now the loader rejects it in both.
#[test]
fn a_zero_jerk_limit_is_exit_2_in_realtime_and_lockstep() {
    for clock in ["realtime", "lockstep"] {
        let out = daemon_within(
            &[
                "config/scenarios/empty.toml",
                "--clock",
                clock,
                "--duration-s",
                "30",
                "--no-record",
                "-q",
                "--set",
                "trajectory.max_jerk_rad_s3=[0,60,70,70,100,100,100]",
            ],
            SECONDS,
        );
        assert_one_line_error(&out, &["trajectory.max_jerk_rad_s3", "joint 0"]);
    }
}

/// Velocity limits above the URDF's are rejected, naming the key and the joint.
#[test]
fn a_velocity_limit_above_the_urdf_is_exit_2() {
    let out = daemon_within(
        &[
            "config/scenarios/empty.toml",
            "--clock",
            "lockstep",
            "--no-record",
            "-q",
            "--set",
            "trajectory.max_velocity_rad_s=[1,1,1,1,1,1,100]",
        ],
        SECONDS,
    );
    assert_one_line_error(&out, &["trajectory.max_velocity_rad_s", "joint 6", "URDF"]);
}

/// Also reproduced: `perception.lockstep_latency_ms = 1e300` was accepted (and overflowed).
#[test]
fn a_huge_lockstep_latency_is_exit_2() {
    let out = daemon_within(
        &[
            "config/scenarios/empty.toml",
            "--clock",
            "lockstep",
            "--no-record",
            "-q",
            "--set",
            "perception.lockstep_latency_ms=1e300",
        ],
        SECONDS,
    );
    assert_one_line_error(&out, &["perception.lockstep_latency_ms"]);
}

/// Reproduced 3: a recording whose embedded config has `record.every_n_cycles = 0` made
/// `replay` panic (division by zero); the embedded config was parsed but never validated.
#[test]
fn replay_validates_the_embedded_config() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("embedded.mcap");
    let toml = "[record]\nevery_n_cycles = 0\n\n[robot]\nurdf = \"/dev/zero\"\n".to_string();
    bag(
        &path,
        vec![camera_info(64, 48), depth(1_000_000, 64, 48)],
        Some(toml),
    );
    let out = daemon_within(&["replay", path.to_str().unwrap()], SECONDS);
    assert_one_line_error(
        &out,
        &["config embedded in the recording", "record.every_n_cycles"],
    );
    // A valid embedded config naming /dev/zero as the URDF: a bounded read, then an error.
    let zero = dir.path().join("dev_zero.mcap");
    let toml = "[robot]\nurdf = \"/dev/zero\"\n".to_string();
    bag(
        &zero,
        vec![camera_info(64, 48), depth(1_000_000, 64, 48)],
        Some(toml),
    );
    let out = daemon_within(&["replay", zero.to_str().unwrap()], SECONDS);
    assert_one_line_error(&out, &["robot.urdf", "/dev/zero", "larger than"]);
}

/// Reproduced 4: a four-frame third-party bag whose first frame has stamp 0 and the others
/// epoch stamps ran for hours (one synthesised cycle per period from 0 to the epoch).
#[test]
fn replay_rejects_a_jump_of_the_frame_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("jump.mcap");
    let epoch = 1_734_000_000_000_000_000u64;
    let records = vec![
        camera_info(64, 48),
        depth(0, 64, 48),
        depth(epoch, 64, 48),
        depth(epoch + 33_333_333, 64, 48),
        depth(epoch + 66_666_666, 64, 48),
    ];
    bag(&path, records, None);
    let out = daemon_within(&["replay", path.to_str().unwrap()], SECONDS);
    assert_one_line_error(&out, &["stamps jump", "t = 0.001 s", "1734000000.000"]);
}

/// The same bag without the jump replays: the bound does not reject ordinary bags.
#[test]
fn replay_of_epoch_stamped_frames_without_a_jump_succeeds() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("epoch.mcap");
    let epoch = 1_734_000_000_000_000_000u64;
    let records = (0..4)
        .map(|k| depth(epoch + k * 33_333_333, 64, 48))
        .chain([camera_info(64, 48)])
        .collect();
    bag(&path, records, None);
    let out = daemon_within(&["replay", path.to_str().unwrap()], SECONDS);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Reproduced 5: camera info claiming 32768 × 32768 with a 640 × 480 image allocated and
/// filled 8.5 GB before the mismatch was noticed. A camera info of a plausible size that
/// differs from the image is an error as well.
#[test]
fn replay_rejects_camera_info_that_does_not_match_the_image() {
    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge_info.mcap");
    bag(
        &huge,
        vec![camera_info(32768, 32768), depth(1_000_000, 640, 480)],
        None,
    );
    let out = daemon_within(&["replay", huge.to_str().unwrap()], SECONDS);
    assert_one_line_error(&out, &["camera.width", "32768x32768"]);

    let other = dir.path().join("other_info.mcap");
    bag(
        &other,
        vec![camera_info(64, 48), depth(1_000_000, 640, 480)],
        None,
    );
    let out = daemon_within(&["replay", other.to_str().unwrap()], SECONDS);
    assert_one_line_error(&out, &["640×480", "64×48"]);
}
