//! One streaming pass over a recording: the time series the pictures need, plus the depth
//! frame (and mask and distances) of the closest perceived approach. Memory: the series
//! (a few numbers per control cycle) and at most a handful of frames.

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use ca_record::{
    CameraInfoInput, DepthInput, DistancesInput, InputMessage, JointTopic, MaskInput, RecordError,
    SessionReader, TopicSelection,
};

/// Frames kept while waiting for their distances (same capture stamp, log-time order).
const RECENT_FRAMES: usize = 4;

/// One recorded joint state, reordered to the model's joint names.
#[derive(Debug, Clone, Copy)]
pub struct JointSample {
    /// Session time, s.
    pub t_s: f64,
    /// Positions, rad.
    pub position_rad: [f64; 7],
    /// Velocities, rad/s (NaN when the message had none).
    pub velocity_rad_s: [f64; 7],
}

/// One control cycle's recorded state.
#[derive(Debug, Clone, Copy)]
pub struct ControlSample {
    /// Session time, s.
    pub t_s: f64,
    /// ‖repulsive velocity at the end effector‖, m/s.
    pub repulsive_speed_m_s: f64,
    /// Tool distance from its held position, m.
    pub tool_displacement_m: f64,
    /// Arm stopping/held because of a fault.
    pub hold: bool,
    /// Active fault bits (`ControlStateRecord::FAULT_*`).
    pub fault_bits: u32,
}

/// One recorded cycle of speed and separation monitoring: the control point closest to its
/// limit (smallest separation − S_p among the points with an obstacle within ρ).
#[derive(Debug, Clone, Copy)]
pub struct SafetySample {
    /// Session time, s.
    pub t_s: f64,
    /// `/ca/safety.state` (0 off, 1 monitoring, 2 reduced, 3 protective stop).
    pub state: u8,
    /// That point's separation, m (NaN: no point has an obstacle within ρ).
    pub separation_m: f64,
    /// That point's S_p, m (NaN likewise).
    pub protective_m: f64,
}

/// The depth frame shown in `closest.png`, with what perception made of it.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Session time of the capture, s.
    pub t_s: f64,
    /// The frame (f32 metres, 0 = invalid).
    pub depth: DepthInput,
    /// The self-filter mask of the same frame, if recorded.
    pub mask: Option<MaskInput>,
    /// The distances of the same frame.
    pub distances: Option<DistancesInput>,
    /// The minimum perceived distance in this frame, m (None: nothing within ρ).
    pub min_distance_m: Option<f64>,
}

/// Everything read from the file.
#[derive(Debug, Default)]
pub struct SessionData {
    /// Log time taken as t = 0, ns.
    pub t0_ns: u64,
    /// Last log time, s after t0.
    pub end_s: f64,
    /// Depth frames.
    pub frames: u64,
    /// Recorded control cycles (joint commands or control states, whichever is more).
    pub cycles: u64,
    /// (t s, min perceived control-point distance m; NaN = nothing within ρ), per frame.
    pub perceived: Vec<(f64, f64)>,
    /// (t s, ground-truth robot–obstacle distance m = min(human, ball); NaN = none).
    pub truth: Vec<(f64, f64)>,
    /// Times of control cycles in collision (ground truth), s.
    pub collision_times: Vec<f64>,
    /// Collision events (rising edges of the ground-truth collision flag).
    pub collision_events: u64,
    /// Per control cycle.
    pub control: Vec<ControlSample>,
    /// `/joint_states`.
    pub measured: Vec<JointSample>,
    /// `/ca/joint_command`.
    pub command: Vec<JointSample>,
    /// Fault raises by kind (from `/ca/faults`).
    pub faults_raised: BTreeMap<String, u64>,
    /// Fault intervals (kind, start s, end s), from `/ca/faults`.
    pub fault_intervals: Vec<(String, f64, f64)>,
    /// The first camera info.
    pub camera: Option<CameraInfoInput>,
    /// The frame at the closest perceived approach, else the last frame.
    pub closest: Option<Snapshot>,
    /// `/ca/safety`, per recorded cycle (empty without SSM).
    pub safety: Vec<SafetySample>,
    /// Things the reader of the report should know (truncation, missing topics, …).
    pub warnings: Vec<String>,
}

/// Reads `path` in one pass; joint vectors are reordered to `joint_names`.
pub fn read(path: &Path, joint_names: &[String; 7]) -> Result<SessionData> {
    let reader = SessionReader::open(path, &TopicSelection::default())
        .with_context(|| format!("cannot read {}", path.display()))?;
    let topics = reader.topics().clone();
    let total = reader.message_count();
    let mut acc = Accumulator::new(joint_names);
    let mut progress = Instant::now();
    let mut bad_messages = 0u64;
    for (i, item) in reader.enumerate() {
        match item {
            Ok(m) => acc.add(m),
            Err(e @ RecordError::Corrupt { .. }) => {
                acc.data.warnings.push(format!(
                    "the file is truncated or corrupt; this report covers the readable part ({e})"
                ));
                break;
            }
            Err(e) => {
                bad_messages += 1;
                if bad_messages == 1 {
                    tracing::warn!("skipping an undecodable message: {e}");
                }
            }
        }
        if progress.elapsed() > Duration::from_secs(2) {
            progress = Instant::now();
            eprintln!("report: read {} of {total} messages", i + 1);
        }
    }
    if bad_messages > 0 {
        acc.data.warnings.push(format!(
            "{bad_messages} messages could not be decoded and were skipped"
        ));
    }
    for (what, topic) in [
        (
            "control state (repulsion, tool displacement)",
            &topics.control_state,
        ),
        ("ground truth", &topics.ground_truth),
        ("distances", &topics.distances),
        ("self-filter mask", &topics.mask),
    ] {
        if topic.is_none() {
            acc.data
                .warnings
                .push(format!("no {what} in the recording"));
        }
    }
    let data = acc.finish();
    if data.frames == 0 {
        anyhow::bail!("{}: no depth frames in the recording", path.display());
    }
    Ok(data)
}

struct Accumulator<'a> {
    joint_names: &'a [String; 7],
    data: SessionData,
    started: bool,
    recent_depth: VecDeque<DepthInput>,
    recent_mask: VecDeque<MaskInput>,
    best_m: f64,
    last_distances: Option<DistancesInput>,
    in_collision: bool,
    open_faults: BTreeMap<String, f64>,
    commands: u64,
    states: u64,
}

impl<'a> Accumulator<'a> {
    fn new(joint_names: &'a [String; 7]) -> Self {
        Self {
            joint_names,
            data: SessionData::default(),
            started: false,
            recent_depth: VecDeque::new(),
            recent_mask: VecDeque::new(),
            best_m: f64::INFINITY,
            last_distances: None,
            in_collision: false,
            open_faults: BTreeMap::new(),
            commands: 0,
            states: 0,
        }
    }

    fn t(&mut self, log_time_ns: u64) -> f64 {
        if !self.started {
            self.started = true;
            self.data.t0_ns = log_time_ns;
        }
        let t = log_time_ns.saturating_sub(self.data.t0_ns) as f64 * 1e-9;
        self.data.end_s = self.data.end_s.max(t);
        t
    }

    fn add(&mut self, message: InputMessage) {
        let t = self.t(message.log_time_ns());
        match message {
            InputMessage::Depth(d) => {
                self.data.frames += 1;
                push_bounded(&mut self.recent_depth, d);
            }
            InputMessage::Mask(m) => push_bounded(&mut self.recent_mask, m),
            InputMessage::CameraInfo(c) => {
                self.data.camera.get_or_insert(c);
            }
            InputMessage::Distances(d) => self.distances(t, d),
            InputMessage::GroundTruth(g) => {
                let d = [g.human_m, g.ball_m]
                    .into_iter()
                    .flatten()
                    .fold(f64::NAN, f64::min);
                self.data.truth.push((t, d));
                if g.collision {
                    self.data.collision_times.push(t);
                    if !self.in_collision {
                        self.data.collision_events += 1;
                    }
                }
                self.in_collision = g.collision;
            }
            InputMessage::ControlState(c) => {
                self.states += 1;
                let (c, r) = (&c.state, c.state.repulsive_ee_in_world_m_s);
                self.data.control.push(ControlSample {
                    t_s: t,
                    repulsive_speed_m_s: (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt(),
                    tool_displacement_m: c.tool_displacement_m,
                    hold: c.hold,
                    fault_bits: c.fault_bits,
                });
            }
            InputMessage::Safety(s) => {
                let r = &s.state;
                let critical = r.points[..r.count.min(r.points.len())]
                    .iter()
                    .filter(|p| p.active)
                    .min_by(|a, b| {
                        let margin = |p: &ca_record::PointSafetyRecord| {
                            p.separation_m - p.protective_separation_m
                        };
                        margin(a).total_cmp(&margin(b))
                    });
                self.data.safety.push(SafetySample {
                    t_s: t,
                    state: r.state,
                    separation_m: critical.map_or(f64::NAN, |p| f64::from(p.separation_m)),
                    protective_m: critical
                        .map_or(f64::NAN, |p| f64::from(p.protective_separation_m)),
                });
            }
            InputMessage::Fault(f) => {
                if f.active {
                    *self.data.faults_raised.entry(f.kind.clone()).or_insert(0) += 1;
                    self.open_faults.entry(f.kind).or_insert(t);
                } else if let Some(start) = self.open_faults.remove(&f.kind) {
                    self.data.fault_intervals.push((f.kind, start, t));
                }
            }
            InputMessage::JointState(j) => {
                let Some(position_rad) = j.positions_for(self.joint_names) else {
                    return;
                };
                let velocity_rad_s = j.velocities_for(self.joint_names).unwrap_or([f64::NAN; 7]);
                let sample = JointSample {
                    t_s: t,
                    position_rad,
                    velocity_rad_s,
                };
                match j.role {
                    JointTopic::Measured => self.data.measured.push(sample),
                    JointTopic::Command => {
                        self.commands += 1;
                        self.data.command.push(sample);
                    }
                }
            }
            _ => {}
        }
    }

    fn distances(&mut self, t: f64, d: DistancesInput) {
        let min = d
            .points
            .iter()
            .filter_map(|p| p.min_distance_m)
            .fold(f64::NAN, f64::min);
        self.data.perceived.push((t, min));
        if min < self.best_m {
            if let Some(snapshot) = self.snapshot(&d, Some(min)) {
                self.best_m = min;
                self.data.closest = Some(snapshot);
            }
        }
        self.last_distances = Some(d);
    }

    /// Takes the depth frame (and mask) with the capture stamp of `d` out of the recent ones.
    fn snapshot(&mut self, d: &DistancesInput, min: Option<f64>) -> Option<Snapshot> {
        let i = self
            .recent_depth
            .iter()
            .position(|f| f.stamp_ns == d.stamp_ns)?;
        let depth = self.recent_depth.remove(i)?;
        let mask = self
            .recent_mask
            .iter()
            .position(|m| m.stamp_ns == d.stamp_ns)
            .and_then(|i| self.recent_mask.remove(i));
        Some(Snapshot {
            t_s: depth.stamp_ns.saturating_sub(self.data.t0_ns) as f64 * 1e-9,
            depth,
            mask,
            distances: Some(d.clone()),
            min_distance_m: min,
        })
    }

    fn finish(mut self) -> SessionData {
        if self.data.closest.is_none() {
            // Nothing within ρ in any frame: show the last frame.
            if let Some(d) = self.last_distances.take() {
                self.data.closest = self.snapshot(&d, None);
            }
            if self.data.closest.is_none() {
                self.data.closest = self.recent_depth.pop_back().map(|depth| Snapshot {
                    t_s: depth.stamp_ns.saturating_sub(self.data.t0_ns) as f64 * 1e-9,
                    mask: None,
                    distances: None,
                    min_distance_m: None,
                    depth,
                });
            }
        }
        let end = self.data.end_s;
        for (kind, start) in std::mem::take(&mut self.open_faults) {
            self.data.fault_intervals.push((kind, start, end));
        }
        self.data.cycles = self.commands.max(self.states);
        self.data
    }
}

fn push_bounded<T>(queue: &mut VecDeque<T>, item: T) {
    if queue.len() == RECENT_FRAMES {
        queue.pop_front();
    }
    queue.push_back(item);
}
