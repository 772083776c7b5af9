//! Interop with real third-party readers and writers (Python `mcap`, `mcap-ros2-support`,
//! `rosbags`). These tests fail, not skip, when python3 or the packages are missing.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;

#[test]
fn smoke_dump() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    record(&path, &sample_records(), config(&path));
    let v = python("check_ca_recording.py", &[&path]);
    let s = serde_json::to_string(&v).unwrap();
    std::fs::write("/tmp/ca_record_dump.json", s).unwrap();
}
