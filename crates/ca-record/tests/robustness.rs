//! Truncated, bit-flipped, empty and foreign files: never a panic, always a clear result.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::Path;

use ca_record::{InputMessage, Record, RecordError, SessionReader, TopicSelection};
use common::*;
use proptest::prelude::*;

/// Opens and drains `path`; returns (messages, final error) and checks the error policy:
/// only the last item may be an error, and every error names the file.
fn drain(path: &Path) -> (Vec<InputMessage>, Option<String>) {
    let name = path.display().to_string();
    match SessionReader::open(path, &TopicSelection::default()) {
        Err(e) => {
            let text = e.to_string();
            assert!(text.contains(&name), "error does not name the file: {text}");
            (Vec::new(), Some(text))
        }
        Ok(reader) => {
            let mut msgs = Vec::new();
            let mut error = None;
            for item in reader {
                assert!(error.is_none(), "items after a fatal error");
                match item {
                    Ok(m) => msgs.push(m),
                    Err(e @ RecordError::Corrupt { .. }) => {
                        let text = e.to_string();
                        assert!(text.contains(&name) && text.contains("offset"), "{text}");
                        error = Some(text);
                    }
                    Err(e) => {
                        // A single undecodable message (bit flip that passes no CRC check
                        // cannot happen in our chunked files, but foreign bags may).
                        assert!(e.to_string().contains(&name));
                    }
                }
            }
            (msgs, error)
        }
    }
}

fn long_session() -> Vec<Record> {
    // 3 s of 1 kHz joint states plus the sample records: several chunks.
    let mut r = sample_records();
    for k in 60..3000u64 {
        r.push(Record::JointState(ca_record::JointStateRecord {
            topic: ca_record::JointTopic::Measured,
            stamp_ns: k * 1_000_000,
            position_rad: joint_position(k),
            velocity_rad_s: [0.0; 7],
            effort_nm: None,
        }));
    }
    r
}

fn written(dir: &Path) -> (Vec<u8>, usize) {
    let path = dir.join("full.mcap");
    record(&path, &long_session(), config(&path));
    let n = SessionReader::open(&path, &TopicSelection::default())
        .unwrap()
        .count();
    (std::fs::read(&path).unwrap(), n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn truncation_at_any_offset_gives_a_prefix_and_a_clear_error(cut in 0.0f64..1.0) {
        let dir = tempfile::tempdir().unwrap();
        let (bytes, full) = written(dir.path());
        let at = (cut * bytes.len() as f64) as usize;
        let path = dir.path().join("cut.mcap");
        std::fs::write(&path, &bytes[..at]).unwrap();
        let (msgs, error) = drain(&path);
        prop_assert!(msgs.len() <= full);
        prop_assert!(error.is_some(), "a truncated file must say so");
        let times: Vec<u64> = msgs.iter().map(InputMessage::log_time_ns).collect();
        prop_assert!(times.windows(2).all(|w| w[0] <= w[1]));
        // Metadata: a prefix of what was written (all of it once past the first records).
        if at >= 8 {
            let meta = ca_record::read_metadata(&path).unwrap();
            prop_assert!(sample_metadata().starts_with(&meta));
        }
    }

    #[test]
    fn a_flipped_bit_anywhere_never_panics(pos in 0.0f64..1.0, bit in 0u8..8) {
        let dir = tempfile::tempdir().unwrap();
        let (mut bytes, full) = written(dir.path());
        let at = ((pos * bytes.len() as f64) as usize).min(bytes.len() - 1);
        bytes[at] ^= 1 << bit;
        let path = dir.path().join("flip.mcap");
        std::fs::write(&path, &bytes).unwrap();
        let (msgs, _error) = drain(&path);
        prop_assert!(msgs.len() <= full);
        let _ = ca_record::read_metadata(&path); // any result, no panic
    }
}

#[test]
fn a_killed_writer_leaves_a_readable_prefix() {
    let dir = tempfile::tempdir().unwrap();
    let (bytes, full) = written(dir.path());
    // Cut in the middle: earlier chunks were closed (size or 1 s of log time).
    let path = dir.path().join("half.mcap");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let (msgs, error) = drain(&path);
    assert!(
        !msgs.is_empty() && msgs.len() < full,
        "{} of {full}",
        msgs.len()
    );
    assert!(error.unwrap().contains("truncated or corrupt"));
}

#[test]
fn empty_and_foreign_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    let err = SessionReader::open(&empty, &TopicSelection::default()).unwrap_err();
    assert!(matches!(err, RecordError::Empty { .. }), "{err}");

    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, b"this is not an mcap file at all\n").unwrap();
    let err = SessionReader::open(&text, &TopicSelection::default()).unwrap_err();
    assert!(matches!(err, RecordError::NotMcap { .. }), "{err}");
    assert!(err.to_string().contains("notes.mcap"));

    let magic_only = dir.path().join("magic.mcap");
    std::fs::write(&magic_only, mcap::MAGIC).unwrap();
    let (msgs, error) = drain(&magic_only);
    assert!(msgs.is_empty() && error.is_some());

    let missing = dir.path().join("missing.mcap");
    assert!(matches!(
        SessionReader::open(&missing, &TopicSelection::default()),
        Err(RecordError::Io { .. })
    ));
}

#[test]
fn a_named_topic_that_is_absent_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    record(&path, &sample_records(), config(&path));
    let sel = TopicSelection {
        depth: Some("/nope".into()),
        ..Default::default()
    };
    let err = SessionReader::open(&path, &sel).unwrap_err();
    assert!(matches!(err, RecordError::MissingTopic { .. }), "{err}");
}
