//! The 1 kHz control loop's sends (joint states, ground truth, control state) do not allocate.
//! A counting global allocator (`ca_testkit`) is the oracle.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use ca_record::{
    ControlStateRecord, GroundTruthRecord, JointStateRecord, JointTopic, Record, Recorder,
    RecorderConfig, SendStatus,
};

#[global_allocator]
static GLOBAL: ca_testkit::CountingAllocator = ca_testkit::CountingAllocator;

#[test]
fn control_loop_sends_do_not_allocate_even_when_the_queue_is_full() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = RecorderConfig::new(dir.path().join("s.mcap"));
    config.queue_capacity = 64;
    let recorder = Recorder::start(config).unwrap();
    let tx = recorder.sender();
    let before = ca_testkit::allocations_this_thread();
    let mut dropped = 0;
    for k in 0..2000u64 {
        let joint = Record::JointState(JointStateRecord {
            topic: JointTopic::Command,
            stamp_ns: k * 1_000_000,
            position_rad: [0.1; 7],
            velocity_rad_s: [0.0; 7],
            effort_nm: None,
        });
        let truth = Record::GroundTruth(GroundTruthRecord {
            stamp_ns: k * 1_000_000,
            human_m: Some(0.5),
            ball_m: None,
            table_m: 0.1,
            floor_m: 1.0,
            collision: false,
        });
        let state = Record::ControlState(ControlStateRecord {
            stamp_ns: k * 1_000_000,
            frame_stamp_ns: k * 1_000_000 / 33,
            hold: k % 7 == 0,
            fault_bits: ControlStateRecord::FAULT_NAN,
            tool_displacement_m: 1e-3,
            ..Default::default()
        });
        for r in [joint, truth, state] {
            if tx.try_send(r) == SendStatus::Dropped {
                dropped += 1;
            }
        }
    }
    let after = ca_testkit::allocations_this_thread();
    assert_eq!(after - before, 0, "allocations on the producer thread");
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.dropped, dropped);
    assert_eq!(stats.messages_written + dropped, 6000);
}

/// A real-time producer's own ring: sends neither allocate nor block, a full ring drops and
/// counts, everything sent before `finish` is written (the writer drains the ring at least
/// every millisecond and once more at the end), and a send after `finish` is a counted drop.
#[test]
fn ring_sends_do_not_allocate_and_every_record_is_written_or_counted() {
    let dir = tempfile::tempdir().unwrap();
    let recorder = Recorder::start(RecorderConfig::new(dir.path().join("r.mcap"))).unwrap();
    let mut ring = recorder.sender().ring_sender(16);
    let before = ca_testkit::allocations_this_thread();
    let mut dropped = 0;
    for k in 0..3000u64 {
        let state = Record::ControlState(ControlStateRecord {
            stamp_ns: k * 1_000_000,
            ..Default::default()
        });
        if ring.try_send(state) == SendStatus::Dropped {
            dropped += 1;
        }
        if k % 100 == 0 {
            // Give the writer time to drain: most records get through.
            std::thread::sleep(std::time::Duration::from_millis(3));
        }
    }
    let after = ca_testkit::allocations_this_thread();
    assert_eq!(after - before, 0, "allocations on the producer thread");
    assert!(dropped > 0 && dropped < 3000, "{dropped} dropped");
    let stats = recorder.finish().unwrap();
    assert_eq!(stats.dropped, dropped);
    assert_eq!(stats.messages_written + dropped, 3000);
    let late = Record::ControlState(ControlStateRecord::default());
    assert_eq!(ring.try_send(late), SendStatus::Dropped);
    assert_eq!(ring.dropped(), dropped + 1);
}
