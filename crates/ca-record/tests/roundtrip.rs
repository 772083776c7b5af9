//! Our writer → our reader, determinism, chunking and the producer/queue contract.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use ca_record::{
    ControlStateRecord, DepthImageRecord, InputMessage, JointStateRecord, JointTopic, Record,
    RecordError, Recorder, RecorderConfig, SendStatus, SessionReader, TopicSelection,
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
    let t = reader.topics();
    assert_eq!(
        (
            t.ground_truth.as_deref(),
            t.faults.as_deref(),
            t.control_state.as_deref(),
            t.mask.as_deref()
        ),
        (
            Some(ca_record::TOPIC_GROUND_TRUTH),
            Some(ca_record::TOPIC_FAULTS),
            Some(ca_record::TOPIC_CONTROL_STATE),
            Some(ca_record::TOPIC_MASK)
        )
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
                    | Record::GroundTruth(_)
                    | Record::Fault(_)
                    | Record::ControlState(_)
                    | Record::Mask(_)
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
            (InputMessage::GroundTruth(g), Record::GroundTruth(w)) => {
                assert_eq!(&g.to_record(), w);
            }
            (InputMessage::Fault(g), Record::Fault(w)) => {
                assert_eq!((g.stamp_ns, g.active), (w.stamp_ns, w.active));
                assert_eq!(
                    (g.kind.as_str(), g.message.as_str()),
                    (&*w.kind, &*w.message)
                );
            }
            (InputMessage::ControlState(g), Record::ControlState(w)) => {
                assert_eq!(&g.to_record(), w);
                assert_eq!(g.state.frame_stamp_ns, w.frame_stamp_ns);
            }
            (InputMessage::Mask(g), Record::Mask(w)) => {
                let on: Vec<u8> = w
                    .data
                    .iter()
                    .map(|&b| if b != 0 { 255 } else { 0 })
                    .collect();
                assert_eq!(g.data, on, "mask bytes, nonzero recorded as 255");
                assert_eq!(
                    (g.width, g.height, g.stamp_ns),
                    (w.width, w.height, w.stamp_ns)
                );
                assert_eq!(g.frame_id, "camera_depth_optical_frame");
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

#[test]
fn send_blocking_never_drops_even_through_a_one_slot_queue() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    let mut c = config(&path);
    c.queue_capacity = 1;
    let recorder = Recorder::start(c).unwrap();
    let tx = recorder.sender();
    let sent = 3000u64;
    for k in 0..sent {
        let r = Record::ControlState(ControlStateRecord {
            stamp_ns: k * 1_000_000,
            tool_displacement_m: k as f64,
            ..Default::default()
        });
        assert_eq!(tx.send_blocking(r), SendStatus::Queued);
    }
    let stats = recorder.finish().unwrap();
    assert_eq!((stats.messages_written, stats.dropped), (sent, 0));
    let got: Vec<f64> = SessionReader::open(&path, &TopicSelection::default())
        .unwrap()
        .filter_map(|m| match m.unwrap() {
            InputMessage::ControlState(c) => Some(c.state.tool_displacement_m),
            _ => None,
        })
        .collect();
    let want: Vec<f64> = (0..sent).map(|k| k as f64).collect();
    assert_eq!(got, want, "every record, in order");
    // After finish there is nobody to wait for: dropped and counted, not blocked.
    assert_eq!(tx.send_blocking(joint(0)), SendStatus::Dropped);
    assert_eq!(tx.dropped(), 1);
}

#[test]
fn blocking_sends_give_the_same_bytes_as_unhurried_try_sends() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let records = sample_records();
    record(&a, &records, config(&a));
    let mut c = config(&b);
    c.queue_capacity = 2;
    let recorder = Recorder::start(c).unwrap();
    let tx = recorder.sender();
    for r in &records {
        assert_eq!(tx.send_blocking(r.clone()), SendStatus::Queued);
    }
    recorder.finish().unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

#[test]
fn metadata_reads_back_in_order_and_from_truncated_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    record(&path, &sample_records(), config(&path));
    assert_eq!(ca_record::read_metadata(&path).unwrap(), sample_metadata());
    // Oracle for where the records are: the file's own metadata index (mcap crate).
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let index = &summary.metadata_indexes;
    assert_eq!(index.len(), 2);
    assert!(
        index[1].offset < summary.chunk_indexes[0].chunk_start_offset,
        "at the start"
    );
    let cut = dir.path().join("cut.mcap");
    for (len, want) in [
        (bytes.len() / 2, 2),
        ((index[1].offset + index[1].length) as usize, 2),
        ((index[1].offset + index[1].length) as usize - 1, 1),
        (index[0].offset as usize + 3, 0),
        (9, 0),
    ] {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let got = ca_record::read_metadata(&cut).unwrap();
        assert_eq!(got, sample_metadata()[..want], "cut at {len}");
    }
    // No metadata at all: an empty list.
    let plain = dir.path().join("plain.mcap");
    record(&plain, &sample_records()[..3], RecorderConfig::new(&plain));
    assert!(ca_record::read_metadata(&plain).unwrap().is_empty());
}

#[test]
fn metadata_of_empty_foreign_and_missing_files_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    assert!(matches!(
        ca_record::read_metadata(&empty),
        Err(RecordError::Empty { .. })
    ));
    let text = dir.path().join("text.mcap");
    std::fs::write(&text, b"[perception]\nrho_m = 0.4\n").unwrap();
    assert!(matches!(
        ca_record::read_metadata(&text),
        Err(RecordError::NotMcap { .. })
    ));
    let missing = dir.path().join("missing.mcap");
    let err = ca_record::read_metadata(&missing).unwrap_err().to_string();
    assert!(err.contains("missing.mcap"), "{err}");
}

#[test]
fn a_named_new_topic_that_is_missing_is_an_error_and_absent_ones_are_none() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.mcap");
    record(&path, &sample_records(), config(&path));
    let sel = TopicSelection {
        control_state: Some("/nope".into()),
        ..Default::default()
    };
    let err = SessionReader::open(&path, &sel).unwrap_err();
    assert!(matches!(err, RecordError::MissingTopic { .. }), "{err}");
    // The mask topic is an Image, not a ControlState: refused by type.
    let sel = TopicSelection {
        control_state: Some(ca_record::TOPIC_MASK.into()),
        ..Default::default()
    };
    assert!(SessionReader::open(&path, &sel).is_err());
    // A file with only joint states: the new topics resolve to None.
    let only = dir.path().join("only.mcap");
    record(&only, &[joint(0), joint(1)], config(&only));
    let reader = SessionReader::open(&only, &TopicSelection::default()).unwrap();
    let t = reader.topics();
    assert_eq!(
        (&t.ground_truth, &t.faults, &t.control_state, &t.mask),
        (&None, &None, &None, &None)
    );
    assert_eq!(reader.count(), 2);
}

/// Camera 2's depth, camera info and mask (issue 17): on `/camera_2/...` in frame
/// `camera_depth_optical_frame_2`, read back as [`InputMessage::Camera`] with the values
/// written (depth mm → m, mask nonzero → 255), camera 0's topics untouched; a recorder
/// without the channels drops and counts a camera record.
#[test]
fn cameras_beyond_the_first_have_their_own_channels_and_read_back() {
    use ca_record::{CameraInfoRecord, CameraInput, CameraRecord, MaskRecord};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cams.mcap");
    let mm = depth_mm(3);
    let mask: Vec<u8> = (0..W * H).map(|i| u8::from(i % 5 == 0) * 3).collect();
    let info = CameraInfoRecord {
        stamp_ns: 7,
        width: W,
        height: H,
        fx: 50.0,
        fy: 51.0,
        cx: 31.5,
        cy: 23.5,
    };
    let records = vec![
        Record::Camera(2, CameraRecord::Info(info)),
        Record::DepthImage(DepthImageRecord {
            stamp_ns: 8,
            width: W,
            height: H,
            mm: depth_mm(1),
        }),
        Record::Camera(
            2,
            CameraRecord::Depth(DepthImageRecord {
                stamp_ns: 9,
                width: W,
                height: H,
                mm: mm.clone(),
            }),
        ),
        Record::Camera(
            2,
            CameraRecord::Mask(MaskRecord {
                stamp_ns: 9,
                width: W,
                height: H,
                data: mask.clone(),
            }),
        ),
    ];
    let mut c = config(&path);
    c.extra_cameras = 2;
    record(&path, &records, c);
    let reader = SessionReader::open(&path, &TopicSelection::default()).unwrap();
    assert_eq!(
        reader.topics().depth.as_deref(),
        Some(ca_record::TOPIC_DEPTH)
    );
    let got: Vec<InputMessage> = reader.map(Result::unwrap).collect();
    assert_eq!(got.len(), 4);
    let InputMessage::Camera(2, CameraInput::Info(i)) = &got[0] else {
        panic!("{:?}", got[0]);
    };
    assert_eq!(
        (i.width, i.fx, i.fy, i.cx, i.cy),
        (W, 50.0, 51.0, 31.5, 23.5)
    );
    assert!(matches!(&got[1], InputMessage::Depth(d) if d.stamp_ns == 8));
    let InputMessage::Camera(2, CameraInput::Depth(d)) = &got[2] else {
        panic!("{:?}", got[2]);
    };
    assert_eq!(
        (d.stamp_ns, d.frame_id.as_str()),
        (9, "camera_depth_optical_frame_2")
    );
    let want: Vec<f32> = mm.iter().map(|&v| f32::from(v) * 1e-3).collect();
    assert_eq!(d.depth_m, want);
    let InputMessage::Camera(2, CameraInput::Mask(m)) = &got[3] else {
        panic!("{:?}", got[3]);
    };
    let want: Vec<u8> = mask.iter().map(|&v| if v != 0 { 255 } else { 0 }).collect();
    assert_eq!(m.data, want);

    // Without the channels: counted as dropped, the file still fine.
    let none = dir.path().join("none.mcap");
    let recorder = Recorder::start(config(&none)).unwrap();
    recorder.sender().try_send(records[0].clone());
    let stats = recorder.finish().unwrap();
    assert_eq!((stats.dropped, stats.messages_written), (1, 0));
}
