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
