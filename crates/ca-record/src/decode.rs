//! Decoding of the message types the reader delivers.

use crate::cdr::{CdrFault, CdrReader};
use crate::msgs::{
    ControlPointDistance, ControlStateRecord, GroundTruthRecord, JointTopic, PointSafetyRecord,
    SafetyStateRecord, SAFETY_MAX_POINTS,
};

/// Depth encoding of an input image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthEncoding {
    /// `16UC1` (or `mono16`): unsigned millimetres, 0 = invalid.
    U16Millimetres,
    /// `32FC1`: float metres; NaN, ±inf and ≤ 0 are invalid.
    F32Metres,
}

impl DepthEncoding {
    pub(crate) fn from_ros(encoding: &str) -> Option<Self> {
        match encoding {
            "16UC1" | "mono16" => Some(Self::U16Millimetres),
            "32FC1" => Some(Self::F32Metres),
            _ => None,
        }
    }
}

/// A depth frame read from a file, converted to `f32` metres (SPEC §2, 0.0 = invalid).
///
/// `16UC1` converts as `f32::from(mm) * 1e-3`, the same expression as
/// `ca_depth::DepthFrame::from_mm_u16`, so live and replayed frames agree bit for bit.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Header stamp (capture time), ns.
    pub stamp_ns: u64,
    /// Header frame id (camera optical frame).
    pub frame_id: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// The encoding found in the file.
    pub encoding: DepthEncoding,
    /// `width × height` planar depth, metres, row-major, 0.0 = invalid.
    pub depth_m: Vec<f32>,
}

/// Camera intrinsics read from a `sensor_msgs/CameraInfo` (pinhole part of K).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfoInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Header stamp, ns.
    pub stamp_ns: u64,
    /// Header frame id.
    pub frame_id: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `K[0]`, pixels.
    pub fx: f64,
    /// `K[4]`, pixels.
    pub fy: f64,
    /// `K[2]`, pixels.
    pub cx: f64,
    /// `K[5]`, pixels.
    pub cy: f64,
    /// Distortion model name (e.g. `plumb_bob`).
    pub distortion_model: String,
    /// Distortion coefficients (we ignore them: depth is assumed rectified).
    pub d: Vec<f64>,
}

/// A `sensor_msgs/JointState` read from a file (any number of joints).
#[derive(Debug, Clone, PartialEq)]
pub struct JointStateInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Header stamp, ns.
    pub stamp_ns: u64,
    /// Measured (`/joint_states`) or command (`/ca/joint_command`) topic.
    pub role: JointTopic,
    /// Joint names.
    pub names: Vec<String>,
    /// Positions, rad.
    pub position_rad: Vec<f64>,
    /// Velocities, rad/s (may be empty).
    pub velocity_rad_s: Vec<f64>,
    /// Efforts, N·m (may be empty).
    pub effort_nm: Vec<f64>,
}

impl JointStateInput {
    /// Positions reordered to `names` (rad); `None` if a name is missing. Falls back to
    /// message order when the message has exactly 7 unnamed joints.
    pub fn positions_for(&self, names: &[String; 7]) -> Option<[f64; 7]> {
        reorder(&self.names, &self.position_rad, names)
    }

    /// Velocities reordered to `names` (rad/s); `None` if missing.
    pub fn velocities_for(&self, names: &[String; 7]) -> Option<[f64; 7]> {
        reorder(&self.names, &self.velocity_rad_s, names)
    }
}

fn reorder(have: &[String], values: &[f64], want: &[String; 7]) -> Option<[f64; 7]> {
    let mut out = [0.0; 7];
    if have.is_empty() && values.len() == 7 {
        out.copy_from_slice(values);
        return Some(out);
    }
    for (o, name) in out.iter_mut().zip(want) {
        let i = have.iter().position(|h| h == name)?;
        *o = *values.get(i)?;
    }
    Some(out)
}

/// A decoded `ca_msgs/ControlPointDistances`.
#[derive(Debug, Clone, PartialEq)]
pub struct DistancesInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Capture time of the depth frame, ns.
    pub stamp_ns: u64,
    /// Control point names, parallel to `points`.
    pub names: Vec<String>,
    /// Per control point (NaN distance on the wire → `None`).
    pub points: Vec<ControlPointDistance>,
}

/// A decoded `ca_msgs/GroundTruth` (`/sim/ground_truth`), metres, negative = penetration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruthInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Header stamp (control cycle time), ns.
    pub stamp_ns: u64,
    /// Robot ↔ human, m (NaN on the wire → `None`: no human).
    pub human_m: Option<f64>,
    /// Robot ↔ ball, m (NaN on the wire → `None`: no ball).
    pub ball_m: Option<f64>,
    /// Robot ↔ table top, m.
    pub table_m: f64,
    /// Robot ↔ floor, m.
    pub floor_m: f64,
    /// Any penetration this cycle.
    pub collision: bool,
}

impl GroundTruthInput {
    /// The record that would write this message again.
    pub fn to_record(&self) -> GroundTruthRecord {
        GroundTruthRecord {
            stamp_ns: self.stamp_ns,
            human_m: self.human_m,
            ball_m: self.ball_m,
            table_m: self.table_m,
            floor_m: self.floor_m,
            collision: self.collision,
        }
    }
}

/// A decoded `ca_msgs/Fault` (`/ca/faults`).
#[derive(Debug, Clone, PartialEq)]
pub struct FaultInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Header stamp, ns.
    pub stamp_ns: u64,
    /// Short machine-readable kind (e.g. `stale_depth`).
    pub kind: String,
    /// Human-readable detail.
    pub message: String,
    /// `true` when raised, `false` when cleared.
    pub active: bool,
}

/// A decoded `ca_msgs/ControlState` (`/ca/control_state`): the record as written, with the
/// MCAP log time it was written at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlStateInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// The message (its `stamp_ns` is the header stamp: the control cycle time, ns).
    pub state: ControlStateRecord,
}

impl ControlStateInput {
    /// The record that would write this message again.
    pub fn to_record(&self) -> ControlStateRecord {
        self.state
    }
}

/// A decoded `mono8` self-filter mask (`/ca/self_filter/mask`).
#[derive(Debug, Clone, PartialEq)]
pub struct MaskInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Header stamp (capture time of the frame), ns.
    pub stamp_ns: u64,
    /// Header frame id (camera optical frame).
    pub frame_id: String,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width × height` bytes, row-major (step removed); nonzero (255 in ours) = robot pixel.
    pub data: Vec<u8>,
}

/// One message delivered by [`crate::SessionReader`], in log-time order.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum InputMessage {
    /// A depth frame.
    Depth(DepthInput),
    /// Camera intrinsics.
    CameraInfo(CameraInfoInput),
    /// Measured or commanded joint state.
    JointState(JointStateInput),
    /// Recorded control-point distances (for replay `--check`).
    Distances(DistancesInput),
    /// Simulator ground truth (one per control cycle).
    GroundTruth(GroundTruthInput),
    /// A fault becoming active or clearing.
    Fault(FaultInput),
    /// The controller's per-cycle state.
    ControlState(ControlStateInput),
    /// A self-filter mask.
    Mask(MaskInput),
    /// Speed and separation monitoring of one control cycle (boxed: the largest by far).
    Safety(Box<SafetyInput>),
    /// A message of camera `N` ≥ 1's channels `/camera_N/...` (issue 17).
    Camera(usize, CameraInput),
}

/// What camera `N` ≥ 1 records ([`crate::camera_channels`]).
#[derive(Debug, Clone, PartialEq)]
pub enum CameraInput {
    /// `/camera_N/depth/image_raw`.
    Depth(DepthInput),
    /// `/camera_N/depth/camera_info`.
    Info(CameraInfoInput),
    /// `/camera_N/self_filter/mask`.
    Mask(MaskInput),
}

/// A decoded `ca_msgs/SafetyState` (`/ca/safety`): the record as written (values as f32;
/// at most [`SAFETY_MAX_POINTS`] points, further ones skipped) and the point names.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyInput {
    /// MCAP log time, ns.
    pub log_time_ns: u64,
    /// Point names, in order.
    pub names: Vec<String>,
    /// The record.
    pub state: SafetyStateRecord,
}

impl InputMessage {
    /// The MCAP log time, ns.
    pub fn log_time_ns(&self) -> u64 {
        match self {
            InputMessage::Depth(m) => m.log_time_ns,
            InputMessage::CameraInfo(m) => m.log_time_ns,
            InputMessage::JointState(m) => m.log_time_ns,
            InputMessage::Distances(m) => m.log_time_ns,
            InputMessage::GroundTruth(m) => m.log_time_ns,
            InputMessage::Fault(m) => m.log_time_ns,
            InputMessage::ControlState(m) => m.log_time_ns,
            InputMessage::Mask(m) => m.log_time_ns,
            InputMessage::Safety(m) => m.log_time_ns,
            InputMessage::Camera(_, CameraInput::Depth(m)) => m.log_time_ns,
            InputMessage::Camera(_, CameraInput::Info(m)) => m.log_time_ns,
            InputMessage::Camera(_, CameraInput::Mask(m)) => m.log_time_ns,
        }
    }
}

/// A decode failure that is not a CDR fault.
#[derive(Debug)]
pub(crate) enum DecodeFault {
    Cdr(CdrFault),
    Encoding(String),
}

impl From<CdrFault> for DecodeFault {
    fn from(f: CdrFault) -> Self {
        DecodeFault::Cdr(f)
    }
}

/// Reads the `encoding` field of a `sensor_msgs/Image` payload.
pub(crate) fn image_encoding(data: &[u8]) -> Option<String> {
    let mut r = CdrReader::new(data).ok()?;
    r.header().ok()?;
    r.u32().ok()?;
    r.u32().ok()?;
    r.string().ok()
}

pub(crate) fn depth(data: &[u8], log_time_ns: u64) -> Result<DepthInput, DecodeFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, frame_id) = r.header()?;
    let height = r.u32()?;
    let width = r.u32()?;
    let encoding_name = r.string()?;
    let big_endian = r.u8()? != 0;
    let step = r.u32()? as usize;
    let pixels = r.bytes_seq()?;
    let encoding =
        DepthEncoding::from_ros(&encoding_name).ok_or(DecodeFault::Encoding(encoding_name))?;
    let bpp = match encoding {
        DepthEncoding::U16Millimetres => 2,
        DepthEncoding::F32Metres => 4,
    };
    let (w, h) = (width as usize, height as usize);
    let too_short = CdrFault {
        offset: data.len(),
        what: "image data of height × step bytes",
    };
    if step < w.saturating_mul(bpp) || pixels.len() < step.saturating_mul(h) {
        return Err(too_short.into());
    }
    let mut depth_m = Vec::with_capacity(w * h);
    for row in pixels.chunks_exact(step.max(1)).take(h) {
        for px in row[..w * bpp].chunks_exact(bpp) {
            depth_m.push(match encoding {
                DepthEncoding::U16Millimetres => {
                    let b = [px[0], px[1]];
                    let mm = if big_endian {
                        u16::from_be_bytes(b)
                    } else {
                        u16::from_le_bytes(b)
                    };
                    f32::from(mm) * 1e-3
                }
                DepthEncoding::F32Metres => {
                    let b = [px[0], px[1], px[2], px[3]];
                    let m = if big_endian {
                        f32::from_be_bytes(b)
                    } else {
                        f32::from_le_bytes(b)
                    };
                    if m.is_finite() && m > 0.0 {
                        m
                    } else {
                        0.0
                    }
                }
            });
        }
    }
    if depth_m.len() != w * h {
        return Err(too_short.into());
    }
    Ok(DepthInput {
        log_time_ns,
        stamp_ns,
        frame_id,
        width,
        height,
        encoding,
        depth_m,
    })
}

pub(crate) fn camera_info(data: &[u8], log_time_ns: u64) -> Result<CameraInfoInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, frame_id) = r.header()?;
    let height = r.u32()?;
    let width = r.u32()?;
    let distortion_model = r.string()?;
    let d = r.f64_seq()?;
    let k: [f64; 9] = r.f64_array()?;
    Ok(CameraInfoInput {
        log_time_ns,
        stamp_ns,
        frame_id,
        width,
        height,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        distortion_model,
        d,
    })
}

pub(crate) fn joint_state(
    data: &[u8],
    log_time_ns: u64,
    role: JointTopic,
) -> Result<JointStateInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, _) = r.header()?;
    let n = r.seq_len(4)?;
    let names = (0..n).map(|_| r.string()).collect::<Result<Vec<_>, _>>()?;
    let position_rad = r.f64_seq()?;
    let velocity_rad_s = r.f64_seq()?;
    let effort_nm = r.f64_seq()?;
    Ok(JointStateInput {
        log_time_ns,
        stamp_ns,
        role,
        names,
        position_rad,
        velocity_rad_s,
        effort_nm,
    })
}

pub(crate) fn distances(data: &[u8], log_time_ns: u64) -> Result<DistancesInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, _) = r.header()?;
    let n = r.seq_len(4 + 8 * 10 + 4)?;
    let mut names = Vec::with_capacity(n);
    let mut points = Vec::with_capacity(n);
    for _ in 0..n {
        names.push(r.string()?);
        let min = r.f64()?;
        points.push(ControlPointDistance {
            min_distance_m: (!min.is_nan()).then_some(min),
            closest_point_in_world_m: r.f64_array()?,
            repulsive_in_world_m_s: r.f64_array()?,
            obstacle_velocity_in_world_m_s: r.f64_array()?,
            pixels_in_range: r.u32()?,
        });
    }
    Ok(DistancesInput {
        log_time_ns,
        stamp_ns,
        names,
        points,
    })
}

fn none_if_nan(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

pub(crate) fn ground_truth(data: &[u8], log_time_ns: u64) -> Result<GroundTruthInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, _) = r.header()?;
    Ok(GroundTruthInput {
        log_time_ns,
        stamp_ns,
        human_m: none_if_nan(r.f64()?),
        ball_m: none_if_nan(r.f64()?),
        table_m: r.f64()?,
        floor_m: r.f64()?,
        collision: r.u8()? != 0,
    })
}

pub(crate) fn fault(data: &[u8], log_time_ns: u64) -> Result<FaultInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, _) = r.header()?;
    Ok(FaultInput {
        log_time_ns,
        stamp_ns,
        kind: r.string()?,
        message: r.string()?,
        active: r.u8()? != 0,
    })
}

pub(crate) fn control_state(data: &[u8], log_time_ns: u64) -> Result<ControlStateInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, _) = r.header()?;
    let state = ControlStateRecord {
        stamp_ns,
        frame_stamp_ns: r.time()?,
        hold: r.u8()? != 0,
        fault_bits: r.u32()?,
        repulsive_ee_in_world_m_s: r.f64_array()?,
        tool_in_world_m: r.f64_array()?,
        tool_displacement_m: r.f64()?,
        desired_velocity_rad_s: r.f64_array()?,
    };
    Ok(ControlStateInput { log_time_ns, state })
}

pub(crate) fn safety(data: &[u8], log_time_ns: u64) -> Result<SafetyInput, CdrFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, _) = r.header()?;
    let mut state = SafetyStateRecord {
        stamp_ns,
        state: r.u8()?,
        ..Default::default()
    };
    let n = r.seq_len(4 + 1 + 8 * 4)?;
    let mut names = Vec::with_capacity(n.min(SAFETY_MAX_POINTS));
    for i in 0..n {
        let name = r.string()?;
        let active = r.u8()? != 0;
        let mut v = [0.0f32; 4];
        for x in &mut v {
            *x = r.f64()? as f32;
        }
        if i < SAFETY_MAX_POINTS {
            names.push(name);
            state.points[i] = PointSafetyRecord {
                active,
                separation_m: v[0],
                protective_separation_m: v[1],
                allowed_speed_m_s: v[2],
                approach_speed_m_s: v[3],
            };
        }
    }
    state.count = n.min(SAFETY_MAX_POINTS);
    Ok(SafetyInput {
        log_time_ns,
        names,
        state,
    })
}

pub(crate) fn mask(data: &[u8], log_time_ns: u64) -> Result<MaskInput, DecodeFault> {
    let mut r = CdrReader::new(data)?;
    let (stamp_ns, frame_id) = r.header()?;
    let height = r.u32()?;
    let width = r.u32()?;
    let encoding = r.string()?;
    let _big_endian = r.u8()?;
    let step = r.u32()? as usize;
    let pixels = r.bytes_seq()?;
    if encoding != "mono8" && encoding != "8UC1" {
        return Err(DecodeFault::Encoding(encoding));
    }
    let (w, h) = (width as usize, height as usize);
    if step < w || pixels.len() < step.saturating_mul(h) {
        return Err(CdrFault {
            offset: data.len(),
            what: "mask data of height × step bytes",
        }
        .into());
    }
    let mut out = Vec::with_capacity(w * h);
    for row in pixels.chunks_exact(step.max(1)).take(h) {
        out.extend_from_slice(&row[..w]);
    }
    Ok(MaskInput {
        log_time_ns,
        stamp_ns,
        frame_id,
        width,
        height,
        data: out,
    })
}
