//! The producers' side of the live view: a [`RecordSink`] with a wait-free ring per thread.

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;

use ca_control::RecordSink;
use ca_control::{CapturedFrame, CycleRecord, FaultEvent, Perception, PerceptionResult};
use ca_depth::CameraIntrinsics;
use ca_record::Record;
use crossbeam_channel::Sender;

/// What a producer hands to the live thread.
#[derive(Debug)]
// `Cycle` is pushed by the control thread, which must not allocate: it stays inline (the
// ring's slots are its size) and only the perception thread's records are boxed.
#[allow(clippy::large_enum_variant)]
pub(super) enum Item {
    /// One control cycle (fixed size; the live thread builds its three messages).
    Cycle(CycleRecord),
    /// A fault edge.
    Fault(FaultEvent),
    /// A frame-rate record, built on the perception thread (boxed there: the ring's slots
    /// stay the size of a cycle).
    Record(Box<Record>),
}

/// State shared by the producers, the live thread and the server's callbacks (atomics only).
#[derive(Debug)]
pub(super) struct Shared {
    /// Subscriptions per live channel, in [`ca_record::channel_index`] order (the
    /// recording's [`ca_record::CHANNELS`], then each further camera's
    /// [`ca_record::camera_channels`]).
    pub subscriptions: Box<[AtomicU32]>,
    /// Subscriptions on all channels.
    pub total: AtomicU32,
    /// Items the producers could not queue (ring full) or the live thread could not send.
    pub dropped: AtomicU64,
}

impl Shared {
    /// No subscription yet on any of `channels` channels.
    pub fn new(channels: usize) -> Self {
        Self {
            subscriptions: (0..channels).map(|_| AtomicU32::new(0)).collect(),
            total: AtomicU32::new(0),
            dropped: AtomicU64::new(0),
        }
    }

    fn anyone(&self) -> bool {
        self.total.load(Ordering::Relaxed) > 0
    }
}

/// A producer of the live view (see the module doc). Cloning makes a new producer with a
/// ring of its own (set-up time: it allocates).
#[derive(Debug)]
pub struct LiveSink {
    ring: rtrb::Producer<Item>,
    rings: Sender<rtrb::Consumer<Item>>,
    shared: Arc<Shared>,
    settings: SinkSettings,
    next_state_ns: u64,
    next_tf_ns: u64,
    /// Per camera: when its next depth image, mask and camera info are due.
    next_image_ns: Vec<u64>,
}

/// The rate caps and sizes of every producer.
#[derive(Debug, Clone)]
pub(super) struct SinkSettings {
    pub capacity: usize,
    pub state_period_ns: u64,
    pub image_period_ns: u64,
    /// Every camera's intrinsics, camera 0 first.
    pub cameras: Arc<[CameraIntrinsics]>,
}

impl LiveSink {
    pub(super) fn new(
        rings: Sender<rtrb::Consumer<Item>>,
        shared: Arc<Shared>,
        settings: SinkSettings,
    ) -> Self {
        let (ring, consumer) = rtrb::RingBuffer::new(settings.capacity);
        // The live thread holds the receiver until every sink is gone; if it is gone the
        // ring is abandoned and every push counts as dropped.
        let _ = rings.send(consumer);
        Self {
            ring,
            rings,
            shared,
            next_state_ns: 0,
            next_tf_ns: 0,
            next_image_ns: vec![0; settings.cameras.len()],
            settings,
        }
    }

    fn push(&mut self, item: Item) {
        if self.ring.is_abandoned() || self.ring.push(item).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Clone for LiveSink {
    fn clone(&self) -> Self {
        Self::new(
            self.rings.clone(),
            Arc::clone(&self.shared),
            self.settings.clone(),
        )
    }
}

/// True when `stamp_ns` has reached `*next_ns`, which then moves one `period_ns` on.
fn due(next_ns: &mut u64, stamp_ns: u64, period_ns: u64) -> bool {
    if stamp_ns < *next_ns {
        return false;
    }
    *next_ns = stamp_ns.saturating_add(period_ns);
    true
}

impl RecordSink for LiveSink {
    /// Per-cycle path: an atomic load, a comparison, a push of a `Copy` value.
    fn cycle(&mut self, record: &CycleRecord) {
        let period = self.settings.state_period_ns;
        if self.shared.anyone() && due(&mut self.next_state_ns, record.stamp_ns, period) {
            self.push(Item::Cycle(*record));
        }
    }

    /// Per-cycle path, rare.
    fn fault(&mut self, event: &FaultEvent) {
        if self.shared.anyone() {
            self.push(Item::Fault(*event));
        }
    }

    /// Frame rate, on the perception thread: camera 0's frame (see [`Self::camera_frame`]).
    fn frame(&mut self, frame: &CapturedFrame, perception: &Perception, result: &PerceptionResult) {
        self.camera_frame(0, frame, perception, result);
    }

    /// Frame rate, on the perception thread: builds camera `k`'s frame records as the
    /// recording holds them (its depth image, mask and camera info at most at the image
    /// rate, per camera; `/tf` at most at the state rate; distances and markers every frame).
    /// A camera the view was not started with is skipped.
    fn camera_frame(
        &mut self,
        k: usize,
        frame: &CapturedFrame,
        perception: &Perception,
        result: &PerceptionResult,
    ) {
        if !self.shared.anyone() {
            return;
        }
        let (Some(intrinsics), Some(next_image)) = (
            self.settings.cameras.get(k).copied(),
            self.next_image_ns.get_mut(k),
        ) else {
            return;
        };
        let stamp = result.stamp_ns;
        let image = due(next_image, stamp, self.settings.image_period_ns);
        let tf = due(&mut self.next_tf_ns, stamp, self.settings.state_period_ns);
        let mut push = |r: Record| {
            let wanted = match &r {
                Record::DepthImage(_)
                | Record::Mask(_)
                | Record::CameraInfo(_)
                | Record::Camera(..) => image,
                Record::Tf(_) => tf,
                _ => true,
            };
            if wanted {
                self.push(Item::Record(Box::new(r)));
            }
        };
        let mm = &frame.mm;
        if k == 0 {
            crate::records::frame_records(&intrinsics, mm, perception, result, &mut push);
        } else {
            crate::records::camera_frame_records(k, &intrinsics, mm, perception, result, push);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;
    use ca_record::CHANNELS;

    fn sink(capacity: usize) -> (LiveSink, crossbeam_channel::Receiver<rtrb::Consumer<Item>>) {
        let (tx, rx) = crossbeam_channel::unbounded();
        let intrinsics = CameraIntrinsics {
            width: 4,
            height: 3,
            fx: 5.0,
            fy: 5.0,
            cx: 2.0,
            cy: 1.5,
        };
        let settings = SinkSettings {
            capacity,
            state_period_ns: 20_000_000,
            image_period_ns: 0,
            cameras: Arc::new([intrinsics]),
        };
        let shared = Arc::new(Shared::new(CHANNELS.len()));
        (LiveSink::new(tx, shared, settings), rx)
    }

    fn cycle(stamp_ns: u64) -> CycleRecord {
        CycleRecord {
            stamp_ns,
            ..CycleRecord::default()
        }
    }

    #[test]
    fn nothing_is_queued_without_a_subscriber_and_a_full_ring_counts_drops() {
        let (mut live, rings) = sink(2);
        let mut ring = rings.try_recv().unwrap();
        for k in 0..100 {
            live.cycle(&cycle(k * 1_000_000));
        }
        assert_eq!(ring.slots(), 0);
        live.shared.total.store(1, Ordering::Relaxed);
        // 100 ms of cycles at the 50 Hz cap: 5 records, 2 fit, 3 dropped.
        for k in 100..200 {
            live.cycle(&cycle(k * 1_000_000));
        }
        assert_eq!(ring.slots(), 2);
        assert_eq!(live.shared.dropped.load(Ordering::Relaxed), 3);
        let Ok(Item::Cycle(first)) = ring.pop() else {
            panic!("not a cycle")
        };
        assert_eq!(first.stamp_ns, 100_000_000);
    }

    #[test]
    fn a_rate_cap_lets_one_stamp_through_per_period() {
        let mut next = 0;
        let passed: Vec<u64> = (0..100u64)
            .map(|k| k * 1_000_000)
            .filter(|&t| due(&mut next, t, 20_000_000))
            .collect();
        assert_eq!(passed, [0, 20, 40, 60, 80].map(|ms| ms * 1_000_000));
        let mut every = 0;
        assert!((0..5).all(|t| due(&mut every, t, 0)));
    }
}
