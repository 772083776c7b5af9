//! Reading sessions (ours or any ROS 2 MCAP bag) in log-time order.
//!
//! Two passes over the file, both streaming (memory ∝ one chunk, not the file): the first
//! reads channels and the log time of every selected message, resolves topics by type and
//! computes the log-time order; the second decodes and delivers messages in that order,
//! holding back only those that arrive ahead of their turn (a few, for our files).
//!
//! What is held back is bounded: the first pass computes the largest payload that the
//! second would hold at once, and a file needing more than [`REORDER_LIMIT_BYTES`] (e.g.
//! one written in descending log time) is refused by `open` with
//! [`RecordError::OutOfOrder`] before anything is decoded.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::sans_io::{LinearReaderOptions, MessageReadEvent, MessageReader};
use mcap::{McapError, Message};

use crate::decode::{self, CameraInput, DecodeFault, InputMessage};
use crate::error::RecordError;
use crate::msgs::JointTopic;
use crate::schema::{self, normalise_type};

/// Which topics to read. `None` = find by type (see [`SessionReader::open`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicSelection {
    /// `sensor_msgs/msg/Image` depth topic (16UC1/mono16 mm or 32FC1 m).
    pub depth: Option<String>,
    /// `sensor_msgs/msg/CameraInfo` topic.
    pub camera_info: Option<String>,
    /// Measured `sensor_msgs/msg/JointState` topic.
    pub joint_states: Option<String>,
    /// Commanded `sensor_msgs/msg/JointState` topic (default: `/ca/joint_command` if present).
    pub joint_command: Option<String>,
    /// `ca_msgs/msg/ControlPointDistances` topic.
    pub distances: Option<String>,
    /// `ca_msgs/msg/GroundTruth` topic (default: the first channel of that type).
    pub ground_truth: Option<String>,
    /// `ca_msgs/msg/Fault` topic (default: the first channel of that type).
    pub faults: Option<String>,
    /// `ca_msgs/msg/ControlState` topic (default: the first channel of that type).
    pub control_state: Option<String>,
    /// `mono8` `sensor_msgs/msg/Image` self-filter mask topic (default:
    /// `/ca/self_filter/mask`, else the first mono8 Image channel whose topic contains `mask`).
    pub mask: Option<String>,
    /// `ca_msgs/msg/SafetyState` topic (default: the first channel of that type).
    pub safety: Option<String>,
}

/// The topics actually read (after resolution by type); `None` = not in the file.
pub type ResolvedTopics = TopicSelection;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Depth,
    CameraInfo,
    Joint(JointTopic),
    Distances,
    GroundTruth,
    Fault,
    ControlState,
    Mask,
    Safety,
    /// Camera `k` ≥ 1's channel number `j` of [`crate::camera_channels`] (depth, info, mask).
    Camera(usize, usize),
}

#[derive(Debug)]
struct ChannelInfo {
    topic: String,
    type_name: String,
    first_image_encoding: Option<String>,
    /// Camera `k` ≥ 1's channel `j` of [`crate::camera_channels`], by topic and type.
    camera: Option<(usize, usize)>,
}

/// A byte source feeding mcap's sans-io reader, counting the bytes consumed.
struct Feed {
    file: File,
    reader: MessageReader,
    consumed: u64,
}

/// Largest record (or chunk, compressed or not) we accept; guards allocations against corrupt lengths.
const RECORD_LIMIT_BYTES: usize = 256 << 20;

/// Largest payload (message bytes as in the file) [`SessionReader`] holds back to deliver
/// in log-time order; decoded, that is at most about twice as much (16-bit depth becomes
/// `f32`). Our files hold back a few frames' worth.
pub const REORDER_LIMIT_BYTES: u64 = 256 << 20;

impl Feed {
    fn open(path: &Path) -> Result<Feed, RecordError> {
        let io_err = |source| RecordError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::open(path).map_err(io_err)?;
        let mut magic = [0u8; 8];
        let mut n = 0;
        while n < magic.len() {
            match file.read(&mut magic[n..]).map_err(io_err)? {
                0 => break,
                k => n += k,
            }
        }
        if n == 0 {
            return Err(RecordError::Empty {
                path: path.to_path_buf(),
            });
        }
        if magic[..n] != mcap::MAGIC[..n.min(8)] || n < 8 {
            return Err(RecordError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        // Start over so the data-section CRC covers the magic too.
        file.seek(SeekFrom::Start(0)).map_err(io_err)?;
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(RECORD_LIMIT_BYTES);
        Ok(Feed {
            file,
            reader: MessageReader::new_with_options(options),
            consumed: 0,
        })
    }

    /// The next message, an error, or `None` at a clean end.
    fn next(&mut self) -> Option<Result<Message<'static>, McapError>> {
        loop {
            match self.reader.next_event()? {
                Ok(MessageReadEvent::ReadRequest(need)) => {
                    let buf = self.reader.insert(need);
                    let n = loop {
                        match self.file.read(buf) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => return Some(Err(e.into())),
                        }
                    };
                    self.consumed += n as u64;
                    self.reader.notify_read(n);
                }
                Ok(MessageReadEvent::Message(m)) => return Some(Ok(m)),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// Iterates depth frames, camera info, joint states, distances, ground truth, faults,
/// control states and masks in log-time order
/// (ties in file order). See the crate docs for the error policy.
pub struct SessionReader {
    path: PathBuf,
    feed: Feed,
    roles: BTreeMap<u16, Role>,
    topics: ResolvedTopics,
    /// Rank (position in log-time order) of the k-th selected message in file order.
    ranks: Vec<u32>,
    seen: usize,
    next_rank: u32,
    pending: BTreeMap<u32, Result<InputMessage, RecordError>>,
    tail_error: Option<RecordError>,
    done: bool,
}

impl std::fmt::Debug for SessionReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionReader")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .field("messages", &self.ranks.len())
            .finish()
    }
}

impl SessionReader {
    /// Opens `path` (an `.mcap` file, or a rosbag2 directory holding one). Topics not given
    /// in `selection` are found by type: depth = the first `sensor_msgs/msg/Image` channel
    /// whose first message is 16UC1/mono16/32FC1 (a topic containing `depth` preferred, our
    /// mask topic excluded); camera info = a `CameraInfo` channel next to the depth topic,
    /// else the first; joint states = `/joint_states` or the first other `JointState`
    /// channel; joint command = `/ca/joint_command`; distances, ground truth, faults and
    /// control state = the first channel of their `ca_msgs` type; mask = `/ca/self_filter/mask`
    /// (else a `mono8` Image topic containing `mask`); the channels of cameras N ≥ 1
    /// ([`crate::camera_channels`], by topic and type) are delivered as
    /// [`InputMessage::Camera`]. Topics absent from the file are
    /// `None` in [`SessionReader::topics`] and simply not delivered.
    ///
    /// Errors: empty file, not MCAP, a named topic missing or of the wrong type, or a
    /// corrupt file with nothing readable. A file corrupt after some messages opens; the
    /// iterator delivers the readable prefix and then one [`RecordError::Corrupt`].
    pub fn open(path: &Path, selection: &TopicSelection) -> Result<SessionReader, RecordError> {
        Self::open_with_reorder_limit(path, selection, REORDER_LIMIT_BYTES)
    }

    /// [`SessionReader::open`] with another bound than [`REORDER_LIMIT_BYTES`] on the
    /// payload held back for reordering.
    pub fn open_with_reorder_limit(
        path: &Path,
        selection: &TopicSelection,
        limit_bytes: u64,
    ) -> Result<SessionReader, RecordError> {
        let path = resolve_bag_path(path)?;
        let (channels, messages, scan_error) = scan(&path)?;
        let (roles, topics) = resolve(&path, &channels, selection)?;
        let (selected, sizes): (Vec<u64>, Vec<u64>) = messages
            .iter()
            .filter(|(c, _, _)| roles.contains_key(c))
            .map(|&(_, t, n)| (t, n))
            .unzip();
        let tail_error = scan_error.map(|(offset, source)| RecordError::Corrupt {
            path: path.clone(),
            offset,
            messages_before: selected.len() as u64,
            source,
        });
        if selected.is_empty() {
            if let Some(e) = tail_error {
                return Err(e);
            }
        }
        let mut order: Vec<usize> = (0..selected.len()).collect();
        order.sort_by_key(|&i| selected[i]); // stable: ties keep file order
        let mut ranks = vec![0u32; selected.len()];
        for (rank, &i) in order.iter().enumerate() {
            ranks[i] = rank as u32;
        }
        let held_bytes = peak_held_bytes(&ranks, &sizes);
        if held_bytes > limit_bytes {
            return Err(RecordError::OutOfOrder {
                path,
                held_bytes,
                limit_bytes,
            });
        }
        let feed = Feed::open(&path)?;
        Ok(SessionReader {
            path,
            feed,
            roles,
            topics,
            ranks,
            seen: 0,
            next_rank: 0,
            pending: BTreeMap::new(),
            tail_error,
            done: false,
        })
    }

    /// The topics being read.
    pub fn topics(&self) -> &ResolvedTopics {
        &self.topics
    }

    /// The file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of selected messages that will be delivered (before any corruption).
    pub fn message_count(&self) -> usize {
        self.ranks.len()
    }

    fn decode(&self, role: Role, m: &Message<'_>) -> Result<InputMessage, RecordError> {
        let t = m.log_time;
        let result = match role {
            Role::Depth => decode::depth(&m.data, t).map(InputMessage::Depth),
            Role::CameraInfo => decode::camera_info(&m.data, t)
                .map(InputMessage::CameraInfo)
                .map_err(DecodeFault::Cdr),
            Role::Joint(j) => decode::joint_state(&m.data, t, j)
                .map(InputMessage::JointState)
                .map_err(DecodeFault::Cdr),
            Role::Distances => decode::distances(&m.data, t)
                .map(InputMessage::Distances)
                .map_err(DecodeFault::Cdr),
            Role::GroundTruth => decode::ground_truth(&m.data, t)
                .map(InputMessage::GroundTruth)
                .map_err(DecodeFault::Cdr),
            Role::Fault => decode::fault(&m.data, t)
                .map(InputMessage::Fault)
                .map_err(DecodeFault::Cdr),
            Role::ControlState => decode::control_state(&m.data, t)
                .map(InputMessage::ControlState)
                .map_err(DecodeFault::Cdr),
            Role::Mask => decode::mask(&m.data, t).map(InputMessage::Mask),
            Role::Safety => decode::safety(&m.data, t)
                .map(|s| InputMessage::Safety(Box::new(s)))
                .map_err(DecodeFault::Cdr),
            Role::Camera(k, j) => decode_camera(j, &m.data, t).map(|c| InputMessage::Camera(k, c)),
        };
        result.map_err(|fault| match fault {
            DecodeFault::Cdr(f) => RecordError::Decode {
                path: self.path.clone(),
                topic: m.channel.topic.clone(),
                log_time_ns: t,
                offset: f.offset,
                what: f.what,
            },
            DecodeFault::Encoding(encoding) => RecordError::UnsupportedEncoding {
                path: self.path.clone(),
                topic: m.channel.topic.clone(),
                encoding,
            },
        })
    }
}

impl Iterator for SessionReader {
    type Item = Result<InputMessage, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(item) = self.pending.remove(&self.next_rank) {
                self.next_rank += 1;
                return Some(item);
            }
            if self.done || self.seen >= self.ranks.len() {
                self.done = true;
                // Everything before the corruption was delivered; report it once.
                return self.tail_error.take().map(Err);
            }
            match self.feed.next() {
                Some(Ok(m)) => {
                    let Some(&role) = self.roles.get(&m.channel.id) else {
                        continue;
                    };
                    let rank = self.ranks[self.seen];
                    self.seen += 1;
                    let item = self.decode(role, &m);
                    self.pending.insert(rank, item);
                }
                // The first pass saw the same bytes; a change means the file changed under us.
                Some(Err(source)) => {
                    self.done = true;
                    self.pending.clear();
                    return Some(Err(RecordError::Corrupt {
                        path: self.path.clone(),
                        offset: self.feed.consumed,
                        messages_before: u64::from(self.next_rank),
                        source,
                    }));
                }
                None => {
                    self.done = true;
                    self.pending.clear();
                    return self.tail_error.take().map(Err);
                }
            }
        }
    }
}

/// Decodes channel `j` of a camera ≥ 1 ([`crate::camera_channels`] order).
fn decode_camera(j: usize, data: &[u8], t: u64) -> Result<CameraInput, DecodeFault> {
    match j {
        0 => decode::depth(data, t).map(CameraInput::Depth),
        1 => decode::camera_info(data, t)
            .map(CameraInput::Info)
            .map_err(DecodeFault::Cdr),
        _ => decode::mask(data, t).map(CameraInput::Mask),
    }
}

/// Which camera `k` ≥ 1 and which of its channels `j` ([`crate::camera_channels`]) a
/// channel with `topic` and `type_name` is, if any.
fn camera_slot(topic: &str, type_name: &str) -> Option<(usize, usize)> {
    let k = topic
        .strip_prefix("/camera_")
        .and_then(|rest| rest.split_once('/'))
        .and_then(|(k, _)| k.parse::<usize>().ok())
        .filter(|k| (1..1 << 16).contains(k))?;
    let j = crate::encoder::camera_channels(k)
        .iter()
        .position(|(t, ty)| t == topic && *ty == type_name)?;
    Some((k, j))
}

/// Camera `k` ≥ 1's channels as roles, skipping ids already given a role.
fn camera_roles(channels: &Channels, roles: &mut BTreeMap<u16, Role>) {
    for (&id, c) in channels {
        if let Some((k, j)) = c.camera {
            roles.entry(id).or_insert(Role::Camera(k, j));
        }
    }
}

/// The largest sum of payload sizes held back at once when messages arriving in file order
/// (the k-th with rank `ranks[k]` in log-time order and `sizes[k]` bytes) are delivered in
/// rank order, as [`SessionReader`]'s iterator does.
fn peak_held_bytes(ranks: &[u32], sizes: &[u64]) -> u64 {
    let mut size_of_rank = vec![0u64; ranks.len()];
    let mut arrived = vec![false; ranks.len()];
    let (mut next, mut held, mut peak) = (0usize, 0u64, 0u64);
    for (&rank, &size) in ranks.iter().zip(sizes) {
        let rank = rank as usize;
        size_of_rank[rank] = size;
        arrived[rank] = true;
        held += size;
        peak = peak.max(held);
        while arrived.get(next).copied().unwrap_or(false) {
            held -= size_of_rank[next];
            next += 1;
        }
    }
    peak
}

/// A rosbag2 directory → the single `.mcap` inside (first in name order).
fn resolve_bag_path(path: &Path) -> Result<PathBuf, RecordError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let io_err = |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(io_err)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    files.into_iter().next().ok_or_else(|| RecordError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(std::io::ErrorKind::NotFound, "no .mcap file in directory"),
    })
}

type Scan = (
    BTreeMap<u16, ChannelInfo>,
    Vec<(u16, u64, u64)>,
    Option<(u64, McapError)>,
);

/// Pass 1: channels, (channel, log time, payload bytes) of messages of interesting types,
/// first error.
fn scan(path: &Path) -> Result<Scan, RecordError> {
    let mut feed = Feed::open(path)?;
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut messages = Vec::new();
    let interesting = [
        schema::IMAGE,
        schema::CAMERA_INFO,
        schema::JOINT_STATE,
        schema::DISTANCES,
        schema::GROUND_TRUTH,
        schema::FAULT,
        schema::CONTROL_STATE,
        schema::SAFETY,
    ];
    while let Some(next) = feed.next() {
        let m = match next {
            Ok(m) => m,
            Err(e) => return Ok((channels, messages, Some((feed.consumed, e)))),
        };
        let id = m.channel.id;
        let info = channels.entry(id).or_insert_with(|| ChannelInfo {
            topic: m.channel.topic.clone(),
            type_name: m
                .channel
                .schema
                .as_ref()
                .map(|s| normalise_type(&s.name))
                .unwrap_or_default(),
            first_image_encoding: None,
            camera: None,
        });
        if info.camera.is_none() {
            info.camera = camera_slot(&info.topic, &info.type_name);
        }
        if !interesting.contains(&info.type_name.as_str()) || m.channel.message_encoding != "cdr" {
            continue;
        }
        if info.type_name == schema::IMAGE && info.first_image_encoding.is_none() {
            info.first_image_encoding = decode::image_encoding(&m.data);
        }
        messages.push((id, m.log_time, m.data.len() as u64));
    }
    Ok((channels, messages, None))
}

type Channels = BTreeMap<u16, ChannelInfo>;

fn of_type<'a>(
    channels: &'a Channels,
    type_name: &'static str,
) -> impl Iterator<Item = (&'a u16, &'a ChannelInfo)> {
    channels
        .iter()
        .filter(move |(_, c)| c.type_name == type_name)
}

/// Channels of `type_name` that are not another camera's ([`camera_slot`]): what the
/// guesses of camera 0's topics choose from.
fn of_type_camera0<'a>(
    channels: &'a Channels,
    type_name: &'static str,
) -> impl Iterator<Item = (&'a u16, &'a ChannelInfo)> {
    of_type(channels, type_name).filter(|(_, c)| c.camera.is_none())
}

/// The first channel for which `prefer` holds, else the first channel.
fn first_preferring<'a>(
    candidates: impl Iterator<Item = (&'a u16, &'a ChannelInfo)>,
    prefer: impl Fn(&ChannelInfo) -> bool,
) -> Option<u16> {
    let all: Vec<_> = candidates.collect();
    all.iter()
        .find(|(_, c)| prefer(c))
        .or(all.first())
        .map(|(&id, _)| id)
}

fn guess_depth(channels: &Channels) -> Option<u16> {
    let depth_encoded = |c: &&ChannelInfo| {
        c.topic != schema::TOPIC_MASK
            && c.first_image_encoding
                .as_deref()
                .and_then(decode::DepthEncoding::from_ros)
                .is_some()
    };
    first_preferring(
        of_type_camera0(channels, schema::IMAGE).filter(|(_, c)| depth_encoded(c)),
        |c| c.topic.contains("depth"),
    )
}

fn guess_mask(channels: &Channels) -> Option<u16> {
    let mono8 = |c: &&ChannelInfo| {
        c.topic == schema::TOPIC_MASK
            || (c.topic.contains("mask") && c.first_image_encoding.as_deref() == Some("mono8"))
    };
    first_preferring(
        of_type_camera0(channels, schema::IMAGE).filter(|(_, c)| mono8(c)),
        |c| c.topic == schema::TOPIC_MASK,
    )
}

fn guess_camera_info(channels: &Channels, depth: Option<u16>) -> Option<u16> {
    let depth_ns = depth
        .and_then(|id| channels.get(&id))
        .map(|c| parent(&c.topic));
    let all = || of_type_camera0(channels, schema::CAMERA_INFO);
    all()
        .find(|(_, c)| Some(parent(&c.topic)) == depth_ns)
        .map(|(&id, _)| id)
        .or_else(|| first_preferring(all(), |c| c.topic.contains("depth")))
}

fn resolve(
    path: &Path,
    channels: &Channels,
    sel: &TopicSelection,
) -> Result<(BTreeMap<u16, Role>, ResolvedTopics), RecordError> {
    // A topic named in the selection must exist with the right type.
    let named = |topic: &Option<String>, t: &'static str| -> Result<Option<u16>, RecordError> {
        let Some(topic) = topic else { return Ok(None) };
        of_type(channels, t)
            .find(|(_, c)| &c.topic == topic)
            .map(|(&id, _)| Some(id))
            .ok_or_else(|| RecordError::MissingTopic {
                path: path.to_path_buf(),
                topic: topic.clone(),
                expected_type: t,
            })
    };
    let depth = named(&sel.depth, schema::IMAGE)?.or_else(|| guess_depth(channels));
    let camera_info = named(&sel.camera_info, schema::CAMERA_INFO)?
        .or_else(|| guess_camera_info(channels, depth));
    let command = named(&sel.joint_command, schema::JOINT_STATE)?.or_else(|| {
        of_type(channels, schema::JOINT_STATE)
            .find(|(_, c)| c.topic == schema::TOPIC_JOINT_COMMAND)
            .map(|(&id, _)| id)
    });
    let measured = named(&sel.joint_states, schema::JOINT_STATE)?.or_else(|| {
        let others = of_type(channels, schema::JOINT_STATE).filter(|(&id, _)| Some(id) != command);
        first_preferring(others, |c| c.topic == schema::TOPIC_JOINT_STATES)
    });
    let first = |t: &'static str| of_type(channels, t).next().map(|(&id, _)| id);
    let distances = named(&sel.distances, schema::DISTANCES)?.or_else(|| first(schema::DISTANCES));
    let ground_truth =
        named(&sel.ground_truth, schema::GROUND_TRUTH)?.or_else(|| first(schema::GROUND_TRUTH));
    let faults = named(&sel.faults, schema::FAULT)?.or_else(|| first(schema::FAULT));
    let control_state =
        named(&sel.control_state, schema::CONTROL_STATE)?.or_else(|| first(schema::CONTROL_STATE));
    let safety = named(&sel.safety, schema::SAFETY)?.or_else(|| first(schema::SAFETY));
    let mask = named(&sel.mask, schema::IMAGE)?
        .or_else(|| guess_mask(channels))
        .filter(|&id| Some(id) != depth);
    let mut roles = BTreeMap::new();
    for (id, role) in [
        (depth, Role::Depth),
        (camera_info, Role::CameraInfo),
        (measured, Role::Joint(JointTopic::Measured)),
        (command, Role::Joint(JointTopic::Command)),
        (distances, Role::Distances),
        (ground_truth, Role::GroundTruth),
        (faults, Role::Fault),
        (control_state, Role::ControlState),
        (mask, Role::Mask),
        (safety, Role::Safety),
    ] {
        if let Some(id) = id {
            roles.insert(id, role);
        }
    }
    camera_roles(channels, &mut roles);
    let topic = |id: Option<u16>| id.and_then(|id| channels.get(&id)).map(|c| c.topic.clone());
    let topics = TopicSelection {
        depth: topic(depth),
        camera_info: topic(camera_info),
        joint_states: topic(measured),
        joint_command: topic(command),
        distances: topic(distances),
        ground_truth: topic(ground_truth),
        faults: topic(faults),
        control_state: topic(control_state),
        mask: topic(mask),
        safety: topic(safety),
    };
    Ok((roles, topics))
}

fn parent(topic: &str) -> &str {
    topic.rsplit_once('/').map_or("", |(p, _)| p)
}
