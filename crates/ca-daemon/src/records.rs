//! Building the recorded messages of SPEC §8 from perception results, ground truth and the
//! session set-up: the MCAP recorder as the controller's [`RecordSink`]. Frame-rate records
//! (depth, mask, markers, distances) are built on the perception side; per-cycle records are
//! fixed-size, from the core's [`CycleRecord`].

use std::borrow::Cow;
use std::cell::{Cell, RefCell};

use ca_control::{CapturedFrame, CycleRecord, FaultEvent, RecordSink};
use ca_control::{Perception, PerceptionResult};
use ca_depth::CameraIntrinsics;
use ca_record::{
    CameraInfoRecord, CameraRecord, ControlPointDistance, ControlStateRecord, DepthImageRecord,
    DistancesRecord, FaultRecord, GroundTruthRecord, JointStateRecord, JointTopic, MarkerKind,
    MarkerRecord, MarkersRecord, MaskRecord, Record, RecordSender, RingSender, TfRecord,
    TransformRecord,
};
use ca_sim::GroundTruthSample;
use nalgebra::{Isometry3, Point3};

/// Where producers put records: the recorder's sender, blocking in lockstep (nothing may be
/// dropped there, or two runs would not record the same bytes) and never blocking in
/// realtime (a full queue drops and counts). The realtime control thread gets its own
/// wait-free rings ([`Sink::ring`]): `try_send` on the shared channel can take a lock and
/// wake the writer thread, and that channel is shared with the normal-priority perception
/// thread.
#[derive(Debug)]
pub struct Sink {
    sender: RecordSender,
    mode: Mode,
    intrinsics: CameraIntrinsics,
    /// Intrinsics of cameras 1, 2, … (issue 17): their frames go to `/camera_N/...`.
    extra: Vec<CameraIntrinsics>,
}

#[derive(Debug)]
enum Mode {
    Blocking,
    Dropping,
    /// This producer's own ring (its capacity, for clones) and the records that could not
    /// be handed to it.
    Ring(RefCell<RingSender>, usize, Cell<u64>),
}

impl Clone for Sink {
    /// A channel sink is shared; a ring sink's clone is a new producer with a new ring.
    fn clone(&self) -> Self {
        match &self.mode {
            Mode::Ring(_, capacity, _) => self.ring(*capacity),
            Mode::Blocking | Mode::Dropping => Self {
                sender: self.sender.clone(),
                intrinsics: self.intrinsics,
                extra: self.extra.clone(),
                mode: if matches!(self.mode, Mode::Blocking) {
                    Mode::Blocking
                } else {
                    Mode::Dropping
                },
            },
        }
    }
}

impl Sink {
    /// A sink on `sender` for frames of a camera with `intrinsics`.
    pub fn new(sender: RecordSender, blocking: bool, intrinsics: CameraIntrinsics) -> Self {
        let mode = if blocking {
            Mode::Blocking
        } else {
            Mode::Dropping
        };
        Self {
            sender,
            mode,
            intrinsics,
            extra: Vec::new(),
        }
    }

    /// This sink recording the frames of cameras 1, 2, … with `extra` intrinsics too
    /// (their channels must be registered: `RecorderConfig::extra_cameras`).
    pub fn with_extra_cameras(mut self, extra: Vec<CameraIntrinsics>) -> Self {
        self.extra = extra;
        self
    }

    /// A sink with its own wait-free ring of `capacity` records to the same recorder, for
    /// one producer on a real-time thread (set-up time only: it allocates the ring).
    pub fn ring(&self, capacity: usize) -> Self {
        Self {
            sender: self.sender.clone(),
            intrinsics: self.intrinsics,
            extra: self.extra.clone(),
            mode: Mode::Ring(
                RefCell::new(self.sender.ring_sender(capacity)),
                capacity,
                Cell::new(0),
            ),
        }
    }

    /// Sends one record.
    pub fn send(&self, record: Record) {
        match &self.mode {
            Mode::Blocking => {
                self.sender.send_blocking(record);
            }
            Mode::Dropping => {
                self.sender.try_send(record);
            }
            Mode::Ring(ring, _, unsent) => match ring.try_borrow_mut() {
                Ok(mut ring) => {
                    ring.try_send(record);
                }
                // Unreachable (no re-entrant sends), but never silent.
                Err(_) => unsent.set(unsent.get() + 1),
            },
        }
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        let unsent = match &self.mode {
            Mode::Ring(_, _, unsent) => unsent.get(),
            Mode::Blocking | Mode::Dropping => 0,
        };
        self.sender.dropped() + unsent
    }
}

impl RecordSink for Sink {
    /// `/joint_states`, `/ca/joint_command` and `/ca/control_state` of one cycle.
    fn cycle(&mut self, c: &CycleRecord) {
        cycle_records(c, |r| self.send(r));
    }

    /// `/ca/faults`.
    fn fault(&mut self, e: &FaultEvent) {
        self.send(fault_record(e));
    }

    fn frame(&mut self, frame: &CapturedFrame, perception: &Perception, result: &PerceptionResult) {
        let intrinsics = self.intrinsics;
        frame_records(&intrinsics, &frame.mm, perception, result, |r| self.send(r));
    }

    /// Camera 0: [`RecordSink::frame`]; camera `k` ≥ 1: its depth image, camera info and
    /// mask on `/camera_k/...`, and the result's distances, markers and `/tf`.
    fn camera_frame(
        &mut self,
        k: usize,
        frame: &CapturedFrame,
        perception: &Perception,
        result: &PerceptionResult,
    ) {
        if k == 0 {
            return self.frame(frame, perception, result);
        }
        let Some(intrinsics) = self.extra.get(k - 1).copied() else {
            return;
        };
        camera_frame_records(k, &intrinsics, &frame.mm, perception, result, |r| {
            self.send(r);
        });
    }

    /// `/ca/safety`.
    fn safety(&mut self, s: &ca_control::SafetyRecord) {
        let mut r = ca_record::SafetyStateRecord {
            stamp_ns: s.stamp_ns,
            state: s.state.code(),
            count: s.count.min(ca_record::SAFETY_MAX_POINTS),
            ..Default::default()
        };
        for (slot, p) in r
            .points
            .iter_mut()
            .zip(&s.points[..s.count.min(s.points.len())])
        {
            *slot = ca_record::PointSafetyRecord {
                active: p.active,
                separation_m: p.separation_m as f32,
                protective_separation_m: p.protective_separation_m as f32,
                allowed_speed_m_s: p.allowed_speed_m_s as f32,
                approach_speed_m_s: p.approach_speed_m_s as f32,
            };
        }
        self.send(Record::Safety(r));
    }
}

/// The records of one control cycle: `/joint_states`, `/ca/joint_command` and
/// `/ca/control_state`, handed to `out` (fixed-size: nothing allocated).
pub fn cycle_records(c: &CycleRecord, mut out: impl FnMut(Record)) {
    out(Record::JointState(JointStateRecord {
        topic: JointTopic::Measured,
        stamp_ns: c.stamp_ns,
        position_rad: c.q_measured_rad,
        velocity_rad_s: [0.0; 7],
        effort_nm: None,
    }));
    out(Record::JointState(JointStateRecord {
        topic: JointTopic::Command,
        stamp_ns: c.stamp_ns,
        position_rad: c.command.position_rad,
        velocity_rad_s: c.command.velocity_rad_s,
        effort_nm: None,
    }));
    let (r, tool) = (&c.repulsive_ee_in_world_m_s, &c.tool_in_world);
    out(Record::ControlState(ControlStateRecord {
        stamp_ns: c.stamp_ns,
        frame_stamp_ns: c.frame_stamp_ns,
        hold: c.hold,
        fault_bits: c.fault_bits,
        repulsive_ee_in_world_m_s: [r.x, r.y, r.z],
        tool_in_world_m: [tool.x, tool.y, tool.z],
        tool_displacement_m: c.tool_displacement_m,
        desired_velocity_rad_s: c.desired_velocity_rad_s,
    }));
}

/// The `/ca/faults` record of a fault edge.
pub fn fault_record(e: &FaultEvent) -> Record {
    Record::Fault(FaultRecord {
        stamp_ns: e.t_ns,
        kind: e.edge.kind.name().into(),
        message: e.why.into(),
        active: e.edge.active,
    })
}

/// Length of a repulsive arrow per m/s of repulsive speed, metres.
const ARROW_M_PER_M_S: f64 = 0.5;

/// `/tf_static` world → camera and `/camera/depth/camera_info`, once at the start.
pub fn send_static(
    rec: &Sink,
    world_from_camera: &Isometry3<f64>,
    camera_frame: &'static str,
    intrinsics: &ca_depth::CameraIntrinsics,
) {
    for r in static_records(world_from_camera, camera_frame, intrinsics) {
        rec.send(r);
    }
}

/// The session's static records: `/tf_static` world → camera and the camera info.
pub fn static_records(
    world_from_camera: &Isometry3<f64>,
    camera_frame: &'static str,
    intrinsics: &ca_depth::CameraIntrinsics,
) -> [Record; 2] {
    let t = world_from_camera.translation.vector;
    let q = world_from_camera.rotation;
    let tf = Record::Tf(TfRecord {
        stamp_ns: 0,
        is_static: true,
        transforms: vec![TransformRecord {
            parent_frame: Cow::Borrowed("world"),
            child_frame: Cow::Borrowed(camera_frame),
            translation_m: [t.x, t.y, t.z],
            rotation_xyzw: [q.i, q.j, q.k, q.w],
        }],
    });
    [tf, camera_info(0, intrinsics)]
}

/// `/tf_static` world → camera `k` (frame [`ca_record::camera_frame_id`]) for the cameras
/// 1, 2, … of `extra` (their poses and intrinsics), and each one's camera info, once at
/// the start.
pub fn send_extra_static(
    rec: &Sink,
    extra: &[(Isometry3<f64>, CameraIntrinsics)],
    camera_frame: &'static str,
) {
    for r in extra_static_records(extra, camera_frame) {
        rec.send(r);
    }
}

/// The static records of the cameras 1, 2, … of `extra` ([`send_extra_static`]): one
/// `/tf_static` record with every camera's mount, then each camera's info (none without
/// extra cameras).
pub fn extra_static_records(
    extra: &[(Isometry3<f64>, CameraIntrinsics)],
    camera_frame: &'static str,
) -> Vec<Record> {
    if extra.is_empty() {
        return Vec::new();
    }
    let transforms = extra
        .iter()
        .enumerate()
        .map(|(i, (pose, _))| {
            let (t, q) = (pose.translation.vector, pose.rotation);
            TransformRecord {
                parent_frame: Cow::Borrowed("world"),
                child_frame: Cow::Owned(ca_record::camera_frame_id(camera_frame, i + 1).into()),
                translation_m: [t.x, t.y, t.z],
                rotation_xyzw: [q.i, q.j, q.k, q.w],
            }
        })
        .collect();
    let tf = Record::Tf(TfRecord {
        stamp_ns: 0,
        is_static: true,
        transforms,
    });
    let infos = extra
        .iter()
        .enumerate()
        .map(|(i, (_, k))| camera_record(i + 1, CameraRecord::Info(camera_info_of(0, k))));
    std::iter::once(tf).chain(infos).collect()
}

fn camera_record(k: usize, r: CameraRecord) -> Record {
    Record::Camera(k, r)
}

fn camera_info_of(stamp_ns: u64, k: &CameraIntrinsics) -> CameraInfoRecord {
    CameraInfoRecord {
        stamp_ns,
        width: k.width,
        height: k.height,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
    }
}

/// The frame-rate records of camera `k` ≥ 1's processed frame: its depth image, camera
/// info and self-filter mask on `/camera_k/...`, and, as for camera 0, the (fused) result's
/// distances, markers and `/tf`.
pub fn camera_frame_records(
    k: usize,
    intrinsics: &CameraIntrinsics,
    mm: &[u16],
    perception: &Perception,
    result: &PerceptionResult,
    mut out: impl FnMut(Record),
) {
    let (width, height, stamp_ns) = (intrinsics.width, intrinsics.height, result.stamp_ns);
    let depth = DepthImageRecord {
        stamp_ns,
        width,
        height,
        mm: mm.to_vec(),
    };
    out(camera_record(k, CameraRecord::Depth(depth)));
    out(camera_record(
        k,
        CameraRecord::Info(camera_info_of(stamp_ns, intrinsics)),
    ));
    let mask = MaskRecord {
        stamp_ns,
        width,
        height,
        data: perception
            .camera_mask(k)
            .iter()
            .map(|m| u8::from(*m == 1))
            .collect(),
    };
    out(camera_record(k, CameraRecord::Mask(mask)));
    out(Record::Distances(distances(result)));
    out(Record::Markers(markers(
        result,
        perception.spheres_in_world(),
    )));
    out(link_tf(perception, stamp_ns));
}

/// A camera-info record.
pub fn camera_info(stamp_ns: u64, k: &ca_depth::CameraIntrinsics) -> Record {
    Record::CameraInfo(CameraInfoRecord {
        stamp_ns,
        width: k.width,
        height: k.height,
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
    })
}

/// The frame-rate records of one processed frame: depth image, camera info, self-filter mask,
/// distances, markers (control spheres coloured by distance, repulsive arrows) and `/tf`
/// (every link of the arm at the capture time, as a child of `world`).
pub fn frame_records(
    intrinsics: &ca_depth::CameraIntrinsics,
    mm: &[u16],
    perception: &Perception,
    result: &PerceptionResult,
    mut out: impl FnMut(Record),
) {
    let mask = perception.mask();
    let (width, height, stamp_ns) = (intrinsics.width, intrinsics.height, result.stamp_ns);
    out(Record::DepthImage(DepthImageRecord {
        stamp_ns,
        width,
        height,
        mm: mm.to_vec(),
    }));
    out(camera_info(stamp_ns, intrinsics));
    out(Record::Mask(MaskRecord {
        stamp_ns,
        width,
        height,
        // Robot pixels only (the perception mask also marks the support surface with 2).
        data: mask.iter().map(|m| u8::from(*m == 1)).collect(),
    }));
    out(Record::Distances(distances(result)));
    out(Record::Markers(markers(
        result,
        perception.spheres_in_world(),
    )));
    out(link_tf(perception, stamp_ns));
}

/// `/tf`: every link of the arm at the capture time `stamp_ns`, as a child of `world`.
pub fn link_tf(perception: &Perception, stamp_ns: u64) -> Record {
    Record::Tf(TfRecord {
        stamp_ns,
        is_static: false,
        transforms: perception
            .links_in_world()
            .map(|(name, pose)| {
                let (t, q) = (pose.translation.vector, pose.rotation);
                TransformRecord {
                    parent_frame: Cow::Borrowed("world"),
                    child_frame: Cow::Owned(name.to_string()),
                    translation_m: [t.x, t.y, t.z],
                    rotation_xyzw: [q.i, q.j, q.k, q.w],
                }
            })
            .collect(),
    })
}

/// The `/ca/distances` record of a result.
pub fn distances(result: &PerceptionResult) -> DistancesRecord {
    DistancesRecord {
        stamp_ns: result.stamp_ns,
        points: result.points[..result.count]
            .iter()
            .map(|p| ControlPointDistance {
                min_distance_m: p.min_distance_m,
                closest_point_in_world_m: p.closest_in_world.coords.into(),
                repulsive_in_world_m_s: p.repulsive_in_world_m_s.into(),
                obstacle_velocity_in_world_m_s: p.obstacle_velocity_in_world_m_s.into(),
                pixels_in_range: p.pixels_in_range,
            })
            .collect(),
    }
}

pub fn markers(
    result: &PerceptionResult,
    spheres_in_world: impl Iterator<Item = (Point3<f64>, f64)>,
) -> MarkersRecord {
    let mut markers = Vec::with_capacity(2 * result.count);
    for (i, ((center, radius), p)) in spheres_in_world.zip(&result.points).enumerate() {
        let near = p.min_distance_m.is_some();
        let color = if near {
            [1.0, 0.35, 0.1, 0.6]
        } else {
            [0.2, 0.8, 0.3, 0.35]
        };
        let base = MarkerRecord {
            ns: Cow::Borrowed("control_points"),
            id: i as i32,
            kind: MarkerKind::Sphere,
            position_in_world_m: center.coords.into(),
            orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            scale_m: [2.0 * radius; 3],
            color_rgba: color,
            arrow_in_world_m: [[0.0; 3]; 2],
            lifetime_ns: 0,
        };
        let tip = center + p.repulsive_in_world_m_s * ARROW_M_PER_M_S;
        let arrow = MarkerRecord {
            ns: Cow::Borrowed("repulsion"),
            kind: if near {
                MarkerKind::Arrow
            } else {
                MarkerKind::Delete
            },
            scale_m: [0.015, 0.03, 0.04],
            color_rgba: [0.9, 0.1, 0.9, 1.0],
            arrow_in_world_m: [center.coords.into(), tip.coords.into()],
            ..base.clone()
        };
        markers.push(base);
        markers.push(arrow);
    }
    MarkersRecord {
        stamp_ns: result.stamp_ns,
        markers,
    }
}

/// The `/sim/ground_truth` record of a sample.
pub fn ground_truth(stamp_ns: u64, s: &GroundTruthSample) -> Record {
    Record::GroundTruth(GroundTruthRecord {
        stamp_ns,
        human_m: s.human_m,
        ball_m: s.ball_m,
        table_m: s.table_m.unwrap_or(f64::NAN),
        floor_m: s.floor_m.unwrap_or(f64::NAN),
        collision: s.obstacle_m.is_some_and(|d| d <= 0.0),
    })
}
