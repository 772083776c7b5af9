//! Recording throughput (SPEC §8): one second of a session, VGA 16UC1 depth at 30 Hz plus
//! measured and commanded joint states at 1 kHz, through the real recorder thread.
//!
//! Reported: MB/s of raw message payload, and — since each iteration is one second of
//! session — the iteration time in seconds is the fraction of one core the recorder needs.
//! Baseline in the same run: writing the same raw bytes to a file with `std::fs::write`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;

use ca_record::{DepthImageRecord, JointStateRecord, JointTopic, Record, Recorder, RecorderConfig};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: u32 = 640;
const H: u32 = 480;

/// A lab-like depth frame in mm: a wall at ~3 m with a slope, a person-sized blob at
/// ~1.5 m that moves with `k`, ±2 mm noise and a few invalid pixels.
fn depth_frame(k: u32, rng: &mut ChaCha8Rng) -> Vec<u16> {
    let (cx, cy) = (200.0 + 4.0 * k as f32, 240.0);
    (0..W * H)
        .map(|i| {
            let (u, v) = ((i % W) as f32, (i / W) as f32);
            let r2 = ((u - cx) / 80.0).powi(2) + ((v - cy) / 180.0).powi(2);
            let base = if r2 < 1.0 {
                1500.0 + 100.0 * r2
            } else {
                3000.0 + 0.5 * v
            };
            if rng.gen_range(0..100) == 0 {
                0
            } else {
                (base + rng.gen_range(-2.0f32..2.0)) as u16
            }
        })
        .collect()
}

fn one_second() -> Vec<Record> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut out = Vec::new();
    for ms in 0..1000u64 {
        let q: [f64; 7] = std::array::from_fn(|j| 0.1 * j as f64 + 1e-4 * ms as f64);
        for topic in [JointTopic::Measured, JointTopic::Command] {
            out.push(Record::JointState(JointStateRecord {
                topic,
                stamp_ns: ms * 1_000_000,
                position_rad: q,
                velocity_rad_s: [0.1; 7],
                effort_nm: None,
            }));
        }
        if ms % 33 == 0 && ms < 990 {
            out.push(Record::DepthImage(DepthImageRecord {
                stamp_ns: ms * 1_000_000,
                width: W,
                height: H,
                mm: depth_frame((ms / 33) as u32, &mut rng),
            }));
        }
    }
    out
}

fn payload_bytes(records: &[Record]) -> u64 {
    records
        .iter()
        .map(|r| match r {
            Record::DepthImage(d) => 2 * d.mm.len() as u64,
            _ => 3 * 7 * 8,
        })
        .sum()
}

fn bench(c: &mut Criterion) {
    let records = one_second();
    let raw: Vec<u8> = records
        .iter()
        .flat_map(|r| match r {
            Record::DepthImage(d) => d.mm.iter().flat_map(|v| v.to_le_bytes()).collect(),
            _ => vec![0u8; 3 * 7 * 8],
        })
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let mut group = c.benchmark_group("recording_1s_vga30_joints1k");
    group.throughput(Throughput::Bytes(payload_bytes(&records)));
    group.sample_size(10);

    let raw_path = dir.path().join("raw.bin");
    group.bench_function("baseline_fs_write_raw", |b| {
        b.iter(|| std::fs::write(&raw_path, black_box(&raw)).unwrap())
    });
    for (name, level) in [
        ("recorder_zstd1", 1),
        ("recorder_zstd3", 3),
        ("recorder_uncompressed", 0),
    ] {
        let path = dir.path().join(format!("{name}.mcap"));
        group.bench_function(name, |b| {
            b.iter_batched(
                || records.clone(),
                |batch| {
                    let mut config = RecorderConfig::new(&path);
                    config.compression_level = level;
                    config.queue_capacity = batch.len();
                    let recorder = Recorder::start(config).unwrap();
                    let tx = recorder.sender();
                    for r in batch {
                        tx.try_send(r);
                    }
                    let stats = recorder.finish().unwrap();
                    assert_eq!(stats.dropped, 0);
                    black_box(stats.file_bytes)
                },
                BatchSize::PerIteration,
            )
        });
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        println!(
            "{name}: file {:.1} MB for 1 s of session",
            size as f64 / 1e6
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
