//! What producers send ([`Record`]) and its CDR encoding (on the writer thread only).

use std::borrow::Cow;

use crate::cdr::CdrWriter;

/// Which joint-state topic a [`JointStateRecord`] goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointTopic {
    /// Measured state from the robot backend, `/joint_states`.
    Measured,
    /// Command sent to the backend, `/ca/joint_command`.
    Command,
}

/// Depth frame as 16-bit millimetres (REP 118 `16UC1`), row-major, 0 = invalid.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImageRecord {
    /// Capture time, ns (injected clock); also the MCAP log time.
    pub stamp_ns: u64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// `width × height` depth samples, millimetres (planar z), 0 = invalid.
    pub mm: Vec<u16>,
}

/// Pinhole intrinsics of the depth camera (no distortion; `plumb_bob` with d = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraInfoRecord {
    /// Time, ns.
    pub stamp_ns: u64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

/// A 7-joint state; fixed-size, `Copy`, so the 1 kHz loop sends it without allocating.
/// Joint names come from [`crate::RecorderConfig::joint_names`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointStateRecord {
    /// Measured or commanded.
    pub topic: JointTopic,
    /// Time, ns.
    pub stamp_ns: u64,
    /// Joint positions, rad.
    pub position_rad: [f64; 7],
    /// Joint velocities, rad/s.
    pub velocity_rad_s: [f64; 7],
    /// Joint torques, N·m (`None` → empty `effort` field).
    pub effort_nm: Option<[f64; 7]>,
}

/// One transform `parent_from_child` (translation in metres, unit quaternion xyzw).
#[derive(Debug, Clone, PartialEq)]
pub struct TransformRecord {
    /// Parent frame id (e.g. `world`).
    pub parent_frame: Cow<'static, str>,
    /// Child frame id (e.g. `camera_depth_optical_frame`).
    pub child_frame: Cow<'static, str>,
    /// Child origin in the parent frame, m.
    pub translation_m: [f64; 3],
    /// Rotation parent_from_child as quaternion (x, y, z, w).
    pub rotation_xyzw: [f64; 4],
}

/// A `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, PartialEq)]
pub struct TfRecord {
    /// Time, ns.
    pub stamp_ns: u64,
    /// `true` → `/tf_static`, else `/tf`.
    pub is_static: bool,
    /// Transforms, all stamped with `stamp_ns`.
    pub transforms: Vec<TransformRecord>,
}

/// Marker shape (subset of `visualization_msgs/Marker` types).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MarkerKind {
    /// Sphere at `position_in_world_m`, diameters in `scale_m`.
    Sphere,
    /// Arrow from `arrow_in_world_m[0]` to `[1]` (shaft/head diameter, head length in `scale_m`).
    Arrow,
    /// Remove the marker with this namespace and id.
    Delete,
}

/// One marker in the world frame (`frame_id` = the recorder's world frame).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerRecord {
    /// Namespace (e.g. `control_points`, `repulsion`).
    pub ns: Cow<'static, str>,
    /// Id within the namespace.
    pub id: i32,
    /// Shape or delete.
    pub kind: MarkerKind,
    /// Pose position, world frame, m.
    pub position_in_world_m: [f64; 3],
    /// Pose orientation, quaternion (x, y, z, w).
    pub orientation_xyzw: [f64; 4],
    /// Scale, m (sphere: diameters; arrow: shaft diameter, head diameter, head length).
    pub scale_m: [f64; 3],
    /// Colour RGBA in 0..1.
    pub color_rgba: [f32; 4],
    /// Arrow start and end, world frame, m (used when `kind` is `Arrow`). Viewers apply
    /// the pose to these points, so keep the pose at identity for arrows.
    pub arrow_in_world_m: [[f64; 3]; 2],
    /// Lifetime, ns (0 = forever).
    pub lifetime_ns: u64,
}

/// A `visualization_msgs/MarkerArray`.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkersRecord {
    /// Time, ns.
    pub stamp_ns: u64,
    /// Markers.
    pub markers: Vec<MarkerRecord>,
}

/// One control point's result (`ca_msgs/ControlPointDistance` without the name).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlPointDistance {
    /// Minimum distance sphere surface → obstacle, m; `None` (NaN on the wire) when none.
    pub min_distance_m: Option<f64>,
    /// Closest obstacle point, world frame, m.
    pub closest_point_in_world_m: [f64; 3],
    /// Repulsive velocity, world frame, m/s.
    pub repulsive_in_world_m_s: [f64; 3],
    /// Estimated obstacle velocity, world frame, m/s (zero when unknown).
    pub obstacle_velocity_in_world_m_s: [f64; 3],
    /// Obstacle pixels within ρ.
    pub pixels_in_range: u32,
}

/// `ca_msgs/ControlPointDistances`: point `i` is named `control_point_names[i]` of the
/// recorder config (`cp<i>` beyond the list).
#[derive(Debug, Clone, PartialEq)]
pub struct DistancesRecord {
    /// Capture time of the depth frame, ns.
    pub stamp_ns: u64,
    /// One entry per control point, in config order.
    pub points: Vec<ControlPointDistance>,
}

/// `ca_msgs/GroundTruth`, distances in metres (negative = penetration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruthRecord {
    /// Time, ns.
    pub stamp_ns: u64,
    /// Robot ↔ human, m (`None` → NaN: no human).
    pub human_m: Option<f64>,
    /// Robot ↔ ball, m (`None` → NaN: no ball).
    pub ball_m: Option<f64>,
    /// Robot ↔ table top, m.
    pub table_m: f64,
    /// Robot ↔ floor, m.
    pub floor_m: f64,
    /// Any penetration this cycle.
    pub collision: bool,
}

/// `ca_msgs/Fault`: a fault becoming active or clearing.
#[derive(Debug, Clone, PartialEq)]
pub struct FaultRecord {
    /// Time, ns.
    pub stamp_ns: u64,
    /// Short machine-readable kind (e.g. `stale_depth`, `nan`, `backend`).
    pub kind: Cow<'static, str>,
    /// Human-readable detail.
    pub message: Cow<'static, str>,
    /// `true` when raised, `false` when cleared.
    pub active: bool,
}

/// Self-filter mask for one frame, recorded as `mono8` with nonzero → 255 (robot).
#[derive(Debug, Clone, PartialEq)]
pub struct MaskRecord {
    /// Capture time of the frame, ns.
    pub stamp_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width × height` bytes, nonzero = robot pixel.
    pub data: Vec<u8>,
}

/// `ca_msgs/ControlState`: the controller's state in one control cycle (`/ca/control_state`).
/// Fixed-size and `Copy`, so the 1 kHz loop sends it without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlStateRecord {
    /// Control cycle time, ns (injected clock); also the MCAP log time.
    pub stamp_ns: u64,
    /// Capture time of the depth frame whose perception result this cycle used, ns; 0 = none yet.
    pub frame_stamp_ns: u64,
    /// `true` while the arm is stopping or held because of a fault.
    pub hold: bool,
    /// Active faults, bits [`ControlStateRecord::FAULT_STALE_SENSOR`] … [`ControlStateRecord::FAULT_BACKEND`].
    pub fault_bits: u32,
    /// Repulsive velocity applied at the end effector, world frame, m/s.
    pub repulsive_ee_in_world_m_s: [f64; 3],
    /// Tool point, world frame, m.
    pub tool_in_world_m: [f64; 3],
    /// Distance of the tool point from its held (task) position, m.
    pub tool_displacement_m: f64,
    /// Joint velocities the control law asked for (input of the trajectory stage), rad/s.
    pub desired_velocity_rad_s: [f64; 7],
}

impl ControlStateRecord {
    /// `fault_bits` bit 0: no fresh depth frame within the staleness bound.
    pub const FAULT_STALE_SENSOR: u32 = 1 << 0;
    /// `fault_bits` bit 1: perception overran its budget.
    pub const FAULT_PERCEPTION_OVERRUN: u32 = 1 << 1;
    /// `fault_bits` bit 2: a NaN somewhere in the loop.
    pub const FAULT_NAN: u32 = 1 << 2;
    /// `fault_bits` bit 3: the robot backend reported a fault.
    pub const FAULT_BACKEND: u32 = 1 << 3;
}

/// Most control points one `/ca/safety` record carries (ca-control's `MAX_POINTS`).
pub const SAFETY_MAX_POINTS: usize = 32;

/// One control point's speed and separation monitoring figures (f32: a record per cycle).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointSafetyRecord {
    /// An obstacle is within ρ of the point (else the figures are written as NaN).
    pub active: bool,
    /// Separation (perceived distance), m.
    pub separation_m: f32,
    /// Protective separation distance S_p, m.
    pub protective_separation_m: f32,
    /// Largest approach speed with S_p ≤ separation, m/s.
    pub allowed_speed_m_s: f32,
    /// The point's speed toward its obstacle, m/s.
    pub approach_speed_m_s: f32,
}

/// `ca_msgs/SafetyState`: speed and separation monitoring in one control cycle
/// (`/ca/safety`). Fixed-size and `Copy`, so the 1 kHz loop sends it without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyStateRecord {
    /// Control cycle time, ns.
    pub stamp_ns: u64,
    /// [`SafetyStateRecord::OFF`] … [`SafetyStateRecord::PROTECTIVE_STOP`].
    pub state: u8,
    /// Control points in `points`.
    pub count: usize,
    /// Per control point; entries past `count` are not written.
    pub points: [PointSafetyRecord; SAFETY_MAX_POINTS],
}

impl SafetyStateRecord {
    /// `state`: monitoring off.
    pub const OFF: u8 = 0;
    /// `state`: monitoring, nothing limited.
    pub const MONITORING: u8 = 1;
    /// `state`: some approach speed capped this cycle (mode avoid).
    pub const REDUCED: u8 = 2;
    /// `state`: protective stop (mode stop).
    pub const PROTECTIVE_STOP: u8 = 3;
}

/// Everything a producer can record; owned data, moved through the channel.
// `Safety` is the largest variant (≈ 0.6 kB): fixed-size on purpose, so the control loop
// sends it without allocating (boxing it would allocate per cycle).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Record {
    /// `/camera/depth/image_raw`.
    DepthImage(DepthImageRecord),
    /// `/camera/depth/camera_info`.
    CameraInfo(CameraInfoRecord),
    /// `/joint_states` or `/ca/joint_command`.
    JointState(JointStateRecord),
    /// `/tf` or `/tf_static`.
    Tf(TfRecord),
    /// `/ca/markers`.
    Markers(MarkersRecord),
    /// `/ca/distances`.
    Distances(DistancesRecord),
    /// `/sim/ground_truth`.
    GroundTruth(GroundTruthRecord),
    /// `/ca/faults`.
    Fault(FaultRecord),
    /// `/ca/self_filter/mask`.
    Mask(MaskRecord),
    /// `/ca/control_state`.
    ControlState(ControlStateRecord),
    /// `/ca/safety`.
    Safety(SafetyStateRecord),
    /// A frame-rate record of camera `N` ≥ 1 (issue 17) on its own channels
    /// `/camera_N/...` (camera 0's records are the variants above).
    Camera(usize, CameraRecord),
}

/// What camera `N` ≥ 1 records per frame: its depth image, camera info and self-filter
/// mask, in frame id [`camera_frame_id`]`(base, N)`.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraRecord {
    /// `/camera_N/depth/image_raw`.
    Depth(DepthImageRecord),
    /// `/camera_N/depth/camera_info`.
    Info(CameraInfoRecord),
    /// `/camera_N/self_filter/mask`.
    Mask(MaskRecord),
}

impl CameraRecord {
    /// The record's time stamp, ns.
    pub fn stamp_ns(&self) -> u64 {
        match self {
            CameraRecord::Depth(r) => r.stamp_ns,
            CameraRecord::Info(r) => r.stamp_ns,
            CameraRecord::Mask(r) => r.stamp_ns,
        }
    }
}

/// The frame id of camera `k`'s images: `base` for camera 0, `base` + `_k` for the others
/// (`camera_depth_optical_frame_1`).
pub fn camera_frame_id(base: &str, k: usize) -> Cow<'_, str> {
    if k == 0 {
        Cow::Borrowed(base)
    } else {
        Cow::Owned(format!("{base}_{k}"))
    }
}

impl Record {
    /// The record's time stamp, ns, used as MCAP log and publish time.
    pub fn stamp_ns(&self) -> u64 {
        match self {
            Record::DepthImage(r) => r.stamp_ns,
            Record::CameraInfo(r) => r.stamp_ns,
            Record::JointState(r) => r.stamp_ns,
            Record::Tf(r) => r.stamp_ns,
            Record::Markers(r) => r.stamp_ns,
            Record::Distances(r) => r.stamp_ns,
            Record::GroundTruth(r) => r.stamp_ns,
            Record::Fault(r) => r.stamp_ns,
            Record::Mask(r) => r.stamp_ns,
            Record::ControlState(r) => r.stamp_ns,
            Record::Safety(r) => r.stamp_ns,
            Record::Camera(_, r) => r.stamp_ns(),
        }
    }
}

/// Frame ids and names fixed for a session (from the recorder config).
#[derive(Debug)]
pub(crate) struct Names<'a> {
    pub world_frame: &'a str,
    pub camera_frame: &'a str,
    pub joint_names: &'a [String; 7],
    pub control_point_names: &'a [String],
}

/// Encodes `image` data as `sensor_msgs/Image`.
fn image(w: &mut CdrWriter<'_>, stamp_ns: u64, frame: &str, width: u32, height: u32, mono8: bool) {
    w.header(stamp_ns, frame);
    w.u32(height);
    w.u32(width);
    w.string(if mono8 { "mono8" } else { "16UC1" });
    w.u8(0);
    w.u32(if mono8 {
        width
    } else {
        width.saturating_mul(2)
    });
}

fn nan_if_none(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

/// Serialises `record` into `buf` (cleared first) as CDR.
pub(crate) fn encode(record: &Record, names: &Names<'_>, buf: &mut Vec<u8>) {
    let mut w = CdrWriter::new(buf);
    match record {
        Record::DepthImage(r) => depth_image(&mut w, r, names.camera_frame),
        Record::Mask(r) => mask(&mut w, r, names.camera_frame),
        Record::CameraInfo(r) => camera_info(&mut w, r, names.camera_frame),
        Record::Camera(k, c) => {
            let frame = camera_frame_id(names.camera_frame, *k);
            match c {
                CameraRecord::Depth(r) => depth_image(&mut w, r, &frame),
                CameraRecord::Info(r) => camera_info(&mut w, r, &frame),
                CameraRecord::Mask(r) => mask(&mut w, r, &frame),
            }
        }
        Record::JointState(r) => {
            w.header(r.stamp_ns, "");
            w.seq_len(7);
            for n in names.joint_names {
                w.string(n);
            }
            w.f64_seq(&r.position_rad);
            w.f64_seq(&r.velocity_rad_s);
            w.f64_seq(r.effort_nm.as_ref().map_or(&[][..], |e| &e[..]));
        }
        Record::Tf(r) => {
            w.seq_len(r.transforms.len());
            for t in &r.transforms {
                w.header(r.stamp_ns, &t.parent_frame);
                w.string(&t.child_frame);
                w.f64_array(&t.translation_m);
                w.f64_array(&t.rotation_xyzw);
            }
        }
        Record::Markers(r) => {
            w.seq_len(r.markers.len());
            for m in &r.markers {
                marker(&mut w, m, r.stamp_ns, names.world_frame);
            }
        }
        Record::Distances(r) => {
            w.header(r.stamp_ns, names.world_frame);
            w.seq_len(r.points.len());
            for (i, p) in r.points.iter().enumerate() {
                match names.control_point_names.get(i) {
                    Some(n) => w.string(n),
                    None => w.string(&format!("cp{i}")),
                }
                w.f64(nan_if_none(p.min_distance_m));
                w.f64_array(&p.closest_point_in_world_m);
                w.f64_array(&p.repulsive_in_world_m_s);
                w.f64_array(&p.obstacle_velocity_in_world_m_s);
                w.u32(p.pixels_in_range);
            }
        }
        Record::GroundTruth(r) => {
            w.header(r.stamp_ns, names.world_frame);
            w.f64(nan_if_none(r.human_m));
            w.f64(nan_if_none(r.ball_m));
            w.f64(r.table_m);
            w.f64(r.floor_m);
            w.bool(r.collision);
        }
        Record::Fault(r) => {
            w.header(r.stamp_ns, "");
            w.string(&r.kind);
            w.string(&r.message);
            w.bool(r.active);
        }
        Record::ControlState(r) => {
            w.header(r.stamp_ns, names.world_frame);
            w.time(r.frame_stamp_ns);
            w.bool(r.hold);
            w.u32(r.fault_bits);
            w.f64_array(&r.repulsive_ee_in_world_m_s);
            w.f64_array(&r.tool_in_world_m);
            w.f64(r.tool_displacement_m);
            w.f64_array(&r.desired_velocity_rad_s);
        }
        Record::Safety(r) => {
            w.header(r.stamp_ns, names.world_frame);
            w.u8(r.state);
            let n = r.count.min(SAFETY_MAX_POINTS);
            w.seq_len(n);
            for (i, p) in r.points[..n].iter().enumerate() {
                match names.control_point_names.get(i) {
                    Some(name) => w.string(name),
                    None => w.string(&format!("cp{i}")),
                }
                w.bool(p.active);
                let or_nan = |v: f32| if p.active { f64::from(v) } else { f64::NAN };
                w.f64(or_nan(p.separation_m));
                w.f64(or_nan(p.protective_separation_m));
                w.f64(or_nan(p.allowed_speed_m_s));
                w.f64(or_nan(p.approach_speed_m_s));
            }
        }
    }
}

fn depth_image(w: &mut CdrWriter<'_>, r: &DepthImageRecord, frame: &str) {
    image(w, r.stamp_ns, frame, r.width, r.height, false);
    w.u16_le_as_bytes_seq(&r.mm);
}

fn mask(w: &mut CdrWriter<'_>, r: &MaskRecord, frame: &str) {
    image(w, r.stamp_ns, frame, r.width, r.height, true);
    w.binary_mask_seq(&r.data);
}

fn camera_info(w: &mut CdrWriter<'_>, r: &CameraInfoRecord, frame: &str) {
    w.header(r.stamp_ns, frame);
    w.u32(r.height);
    w.u32(r.width);
    w.string("plumb_bob");
    w.f64_seq(&[0.0; 5]);
    w.f64_array(&[r.fx, 0.0, r.cx, 0.0, r.fy, r.cy, 0.0, 0.0, 1.0]);
    w.f64_array(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    w.f64_array(&[
        r.fx, 0.0, r.cx, 0.0, 0.0, r.fy, r.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
    ]);
    w.u32(0);
    w.u32(0);
    // roi: x_offset, y_offset, height, width, do_rectify (all zero = full image).
    for _ in 0..4 {
        w.u32(0);
    }
    w.bool(false);
}

fn marker(w: &mut CdrWriter<'_>, m: &MarkerRecord, stamp_ns: u64, frame: &str) {
    let (kind, action) = match m.kind {
        MarkerKind::Sphere => (2, 0),
        MarkerKind::Arrow => (0, 0),
        MarkerKind::Delete => (2, 2),
    };
    w.header(stamp_ns, frame);
    w.string(&m.ns);
    w.i32(m.id);
    w.i32(kind);
    w.i32(action);
    w.f64_array(&m.position_in_world_m);
    w.f64_array(&m.orientation_xyzw);
    w.f64_array(&m.scale_m);
    for c in m.color_rgba {
        w.f32(c);
    }
    w.time(m.lifetime_ns);
    w.bool(false); // frame_locked
    if m.kind == MarkerKind::Arrow {
        w.seq_len(2);
        w.f64_array(&m.arrow_in_world_m[0]);
        w.f64_array(&m.arrow_in_world_m[1]);
    } else {
        w.seq_len(0);
    }
    w.seq_len(0); // colors
    w.string(""); // texture_resource
    w.header(0, ""); // texture (CompressedImage): header, format, data
    w.string("");
    w.seq_len(0);
    w.seq_len(0); // uv_coordinates
    w.string(""); // text
    w.string(""); // mesh_resource
    w.string(""); // mesh_file.filename
    w.seq_len(0); // mesh_file.data
    w.bool(false); // mesh_use_embedded_materials
}
