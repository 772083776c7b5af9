//! `ros2/ca_msgs/msg/*.msg` are the schema text the recordings carry (ca-record's one source
//! of our message definitions). `CA_MSGS_WRITE=1 cargo test -p ca-ros2 --test ca_msgs`
//! writes them anew after a schema change.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use ca_record::wire::{ca_msg_file, CA_MSGS};

#[test]
fn msg_files_equal_the_recording_schemas() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros2/ca_msgs/msg");
    let write = std::env::var_os("CA_MSGS_WRITE").is_some();
    let mut listed: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    listed.sort();
    let mut want: Vec<String> = CA_MSGS.iter().map(|n| format!("{n}.msg")).collect();
    want.sort();
    for name in CA_MSGS {
        let text = ca_msg_file(name).unwrap();
        assert!(!text.is_empty() && !text.contains("====="), "{name}");
        let path = dir.join(format!("{name}.msg"));
        if write {
            std::fs::write(&path, &text).unwrap();
        }
        let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(
            on_disk,
            text,
            "{} differs from the schema (CA_MSGS_WRITE=1 to regenerate)",
            path.display()
        );
    }
    if !write {
        assert_eq!(
            listed, want,
            "every .msg file is one of ours, and each is there"
        );
    }
    // The package lists each of them for rosidl.
    let cmake = std::fs::read_to_string(dir.join("../CMakeLists.txt")).unwrap();
    for name in CA_MSGS {
        assert!(
            cmake.contains(&format!("\"msg/{name}.msg\"")),
            "{name} not in CMakeLists.txt"
        );
    }
}
