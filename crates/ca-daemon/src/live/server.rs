//! The live thread and the Foxglove WebSocket server.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context as _, Result};
use ca_depth::CameraIntrinsics;
use ca_record::{camera_channels, channel_index, schema_text, Encoder, Record, CHANNELS};
use crossbeam_channel::{unbounded, Receiver, Sender};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, SinkId};

use super::config::{period_ns, split_address, LiveConfig};
use super::sink::{Item, LiveSink, Shared, SinkSettings};

/// How long the live thread sleeps when the rings are empty (they wake nobody).
const POLL: Duration = Duration::from_millis(1);

/// A running live view: the server, the thread `ca-live`, and a sink to clone producers from.
///
/// A realtime driver takes its sinks beside the recorder's, one per producer thread, e.g.
/// `realtime::run(.., (recorder, live.sink()), (core_recorder, live.sink()), ..)`, and
/// calls [`finish`](Self::finish) after the session for `live_dropped`.
pub struct LiveView {
    server: Option<foxglove::WebSocketServerHandle>,
    thread: Option<JoinHandle<()>>,
    stop: Arc<AtomicBool>,
    shared: Arc<Shared>,
    sink: Option<LiveSink>,
    url: String,
    /// The channels' context (the server and the channels hold it weakly).
    _context: Arc<Context>,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView").field("url", &self.url).finish()
    }
}

/// One live channel: topic, schema name, and whether a new subscriber is sent the statics.
struct LiveChannel {
    topic: String,
    schema_name: &'static str,
    transient_local: bool,
}

/// The live channels of a session with `cameras` cameras, in [`channel_index`] order: the
/// recording's [`CHANNELS`], then each further camera's [`camera_channels`].
fn live_channels(cameras: usize) -> Vec<LiveChannel> {
    let base = CHANNELS.iter().map(|c| LiveChannel {
        topic: c.topic.to_string(),
        schema_name: c.schema_name,
        transient_local: c.transient_local,
    });
    let extra = (1..cameras)
        .flat_map(camera_channels)
        .map(|(topic, schema_name)| LiveChannel {
            topic,
            schema_name,
            transient_local: false,
        });
    base.chain(extra).collect()
}

/// Subscriptions counted per channel; each new `/tf_static` subscriber is sent the statics.
struct Listener {
    shared: Arc<Shared>,
    static_subscribers: Sender<SinkId>,
    /// Topic and transient-local flag of each live channel.
    channels: Vec<(String, bool)>,
}

impl Listener {
    fn position(&self, channel: &ChannelView) -> Option<usize> {
        self.channels.iter().position(|c| c.0 == channel.topic())
    }
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let Some(i) = self.position(&channel) else {
            return;
        };
        self.shared.subscriptions[i].fetch_add(1, Ordering::Relaxed);
        self.shared.total.fetch_add(1, Ordering::Relaxed);
        if let (true, Some(id)) = (self.channels[i].1, client.sink_id()) {
            let _ = self.static_subscribers.send(id);
        }
    }

    fn on_unsubscribe(&self, _client: Client, channel: ChannelView) {
        let Some(i) = self.position(&channel) else {
            return;
        };
        let dec = |n: u32| Some(n.saturating_sub(1));
        let _ =
            self.shared.subscriptions[i].fetch_update(Ordering::Relaxed, Ordering::Relaxed, dec);
        let _ = self
            .shared
            .total
            .fetch_update(Ordering::Relaxed, Ordering::Relaxed, dec);
    }
}

impl LiveView {
    /// Binds the server at `config.address`, advertises every channel of the recording
    /// (with several cameras, each further camera's `/camera_N/...` channels too) with its
    /// `ros2msg` schema, starts the thread `ca-live`. `statics` (the `/tf_static` records)
    /// go to each new subscriber of their channel. `cameras`: every camera's intrinsics,
    /// camera 0 first.
    pub fn start(
        config: &LiveConfig,
        encoder: Encoder,
        statics: Vec<Record>,
        cameras: &[CameraIntrinsics],
    ) -> Result<Self> {
        let (host, port) = split_address(&config.address)?;
        let ctx = Context::new();
        let live = live_channels(cameras.len());
        let channels = live
            .iter()
            .map(|c| {
                let schema = Schema::new(
                    c.schema_name,
                    "ros2msg",
                    schema_text(c.schema_name).into_bytes(),
                );
                ChannelBuilder::new(c.topic.as_str())
                    .context(&ctx)
                    .message_encoding("cdr")
                    .schema(schema)
                    .build_raw()
                    .with_context(|| format!("cannot create the live channel {}", c.topic))
            })
            .collect::<Result<Vec<_>>>()?;
        let shared = Arc::new(Shared::new(live.len()));
        let (static_tx, static_rx) = unbounded();
        let listener = Listener {
            shared: Arc::clone(&shared),
            static_subscribers: static_tx,
            channels: live
                .into_iter()
                .map(|c| (c.topic, c.transient_local))
                .collect(),
        };
        let server = foxglove::WebSocketServer::new()
            .name("ca")
            .bind(host.clone(), port)
            .context(&ctx)
            .listener(Arc::new(listener))
            .message_backlog_size(config.client_backlog)
            .start_blocking()
            .with_context(|| format!("cannot serve the live view at {}", config.address))?;
        let shown_host = if host.contains(':') {
            format!("[{host}]")
        } else {
            host
        };
        let url = format!("ws://{shown_host}:{}", server.port());
        println!("live view: {url}");
        let _ = std::io::Write::flush(&mut std::io::stdout());
        let (rings_tx, rings_rx) = unbounded();
        let stop = Arc::new(AtomicBool::new(false));
        let worker = Worker {
            channels,
            encoder,
            statics,
            shared: Arc::clone(&shared),
            buf: Vec::with_capacity(1 << 20),
        };
        let thread_stop = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("ca-live".into())
            .spawn(move || worker.run(&rings_rx, &static_rx, &thread_stop))
            .context("cannot spawn the live view thread")?;
        let settings = SinkSettings {
            capacity: config.queue_capacity,
            state_period_ns: period_ns(config.state_rate_hz),
            image_period_ns: period_ns(config.image_rate_hz),
            cameras: cameras.into(),
        };
        Ok(Self {
            server: Some(server),
            thread: Some(thread),
            stop,
            sink: Some(LiveSink::new(rings_tx, Arc::clone(&shared), settings)),
            shared,
            url,
            _context: ctx,
        })
    }

    /// A new producer (its own ring).
    pub fn sink(&self) -> Option<LiveSink> {
        self.sink.clone()
    }

    /// Sends what is queued, stops the thread and the server; returns the messages dropped
    /// (see [`dropped`](Self::dropped)).
    pub fn finish(mut self) -> u64 {
        self.shutdown();
        self.dropped()
    }

    fn shutdown(&mut self) {
        self.sink = None;
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            if t.join().is_err() {
                tracing::error!("the live view thread panicked");
            }
        }
        // Dropping the shutdown handle aborts the client tasks (a stalled client included).
        if let Some(server) = self.server.take() {
            drop(server.stop());
        }
    }

    /// Messages lost on the way to the clients: items the producers could not queue, plus
    /// the overflows of a client's queue that the SDK reported (it drops the oldest messages
    /// of a full queue without counting them and reports at most one overflow per 30 s, so
    /// this part is a lower bound: > 0 means some client lost messages).
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed) + SDK_OVERFLOWS.load(Ordering::Relaxed)
    }
}

impl Drop for LiveView {
    /// A view not finished (a session that failed) stops all the same.
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The live thread's state.
struct Worker {
    channels: Vec<Arc<RawChannel>>,
    encoder: Encoder,
    statics: Vec<Record>,
    shared: Arc<Shared>,
    buf: Vec<u8>,
}

impl Worker {
    fn run(
        mut self,
        rings: &Receiver<rtrb::Consumer<Item>>,
        statics: &Receiver<SinkId>,
        stop: &AtomicBool,
    ) {
        let mut consumers: Vec<rtrb::Consumer<Item>> = Vec::new();
        loop {
            // Read before draining: everything pushed before the stop request is sent.
            let stopping = stop.load(Ordering::Relaxed);
            for sink in statics.try_iter() {
                for r in std::mem::take(&mut self.statics) {
                    self.publish(&r, Some(sink));
                    self.statics.push(r);
                }
            }
            consumers.extend(rings.try_iter());
            let mut sent = 0;
            for ring in &mut consumers {
                while let Ok(item) = ring.pop() {
                    self.item(item);
                    sent += 1;
                }
            }
            if stopping {
                break;
            }
            if sent == 0 {
                std::thread::sleep(POLL);
            }
        }
    }

    fn item(&mut self, item: Item) {
        match item {
            Item::Cycle(c) => crate::records::cycle_records(&c, |r| self.publish(&r, None)),
            Item::Fault(e) => self.publish(&crate::records::fault_record(&e), None),
            Item::Record(r) => self.publish(&r, None),
        }
    }

    /// Encodes and logs `record` if its channel has a subscriber (to `sink` only if given).
    fn publish(&mut self, record: &Record, sink: Option<SinkId>) {
        let i = channel_index(record);
        // A camera the view was not started with has no channel: its records are skipped.
        let subscribed = self.shared.subscriptions.get(i);
        if subscribed.is_none_or(|s| s.load(Ordering::Relaxed) == 0) {
            return;
        }
        self.encoder.encode(record, &mut self.buf);
        let meta = PartialMetadata {
            log_time: Some(record.stamp_ns()),
        };
        self.channels[i].log_with_meta_to_sink(&self.buf, meta, sink);
    }
}

/// Overflows of a client queue the SDK reported (see [`LiveView::dropped`]).
static SDK_OVERFLOWS: AtomicU64 = AtomicU64::new(0);

/// Target of the SDK's report that a client's queue overflowed (`outbox for client … full`).
const OVERFLOW_TARGET: &str = "foxglove::websocket::connected_client::send_lossy";

/// A tracing layer counting the SDK's overflow reports, for the daemon's subscriber.
pub(crate) fn count_sdk_overflows<S>() -> impl tracing_subscriber::Layer<S>
where
    S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
{
    use tracing_subscriber::Layer as _;
    OverflowCounter.with_filter(
        tracing_subscriber::filter::Targets::new()
            .with_target(OVERFLOW_TARGET, tracing::Level::INFO),
    )
}

struct OverflowCounter;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for OverflowCounter {
    fn on_event(
        &self,
        _event: &tracing::Event<'_>,
        _ctx: tracing_subscriber::layer::Context<'_, S>,
    ) {
        SDK_OVERFLOWS.fetch_add(1, Ordering::Relaxed);
    }
}
