//! Our writer → our reader, determinism, chunking and the producer/queue contract.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use ca_record::{
    DepthImageRecord, InputMessage, JointStateRecord, JointTopic, Record, Recorder, RecorderConfig,
    SendStatus, SessionReader, TopicSelection,
};
use common::*;

#[test]
fn reader_returns_what_the_writer_wrote_in_log_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    let records = sample_records();
    record(&path, &records, config(&path));
    let reader = SessionReader::open(&path, &TopicSelection::default()).unwrap();
    assert_eq!(
        reader.topics().depth.as_deref(),
        Some(ca_record::TOPIC_DEPTH)
    );
    assert_eq!(
        reader.topics().joint_command.as_deref(),
        Some(ca_record::TOPIC_JOINT_COMMAND)
    );
    assert_eq!(
        reader.topics().distances.as_deref(),
        Some(ca_record::TOPIC_DISTANCES)
    );
    let msgs: Vec<InputMessage> = reader.map(|m| m.unwrap()).collect();

    // Oracle for the order: the records themselves, stably sorted by stamp.
    let mut want: Vec<&Record> = records
        .iter()
        .filter(|r| {
            matches!(
                r,
                Record::DepthImage(_)
                    | Record::CameraInfo(_)
                    | Record::JointState(_)
                    | Record::Distances(_)
            )
        })
        .collect();
    want.sort_by_key(|r| r.stamp_ns());
    assert_eq!(msgs.len(), want.len());
    for (got, want) in msgs.iter().zip(want) {
        assert_eq!(got.log_time_ns(), want.stamp_ns());
        match (got, want) {
            (InputMessage::Depth(g), Record::DepthImage(w)) => {
                let m: Vec<f32> = w.mm.iter().map(|&v| f32::from(v) * 1e-3).collect();
                assert_eq!(g.depth_m, m);
                assert_eq!(g.encoding, ca_record::DepthEncoding::U16Millimetres);
            }
            (InputMessage::CameraInfo(g), Record::CameraInfo(w)) => {
                assert_eq!((g.fx, g.fy, g.cx, g.cy), (w.fx, w.fy, w.cx, w.cy));
            }
            (InputMessage::JointState(g), Record::JointState(w)) => {
                assert_eq!(g.role, w.topic);
                let names: [String; 7] = RecorderConfig::new("x").joint_names;
                assert_eq!(g.positions_for(&names), Some(w.position_rad));
                assert_eq!(g.velocities_for(&names), Some(w.velocity_rad_s));
            }
            (InputMessage::Distances(g), Record::Distances(w)) => {
                assert_eq!(g.points, w.points, "replay --check compares these exactly");
                assert_eq!(g.names, control_point_names());
            }
            (g, w) => panic!("order differs: got {g:?}, want {w:?}"),
        }
    }
}

#[test]
fn same_records_give_byte_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let records = sample_records();
    record(&a, &records, config(&a));
    // A different queue size changes thread timing but must not change the bytes.
    let mut other = config(&b);
    other.queue_capacity = 3;
    record(&b, &records, other);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

fn joint(k: u64) -> Record {
    Record::JointState(JointStateRecord {
        topic: JointTopic::Measured,
        stamp_ns: k * 1_000_000,
        position_rad: joint_position(k),
        velocity_rad_s: [0.0; 7],
        effort_nm: None,
    })
}

#[test]
fn chunks_close_every_second_of_log_time_even_when_small() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    let records: Vec<Record> = (0..3500).map(joint).collect(); // 3.5 s at 1 kHz, ~1 MB
    let mut c = config(&path);
    c.chunk_size_bytes = 64 << 20;
    record(&path, &records, c);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(
        summary.chunk_indexes.len(),
        4,
        "one chunk per started second of log time"
    );
    for ci in &summary.chunk_indexes {
        assert!(ci.message_end_time - ci.message_start_time <= 1_000_000_000);
    }
}

#[test]
fn a_producer_faster_than_the_writer_drops_and_counts_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    let mut c = config(&path);
    c.queue_capacity = 2;
    c.compression_level = 19; // slow writer on purpose
    let recorder = Recorder::start(c).unwrap();
    let tx = recorder.sender();
    let frame = vec![1234u16; 640 * 480];
    let sent = 300u64;
    let mut dropped_seen = 0;
    for k in 0..sent {
        let status = tx.try_send(Record::DepthImage(DepthImageRecord {
            stamp_ns: k * 33_333_333,
            width: 640,
            height: 480,
            mm: frame.clone(),
        }));
        // A full queue is reported immediately (try_send cannot wait).
        if status == SendStatus::Dropped {
            dropped_seen += 1;
        }
    }
    assert!(
        dropped_seen > 0,
        "a 2-slot queue cannot keep up with 300 VGA frames at zstd 19"
    );
    assert_eq!(recorder.dropped(), dropped_seen);
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.dropped, dropped_seen);
    assert_eq!(stats.messages_written + stats.dropped, sent);
    let n = SessionReader::open(&path, &TopicSelection::default())
        .unwrap()
        .count() as u64;
    assert_eq!(
        n, stats.messages_written,
        "every queued record is in the file"
    );
    // After finish, a surviving sender drops and counts instead of blocking.
    assert_eq!(tx.try_send(joint(0)), SendStatus::Dropped);
    assert_eq!(tx.dropped(), dropped_seen + 1);
}

#[test]
fn dropping_the_recorder_finishes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    {
        let recorder = Recorder::start(config(&path)).unwrap();
        let tx = recorder.sender();
        for k in 0..10 {
            tx.try_send(joint(k));
        }
    }
    let bytes = std::fs::read(&path).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "summary and footer written"
    );
    let n = SessionReader::open(&path, &TopicSelection::default())
        .unwrap()
        .count();
    assert_eq!(n, 10);
}

#[test]
fn bad_config_and_unwritable_path_are_errors() {
    let mut c = RecorderConfig::new("/nonexistent-dir/x.mcap");
    let err = Recorder::start(c.clone()).unwrap_err().to_string();
    assert!(err.contains("/nonexistent-dir/x.mcap"), "{err}");
    c.queue_capacity = 0;
    assert!(Recorder::start(c).is_err());
}

/// `fixtures/bags/ca_sample.mcap` is `sample_records()` through the recorder. Regenerating
/// it must give the same bytes on any machine and run (no wall clock, no thread-timing
/// effects). If an intended format change breaks this, the test writes the new file next
/// to the old one with a `.new` suffix: review it and move it over.
#[test]
fn committed_ca_fixture_is_reproduced_byte_for_byte() {
    let fixture = repo_root().join("fixtures/bags/ca_sample.mcap");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    record(&path, &sample_records(), config(&path));
    let fresh = std::fs::read(&path).unwrap();
    let committed = std::fs::read(&fixture).unwrap_or_default();
    if fresh != committed {
        let new = fixture.with_extension("mcap.new");
        std::fs::write(&new, &fresh).unwrap();
        panic!(
            "{} differs from a fresh recording; new file at {}",
            fixture.display(),
            new.display()
        );
    }
}
