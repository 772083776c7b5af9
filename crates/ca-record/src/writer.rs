//! The recorder: a named writer thread behind a bounded crossbeam channel, and wait-free
//! single-producer rings for real-time threads ([`RingSender`]), which it drains too.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError};
use mcap::records::MessageHeader;

use crate::encoder::{camera_channels, channel_index, schema_text, Encoder, CHANNELS};
use crate::error::RecordError;
use crate::msgs::{ControlStateRecord, Record};
use crate::schema::qos_yaml;

/// Recorder settings. [`RecorderConfig::new`] gives the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderConfig {
    /// Output file (created or truncated).
    pub path: PathBuf,
    /// Records the queue holds before producers start dropping (default 4096).
    pub queue_capacity: usize,
    /// Uncompressed chunk size that closes a chunk, bytes (default 4 MiB).
    pub chunk_size_bytes: u64,
    /// Log-time span that also closes a chunk, ns (default 1 s): a killed process loses at
    /// most this much (or one chunk size) of data.
    pub chunk_interval_ns: u64,
    /// zstd level; `0` writes uncompressed chunks (default 1: fast, ~3× on depth).
    pub compression_level: u32,
    /// Frame id of the world (robot base) frame (default `world`).
    pub world_frame: String,
    /// Frame id of depth images, mask and camera info (default `camera_depth_optical_frame`).
    pub camera_frame: String,
    /// Joint names for both joint-state topics (default `lwr_joint_1` … `lwr_joint_7`).
    pub joint_names: [String; 7],
    /// Names of the control points, index = position in [`crate::DistancesRecord::points`].
    pub control_point_names: Vec<String>,
    /// Session metadata: (name, key → value) pairs written as MCAP Metadata records right
    /// after the header, in this order (the daemon stores its effective config TOML as
    /// name `ca_config`, key `toml`). Read back with [`crate::read_metadata`]. Default empty.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Register the `/ca/safety` channel (speed and separation monitoring on). Off by
    /// default, so recordings without it keep their bytes; a [`Record::Safety`] sent to a
    /// recorder without the channel is counted as dropped.
    pub safety_channel: bool,
    /// Cameras beyond the first (issue 17): camera `k` ≥ 1 gets the channels of
    /// [`crate::camera_channels`]`(k)`, registered after the others. Default 0 (a one-camera
    /// recording keeps its bytes); a [`Record::Camera`] of a camera not registered is
    /// counted as dropped.
    pub extra_cameras: usize,
}

impl RecorderConfig {
    /// Defaults for a recording at `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self {
            path: path.into(),
            queue_capacity: 4096,
            chunk_size_bytes: 4 << 20,
            chunk_interval_ns: 1_000_000_000,
            compression_level: 1,
            world_frame: "world".into(),
            camera_frame: "camera_depth_optical_frame".into(),
            joint_names: std::array::from_fn(|i| format!("lwr_joint_{}", i + 1)),
            control_point_names: Vec::new(),
            metadata: Vec::new(),
            safety_channel: false,
            extra_cameras: 0,
        }
    }
}

/// What a recording wrote, returned by [`Recorder::finish`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RecordStats {
    /// Messages written to the file.
    pub messages_written: u64,
    /// Records dropped because the queue was full or the recorder had stopped.
    pub dropped: u64,
    /// File size, bytes.
    pub file_bytes: u64,
}

/// Result of [`RecordSender::try_send`] / [`RecordSender::send_blocking`]; a drop is already counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendStatus {
    /// The record is queued for writing.
    Queued,
    /// The queue was full (`try_send` only) or the recorder has finished; the record was
    /// dropped and counted.
    Dropped,
}

// A `Record` by value, as producers send it (no allocation per record; see `Record`).
#[allow(clippy::large_enum_variant)]
enum Envelope {
    Record(Record),
    /// A new producer's ring, drained by the writer from now on.
    Ring(rtrb::Consumer<Record>),
    Finish,
}

/// How long the writer waits on the channel before it looks at the rings again.
const RING_POLL: std::time::Duration = std::time::Duration::from_millis(1);

/// A real-time producer's own hand-off to the recorder: a wait-free single-producer ring
/// (`rtrb`) that the writer thread polls. Unlike [`RecordSender::try_send`] on the shared
/// channel, [`RingSender::try_send`] never takes a lock and never wakes a thread: it is two
/// atomic operations. One per producer (not `Clone`); make more with
/// [`RecordSender::ring_sender`]. Drops are counted with the recorder's other drops.
pub struct RingSender {
    producer: rtrb::Producer<Record>,
    dropped: Arc<AtomicU64>,
}

impl std::fmt::Debug for RingSender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RingSender")
            .field("free", &self.producer.slots())
            .finish()
    }
}

impl RingSender {
    /// Queues `record` in the ring, or drops and counts it when the ring is full or the
    /// recorder has finished. Wait-free; never allocates.
    pub fn try_send(&mut self, record: Record) -> SendStatus {
        if self.producer.is_abandoned() || self.producer.push(record).is_err() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return SendStatus::Dropped;
        }
        SendStatus::Queued
    }

    /// Records dropped so far by all senders of this recorder.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// A cheap, cloneable handle for producers. `try_send` never blocks and never allocates.
#[derive(Clone)]
pub struct RecordSender {
    tx: Sender<Envelope>,
    dropped: Arc<AtomicU64>,
}

impl std::fmt::Debug for RecordSender {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordSender")
            .field("queued", &self.tx.len())
            .finish()
    }
}

impl RecordSender {
    /// Queues `record`, or drops and counts it when the queue is full. Never blocks.
    pub fn try_send(&self, record: Record) -> SendStatus {
        match self.tx.try_send(Envelope::Record(record)) {
            Ok(()) => SendStatus::Queued,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                SendStatus::Dropped
            }
        }
    }

    /// Queues `record`, waiting while the queue is full (lockstep runs: nothing is dropped,
    /// so recordings stay byte-identical). `Dropped` (counted) only when the recorder has
    /// finished. Never use it on the real-time control thread.
    pub fn send_blocking(&self, record: Record) -> SendStatus {
        match self.tx.send(Envelope::Record(record)) {
            Ok(()) => SendStatus::Queued,
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                SendStatus::Dropped
            }
        }
    }

    /// Records dropped so far by all senders of this recorder.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// A new wait-free ring of `capacity` records (at least 1) for one real-time producer,
    /// registered with the writer thread (which drains it at least every millisecond). Call
    /// it while setting up: it allocates and may wait for room in the channel. If the
    /// recorder has finished, every record sent to the ring is dropped and counted.
    pub fn ring_sender(&self, capacity: usize) -> RingSender {
        let (mut producer, mut consumer) = rtrb::RingBuffer::new(capacity.max(1));
        // Every slot written once here, so the producer never takes a page fault on a
        // slot's first touch.
        while producer
            .push(Record::ControlState(ControlStateRecord::default()))
            .is_ok()
        {}
        while consumer.pop().is_ok() {}
        // A finished recorder drops the consumer with the envelope: the ring is abandoned.
        let _ = self.tx.send(Envelope::Ring(consumer));
        RingSender {
            producer,
            dropped: Arc::clone(&self.dropped),
        }
    }
}

/// Owns the writer thread. Finish it with [`Recorder::finish`]; dropping it also finishes
/// the file (errors are then logged with `tracing`).
pub struct Recorder {
    sender: RecordSender,
    handle: Option<JoinHandle<Result<RecordStats, RecordError>>>,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("dropped", &self.dropped())
            .finish()
    }
}

type McapWriter = mcap::Writer<BufWriter<File>>;

impl Recorder {
    /// Creates the file, writes the header, schemas and channels, and spawns the writer
    /// thread `ca-recorder`.
    pub fn start(config: RecorderConfig) -> Result<Recorder, RecordError> {
        if config.queue_capacity == 0 || config.chunk_size_bytes == 0 {
            return Err(RecordError::Config {
                reason: "queue_capacity and chunk_size_bytes must be > 0".into(),
            });
        }
        let io_err = |source| RecordError::Io {
            path: config.path.clone(),
            source,
        };
        let file = File::create(&config.path).map_err(io_err)?;
        let write_err = |source| RecordError::Write {
            path: config.path.clone(),
            source,
        };
        let compression = (config.compression_level > 0).then_some(mcap::Compression::Zstd);
        let mut mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("ca-record ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(config.compression_level)
            // Compress on the writer thread itself, never on producers, no worker pool.
            .compression_threads(0)
            .chunk_size(Some(config.chunk_size_bytes))
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(write_err)?;
        // Metadata first: schemas and channels open the first chunk, and a metadata record
        // after them would close it early.
        for (name, metadata) in &config.metadata {
            mcap.write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: metadata.clone(),
            })
            .map_err(write_err)?;
        }
        let channel_ids = register_channels(&mut mcap, config.safety_channel, config.extra_cameras)
            .map_err(write_err)?;
        let (tx, rx) = crossbeam_channel::bounded(config.queue_capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        let thread_dropped = Arc::clone(&dropped);
        let handle = std::thread::Builder::new()
            .name("ca-recorder".into())
            .spawn(move || writer_loop(mcap, channel_ids, &config, &rx, &thread_dropped))
            .map_err(|e| RecordError::Thread {
                reason: e.to_string(),
            })?;
        Ok(Recorder {
            sender: RecordSender { tx, dropped },
            handle: Some(handle),
        })
    }

    /// A sender for a producer thread.
    pub fn sender(&self) -> RecordSender {
        self.sender.clone()
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.sender.dropped()
    }

    /// Writes everything queued before this call, closes the file and joins the thread.
    /// Records sent after this call are dropped and counted.
    pub fn finish(mut self) -> Result<RecordStats, RecordError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<RecordStats, RecordError> {
        let Some(handle) = self.handle.take() else {
            return Ok(RecordStats::default());
        };
        // Blocking send: the writer drains the queue, so this returns once there is room.
        // If the thread is gone the join below reports why.
        let _ = self.sender.tx.send(Envelope::Finish);
        let mut stats = handle.join().map_err(|_| RecordError::Thread {
            reason: "writer thread panicked".into(),
        })??;
        stats.dropped = self.dropped();
        Ok(stats)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.handle.is_some() {
            if let Err(e) = self.shutdown() {
                tracing::error!("recording not finished cleanly: {e}");
            }
        }
    }
}

/// Channel ids by slot ([`channel_index`]); `None` for an optional channel left out
/// (`/ca/safety`).
type ChannelIds = Vec<Option<u16>>;

fn register_channels(
    mcap: &mut McapWriter,
    safety: bool,
    extra_cameras: usize,
) -> Result<ChannelIds, mcap::McapError> {
    let mut schema_ids: BTreeMap<&str, u16> = BTreeMap::new();
    let mut add = |topic: &str, type_name: &'static str, latched: bool| {
        let schema_id = match schema_ids.get(type_name) {
            Some(&s) => s,
            None => {
                let text = schema_text(type_name);
                let s = mcap.add_schema(type_name, "ros2msg", text.as_bytes())?;
                schema_ids.insert(type_name, s);
                s
            }
        };
        let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos_yaml(latched))]);
        mcap.add_channel(schema_id, topic, "cdr", &metadata)
    };
    let mut ids = Vec::with_capacity(CHANNELS.len() + 3 * extra_cameras);
    for channel in CHANNELS {
        let (topic, type_name) = (channel.topic, channel.schema_name);
        if topic == crate::schema::TOPIC_SAFETY && !safety {
            ids.push(None);
            continue;
        }
        ids.push(Some(add(topic, type_name, channel.transient_local)?));
    }
    for k in 1..=extra_cameras {
        for (topic, type_name) in camera_channels(k) {
            ids.push(Some(add(&topic, type_name, false)?));
        }
    }
    Ok(ids)
}

/// Hands every record the rings hold to `write`, ring by ring.
fn drain_rings(rings: &mut [rtrb::Consumer<Record>], write: &mut impl FnMut(Record)) {
    for ring in rings {
        while let Ok(record) = ring.pop() {
            write(record);
        }
    }
}

fn writer_loop(
    mut mcap: McapWriter,
    channel_ids: ChannelIds,
    config: &RecorderConfig,
    rx: &Receiver<Envelope>,
    dropped: &AtomicU64,
) -> Result<RecordStats, RecordError> {
    let encoder = Encoder::new(config);
    let write_err = |source| RecordError::Write {
        path: config.path.clone(),
        source,
    };
    let mut buf = Vec::with_capacity(1 << 20);
    let mut sequences = vec![0u32; channel_ids.len()];
    let mut chunk_start_ns: Option<u64> = None;
    let mut written = 0u64;
    let mut failure: Option<RecordError> = None;
    let mut write = |record: Record| {
        if failure.is_some() {
            dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let Some(&Some(channel_id)) = channel_ids.get(channel_index(&record)) else {
            dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        let stamp = record.stamp_ns();
        let slot = encoder.encode(&record, &mut buf);
        drop(record);
        sequences[slot] = sequences[slot].wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: sequences[slot],
            log_time: stamp,
            publish_time: stamp,
        };
        let mut result = mcap.write_to_known_channel(&header, &buf);
        let start = *chunk_start_ns.get_or_insert(stamp);
        if result.is_ok() && stamp.saturating_sub(start) >= config.chunk_interval_ns {
            result = mcap.flush();
            chunk_start_ns = None;
        }
        match result {
            Ok(()) => written += 1,
            Err(e) => {
                dropped.fetch_add(1, Ordering::Relaxed);
                failure = Some(write_err(e));
            }
        }
    };
    let mut rings: Vec<rtrb::Consumer<Record>> = Vec::new();
    loop {
        drain_rings(&mut rings, &mut write);
        match rx.recv_timeout(RING_POLL) {
            Ok(Envelope::Record(record)) => write(record),
            Ok(Envelope::Ring(consumer)) => rings.push(consumer),
            Err(RecvTimeoutError::Timeout) => {}
            Ok(Envelope::Finish) | Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    // What the rings got before the finish request is written; later sends to them find
    // the ring abandoned and count as dropped.
    drain_rings(&mut rings, &mut write);
    drop(rings);
    // Records queued after the finish request are not written: count them.
    while let Ok(envelope) = rx.try_recv() {
        if matches!(envelope, Envelope::Record(_)) {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    mcap.finish().map_err(write_err)?;
    mcap.into_inner()
        .flush()
        .map_err(|source| RecordError::Io {
            path: config.path.clone(),
            source,
        })?;
    let file_bytes = std::fs::metadata(&config.path)
        .map(|m| m.len())
        .unwrap_or(0);
    Ok(RecordStats {
        messages_written: written,
        dropped: 0,
        file_bytes,
    })
}
