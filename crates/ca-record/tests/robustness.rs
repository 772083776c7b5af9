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

/// The messages of `bytes` written again with mcap's writer (new chunk and data CRCs), the
/// `index`-th message (in file order) with bit `bit` of byte `at` (modulo its length) flipped.
/// A flip in the written file stops at the CRC checks; this one reaches the CDR decoders.
fn flipped_and_rechecksummed(bytes: &[u8], index: usize, at: usize, bit: u8) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut writer = mcap::Writer::new(&mut out).unwrap();
    for (k, m) in mcap::MessageStream::new(bytes).unwrap().enumerate() {
        let mut m = m.unwrap();
        if k == index && !m.data.is_empty() {
            let mut data = m.data.into_owned();
            let at = at % data.len();
            data[at] ^= 1 << bit;
            m.data = std::borrow::Cow::Owned(data);
        }
        writer.write(&m).unwrap();
    }
    writer.finish().unwrap();
    drop(writer);
    out.into_inner()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// Issue 20: a flip inside a message payload, with the checksums made right again, so
    /// that every decoder sees damaged data. Half the cases hit the first 64 bytes (header,
    /// lengths, sizes), the rest anywhere. Never a panic; a damaged message is at most one
    /// error item, so the count of items does not change.
    #[test]
    fn a_flipped_payload_bit_reaches_the_decoders_and_never_panics(
        index in 0usize..4000,
        at in 0usize..1_000_000,
        head in any::<bool>(),
        bit in 0u8..8,
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.mcap");
        record(&path, &sample_records(), config(&path));
        let bytes = std::fs::read(&path).unwrap();
        let count = mcap::MessageStream::new(&bytes).unwrap().count();
        let at = if head { at % 64 } else { at };
        let flipped = flipped_and_rechecksummed(&bytes, index % count, at, bit);
        let flip = dir.path().join("flip.mcap");
        std::fs::write(&flip, &flipped).unwrap();
        let full = SessionReader::open(&path, &TopicSelection::default()).unwrap().count();
        // The flip may change a channel's type detection (the first image's encoding), so
        // the count may differ; reading must end cleanly, without a corruption error.
        let mut items = 0;
        for item in SessionReader::open(&flip, &TopicSelection::default()).unwrap() {
            items += 1;
            if let Err(e) = item {
                prop_assert!(!matches!(e, RecordError::Corrupt { .. }), "{e}");
                prop_assert!(e.to_string().contains("flip.mcap"), "{e}");
            }
        }
        prop_assert!(items <= full, "{items} items from a file of {full}");
    }
}

/// The re-checksummed flips do reach the decoders: a broken CDR encapsulation header in
/// each joint state, camera info and ground truth message is one decode error for that
/// message, and reading goes on.
#[test]
fn a_rechecksummed_flip_of_the_cdr_header_is_one_decode_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    record(&path, &sample_records(), config(&path));
    let bytes = std::fs::read(&path).unwrap();
    let full = SessionReader::open(&path, &TopicSelection::default())
        .unwrap()
        .count();
    let topics: Vec<String> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap().channel.topic.clone())
        .collect();
    let wanted = [
        "/joint_states",
        "/camera/depth/camera_info",
        "/sim/ground_truth",
    ];
    for topic in wanted {
        let index = topics.iter().position(|t| t == topic).unwrap();
        let flip = dir.path().join("flip.mcap");
        // Byte 0 of 00 01 (CDR_LE) becomes 01: no known encapsulation.
        std::fs::write(&flip, flipped_and_rechecksummed(&bytes, index, 0, 0)).unwrap();
        let items: Vec<_> = SessionReader::open(&flip, &TopicSelection::default())
            .unwrap()
            .collect();
        assert_eq!(items.len(), full, "{topic}");
        let errors: Vec<String> = items
            .iter()
            .filter_map(|i| i.as_ref().err().map(ToString::to_string))
            .collect();
        assert_eq!(errors.len(), 1, "{topic}: {errors:?}");
        assert!(errors[0].contains(topic), "{}", errors[0]);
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

/// Issue 20: the reorder buffer was unbounded; a file in descending log time was decoded
/// entirely into memory before the first message was delivered. The reader now computes
/// what it would hold back (here: every message, since the first in log time comes last),
/// refuses the file above its limit, and reads it in order at or below it.
#[test]
fn a_file_in_descending_log_time_is_bounded_by_the_reorder_limit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("descending.mcap");
    let n = 200u64;
    let records: Vec<Record> = (0..n)
        .rev()
        .map(|k| {
            Record::JointState(ca_record::JointStateRecord {
                topic: ca_record::JointTopic::Measured,
                stamp_ns: k * 1_000_000,
                position_rad: joint_position(k),
                velocity_rad_s: [0.0; 7],
                effort_nm: None,
            })
        })
        .collect();
    record(&path, &records, config(&path));
    // Oracle: the payload bytes of every joint state, summed with mcap's own reader.
    let bytes = std::fs::read(&path).unwrap();
    let total: u64 = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/joint_states")
        .map(|m| m.data.len() as u64)
        .sum();
    assert!(total > 0);
    let sel = TopicSelection::default();
    let err = SessionReader::open_with_reorder_limit(&path, &sel, total - 1).unwrap_err();
    match &err {
        RecordError::OutOfOrder { held_bytes, .. } => assert_eq!(*held_bytes, total, "{err}"),
        other => panic!("expected OutOfOrder, got {other}"),
    }
    assert!(err.to_string().contains("descending.mcap"), "{err}");
    let reader = SessionReader::open_with_reorder_limit(&path, &sel, total).unwrap();
    let times: Vec<u64> = reader.map(|m| m.unwrap().log_time_ns()).collect();
    assert_eq!(times, (0..n).map(|k| k * 1_000_000).collect::<Vec<_>>());
    // Our own files hold back only a few messages: the default limit reads them.
    let sample = dir.path().join("sample.mcap");
    record(&sample, &sample_records(), config(&sample));
    assert!(SessionReader::open(&sample, &sel).is_ok());
}

/// Found by fuzz/mcap_reader: an uncompressed chunk whose inner record claims more bytes
/// than the chunk holds (the bytes exist after the chunk) made mcap's reader subtract with
/// overflow, a panic in dev and test builds. Now a clear error naming the file.
#[test]
fn an_inner_record_longer_than_its_uncompressed_chunk_is_an_error() {
    fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
        out.push(opcode);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
    }
    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
    }
    let mut file = mcap::MAGIC.to_vec();
    let mut header = Vec::new();
    string(&mut header, "ros2");
    string(&mut header, "crafted");
    record(&mut file, 0x01, &header);
    // The chunk's records: 9 bytes, the opcode and length of a message record of 16 bytes.
    let mut inner = vec![0x05];
    inner.extend_from_slice(&16u64.to_le_bytes());
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message start time
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message end time
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes()); // uncompressed size
    chunk.extend_from_slice(&0u32.to_le_bytes()); // uncompressed CRC: 0 = not checked
    string(&mut chunk, ""); // no compression
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&inner);
    record(&mut file, 0x06, &chunk);
    file.extend_from_slice(&[0u8; 16]); // what the inner record claims, past the chunk
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long_inner_record.mcap");
    std::fs::write(&path, &file).unwrap();
    let (msgs, error) = drain(&path);
    assert!(msgs.is_empty());
    let error = error.expect("the file must be reported");
    assert!(error.contains("long_inner_record.mcap"), "{error}");
}
