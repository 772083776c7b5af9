//! The DDS side on its own thread (`dds`): a ros2-client node (so the participant is in the
//! ROS 2 graph, `ros_discovery_info`), best-effort keep-last readers that copy each sample
//! once into a recycled buffer and hand it on through a bounded channel, reliable volatile
//! writers fed by bounded channels, and a `pump` the owner supplies (the node's: the command
//! ring from the control thread). Nothing here runs on the control thread.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle};
use std::time::Duration;

use crossbeam_channel::{bounded, Receiver, Sender, TrySendError};
use ros2_client::{Context, NodeName, NodeOptions};
use rustdds::no_key::{DataWriter, SimpleDataReader};
use rustdds::policy::{Durability, History, Reliability};
use rustdds::{DomainParticipant, QosPolicies, QosPolicyBuilder, TopicKind};

use crate::discovery::{effective, participant};
use crate::wire::{
    dds_topic, dds_type, Encoded, EncodedAdapter, Payload, PayloadAdapter, PayloadDecoder,
};
use crate::{Ros2Config, Ros2Error};

/// One topic of the peer.
#[derive(Debug, Clone)]
pub struct TopicSpec {
    /// ROS topic name, e.g. `/joint_states`.
    pub topic: String,
    /// ROS type name, e.g. `sensor_msgs/msg/JointState`.
    pub ros_type: String,
    /// History depth (keep last).
    pub depth: u32,
}

/// The receiving end of a reader: samples, and where their buffers go back.
#[derive(Debug)]
pub struct ReaderEnd {
    /// Received samples (bounded; a full channel drops the new sample).
    pub samples: Receiver<Payload>,
    /// Give each buffer back here once decoded.
    pub recycle: Sender<Vec<u8>>,
}

impl ReaderEnd {
    /// The newest sample waiting, older ones recycled.
    pub fn newest(&self) -> Option<Payload> {
        let mut newest = None;
        for p in self.samples.try_iter() {
            if let Some(Payload(old)) = newest.replace(p) {
                let _ = self.recycle.try_send(old);
            }
        }
        newest
    }

    /// Gives a buffer back.
    pub fn give_back(&self, p: Payload) {
        let _ = self.recycle.try_send(p.0);
    }
}

/// Called on the DDS thread every turn: may send on writer `i` with `send(i, sample)`;
/// returns whether it did any work.
pub type Pump = Box<dyn FnMut(&mut dyn FnMut(usize, Encoded)) -> bool + Send>;

/// A started peer, its reader ends (in `readers` order) and its writer inputs (in
/// `writers` order).
pub type Started = (Peer, Vec<ReaderEnd>, Vec<Sender<Encoded>>);

/// The running DDS thread.
#[derive(Debug)]
pub struct Peer {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// Domain and discovery range in effect (after the environment).
    pub domain: (u16, crate::DiscoveryRange),
}

impl Peer {
    /// Starts the participant and node `config.node_name` with `readers` and `writers` on
    /// the thread `dds`; returns the reader ends, the writer inputs and the peer.
    pub fn start(
        config: &Ros2Config,
        node_name: &str,
        readers: Vec<TopicSpec>,
        writers: Vec<TopicSpec>,
        pump: Pump,
    ) -> Result<Started, Ros2Error> {
        let domain = effective(config.domain_id, config.discovery_range, |k| {
            std::env::var(k).ok()
        })?;
        let stop = Arc::new(AtomicBool::new(false));
        let mut reader_ends = Vec::new();
        let mut reader_wiring = Vec::new();
        for spec in readers {
            let (tx, rx) = bounded::<Payload>(spec.depth.clamp(4, 64) as usize);
            let (pool_tx, pool_rx) = bounded::<Vec<u8>>(8);
            reader_ends.push(ReaderEnd {
                samples: rx,
                recycle: pool_tx,
            });
            reader_wiring.push((spec, tx, PayloadDecoder { pool: pool_rx }));
        }
        let mut writer_inputs = Vec::new();
        let mut writer_wiring = Vec::new();
        for spec in writers {
            let (tx, rx) = bounded::<Encoded>(64);
            writer_inputs.push(tx);
            writer_wiring.push((spec, rx));
        }
        let (ready_tx, ready_rx) = bounded::<Result<(), Ros2Error>>(1);
        let name = node_name.to_string();
        let stop_flag = Arc::clone(&stop);
        let thread = thread::Builder::new().name("dds".into()).spawn(move || {
            let setup = Setup::build(domain, &name, reader_wiring, writer_wiring);
            match setup {
                Ok(setup) => {
                    let _ = ready_tx.send(Ok(()));
                    setup.run(&stop_flag, pump);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            }
        })?;
        let ready = ready_rx.recv().unwrap_or_else(|_| {
            Err(Ros2Error::Create {
                what: "DDS thread",
                message: "it ended during setup".into(),
            })
        });
        let peer = Peer {
            stop,
            thread: Some(thread),
            domain,
        };
        ready?;
        Ok((peer, reader_ends, writer_inputs))
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn reader_qos(depth: u32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: i32::try_from(depth).unwrap_or(1),
        })
        .build()
}

fn writer_qos(depth: u32) -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(20),
        })
        .durability(Durability::Volatile)
        .history(History::KeepLast {
            depth: i32::try_from(depth).unwrap_or(1),
        })
        .build()
}

type Reader = (
    SimpleDataReader<Payload, PayloadAdapter>,
    Sender<Payload>,
    PayloadDecoder,
    String,
);
type Writer = (DataWriter<Encoded, EncodedAdapter>, Receiver<Encoded>);

/// The entities, owned by the DDS thread (dropped in field order: endpoints first).
struct Setup {
    readers: Vec<Reader>,
    writers: Vec<Writer>,
    _node: ros2_client::Node,
    _context: Context,
    _participant: DomainParticipant,
}

impl Setup {
    fn build(
        (domain, range): (u16, crate::DiscoveryRange),
        name: &str,
        readers: Vec<(TopicSpec, Sender<Payload>, PayloadDecoder)>,
        writers: Vec<(TopicSpec, Receiver<Encoded>)>,
    ) -> Result<Setup, Ros2Error> {
        let dp = participant(domain, range)?;
        let context = Context::from_domain_participant(dp.clone())
            .map_err(|e| Ros2Error::create("context", e))?;
        let node_name = NodeName::new("/", name).map_err(|e| Ros2Error::create("node name", e))?;
        let node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| Ros2Error::create("node", e))?;
        let subscriber = dp
            .create_subscriber(&reader_qos(1))
            .map_err(|e| Ros2Error::create("subscriber", e))?;
        let publisher = dp
            .create_publisher(&writer_qos(1))
            .map_err(|e| Ros2Error::create("publisher", e))?;
        let mut rs = Vec::new();
        for (spec, tx, decoder) in readers {
            let qos = reader_qos(spec.depth);
            let topic = dp
                .create_topic(
                    dds_topic(&spec.topic),
                    dds_type(&spec.ros_type),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| Ros2Error::create("topic", e))?;
            let reader = subscriber
                .create_simple_datareader_no_key::<Payload, PayloadAdapter>(&topic, Some(qos))
                .map_err(|e| Ros2Error::create("reader", e))?;
            rs.push((reader, tx, decoder, spec.topic));
        }
        let mut ws = Vec::new();
        for (spec, rx) in writers {
            let qos = writer_qos(spec.depth);
            let topic = dp
                .create_topic(
                    dds_topic(&spec.topic),
                    dds_type(&spec.ros_type),
                    &qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| Ros2Error::create("topic", e))?;
            let writer = publisher
                .create_datawriter_no_key::<Encoded, EncodedAdapter>(&topic, Some(qos))
                .map_err(|e| Ros2Error::create("writer", e))?;
            ws.push((writer, rx));
        }
        Ok(Setup {
            readers: rs,
            writers: ws,
            _node: node,
            _context: context,
            _participant: dp,
        })
    }

    fn run(self, stop: &AtomicBool, mut pump: Pump) {
        let mut reported = vec![false; self.readers.len()];
        while !stop.load(Ordering::Relaxed) {
            let mut busy = false;
            for (i, (reader, tx, decoder, topic)) in self.readers.iter().enumerate() {
                loop {
                    match reader.try_take_one_with(decoder.clone()) {
                        Ok(Some(change)) => {
                            busy = true;
                            if let Err(TrySendError::Full(p)) = tx.try_send(change.sample) {
                                drop(p); // the consumer is behind: this sample is lost
                            }
                        }
                        Ok(None) => break,
                        Err(e) => {
                            if !reported[i] {
                                reported[i] = true;
                                tracing::warn!(topic, "sample refused: {e:?}");
                            }
                            break;
                        }
                    }
                }
            }
            let writers = &self.writers;
            for (writer, rx) in writers {
                for sample in rx.try_iter() {
                    busy = true;
                    let _ = writer.write(sample, None);
                }
            }
            busy |= pump(&mut |i, sample| {
                if let Some((w, _)) = writers.get(i) {
                    let _ = w.write(sample, None);
                }
            });
            if !busy {
                thread::sleep(Duration::from_micros(200));
            }
        }
    }
}
