//! Distances at the control rate (issue 19): every control cycle (or every n-th, at
//! `perception.distance_rate_hz`), each control point's distance, closest point and
//! repulsion for the arm's *measured* pose against the latest self-filtered frame.
//!
//! Per frame, on the perception side, [`Perception`](crate::Perception) extracts a
//! [`FrameCandidates`]: per camera, the pixels each control point can come within ρ of while
//! it moves at most [`margin_m`] from its capture-time position ([`ca_depth::CandidateSet`]).
//! The package reaches the control loop by swapping buffers (no allocation):
//! [`ControlCore::apply_candidates`](crate::ControlCore::apply_candidates). Per cycle,
//! [`PerCycle::update`] runs forward kinematics at the measured joints and evaluates every
//! point over its candidates: bit for bit the full kernel's result at that pose. The
//! obstacle-velocity estimate, the self-filter and the blind-window and NaN faults stay per
//! frame; the velocity rotation of paper §IV is applied with the frame's estimate. A point that has moved farther than the
//! margin (its frame is late) keeps its last exact result, and the pose behind it ages
//! ([`PerCycle::pose_age_ns`]).
//!
//! The margin: the point speed bound `control.max_point_speed_m_s` (with 10 % slack: the
//! trajectory stage can overshoot it by a few per cent) over [`HORIZON_FRAME_PERIODS`] frame
//! periods, at most the staleness bound `faults.stale_frame_ms` (past it the arm stops
//! anyway). The horizon is not the staleness bound itself: the extracted area, hence the
//! per-cycle cost, grows with (r + ρ + margin)², and a 150 ms margin would quadruple it to
//! cover frames that are late, which are counted instead.
//!
//! Several cameras ([`cameras`]): the package holds a [`MultiCandidateSet`] instead (every
//! camera's candidates and latest frame) and every point is evaluated under the clearing
//! rule of issue 17: bit for bit `MultiCameraKernel` at that pose on the same frames.
//!
//! `update` allocates nothing, takes no lock, does no I/O.

mod cameras;

use ca_depth::{
    rotate_repulsive, CandidateSet, ControlSphere, Coverage, MultiCandidateSet, PointDistance,
    WorldSphere,
};
use ca_kin::{Chain, ControlPoints, LinkPoses};
use nalgebra::{Isometry3, Point3, Vector3};

use crate::perception::{PerceptionResult, PointResult, MAX_POINTS};
use crate::settings::Settings;

/// Frame periods a frame's candidates are meant to serve (the next frame is due after one).
pub const HORIZON_FRAME_PERIODS: f64 = 1.5;

/// Slack on the point speed bound for the margin.
pub const SPEED_SLACK: f64 = 1.1;

/// How far, metres, a control point may move from its capture-time position while its
/// frame's candidates still give exact results (see the module doc).
pub fn margin_m(settings: &Settings) -> f64 {
    let frame_s = settings.frame_period_ns as f64 * 1e-9;
    let horizon_s = (HORIZON_FRAME_PERIODS * frame_s).min(settings.faults.stale_frame_ms * 1e-3);
    SPEED_SLACK * settings.control.max_point_speed_m_s * horizon_s.max(0.0)
}

/// Control cycles between per-cycle updates at `distance_rate_hz` (0: never).
pub fn cycles_per_update(distance_rate_hz: f64, period_ns: u64) -> u64 {
    if distance_rate_hz.is_nan() || distance_rate_hz <= 0.0 || period_ns == 0 {
        return 0;
    }
    let control_rate_hz = 1e9 / period_ns as f64;
    ((control_rate_hz / distance_rate_hz).round() as u64).max(1)
}

/// One camera's candidates and its pose.
#[derive(Debug, Clone)]
pub struct CameraCandidates {
    /// The candidate pixels of the camera's latest frame.
    pub set: CandidateSet,
    /// The camera's pose in the world frame.
    pub world_from_camera: Isometry3<f64>,
}

/// What perception hands the control loop once per frame for per-cycle distances.
#[derive(Debug, Clone)]
pub struct FrameCandidates {
    /// Capture time of the frame, ns (that of the [`PerceptionResult`] it belongs to).
    pub stamp_ns: u64,
    /// The extraction succeeded (false for a frame perception rejected).
    pub valid: bool,
    /// Per camera, with one camera (empty with several: see `multi`).
    pub cameras: Vec<CameraCandidates>,
    /// With several cameras: every camera's candidates and latest frame.
    pub multi: Option<Box<MultiCandidateSet>>,
    /// Each control point's own velocity at the frame (frame to frame), world, m/s: the
    /// head-on rule of the velocity rotation.
    pub own_velocity_in_world_m_s: [Vector3<f64>; MAX_POINTS],
}

impl FrameCandidates {
    /// An empty package (no camera), for a core that has received nothing yet.
    pub fn empty() -> Self {
        Self {
            stamp_ns: 0,
            valid: false,
            cameras: Vec::new(),
            multi: None,
            own_velocity_in_world_m_s: [Vector3::zeros(); MAX_POINTS],
        }
    }
}

/// The control loop's side: the latest frame's candidates and the evaluation.
#[derive(Debug)]
pub struct PerCycle {
    every: u64,
    counter: u64,
    chain: Chain,
    poses: LinkPoses,
    points: ControlPoints,
    centers_in_world: Vec<Point3<f64>>,
    current: FrameCandidates,
    velocity_rotation: bool,
    robot_max_speed_m_s: f64,
    pose_ns: [u64; MAX_POINTS],
    updates: u64,
    /// Per point, the last sphere (camera frame) evaluated against this package and the
    /// result written for it (`None` after a new package or frame result): a point that has
    /// not moved since is not evaluated again, its result is written again (exact reuse:
    /// the same input gives the same result).
    evaluated: [Option<(ControlSphere, PointResult)>; MAX_POINTS],
    /// The same with several cameras, keyed by the world-frame sphere.
    evaluated_world: [Option<(WorldSphere, PointResult)>; MAX_POINTS],
    /// Several cameras: each point's re-evaluation rate (`multi_camera_distance_rate_hz`)
    /// and the control rate, Hz; the point the next update starts at.
    multi_rate_hz: f64,
    control_rate_hz: f64,
    next_point: usize,
}

impl PerCycle {
    /// For the control points `points` on `chain`, at the rate of `settings`.
    pub fn new(settings: &Settings, chain: &Chain, points: &ControlPoints) -> Self {
        Self {
            every: cycles_per_update(settings.perception.distance_rate_hz, settings.period_ns),
            counter: 0,
            poses: LinkPoses::new(chain),
            chain: chain.clone(),
            points: points.clone(),
            centers_in_world: vec![Point3::origin(); points.len()],
            current: FrameCandidates::empty(),
            velocity_rotation: settings.perception.velocity_rotation,
            robot_max_speed_m_s: settings.perception.robot_max_speed_m_s,
            pose_ns: [0; MAX_POINTS],
            updates: 0,
            evaluated: [None; MAX_POINTS],
            evaluated_world: [None; MAX_POINTS],
            multi_rate_hz: settings.perception.multi_camera_distance_rate_hz,
            control_rate_hz: 1e9 / settings.period_ns.max(1) as f64,
            next_point: 0,
        }
    }

    /// Whether per-cycle distances are on.
    pub fn enabled(&self) -> bool {
        self.every > 0
    }

    /// Cycles whose distances were all evaluated at that cycle's pose.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Takes `candidates` if they belong to `latest` (same stamp, valid), giving the previous
    /// package back in its place (a swap: nothing is allocated or freed); the next update is
    /// due at once.
    pub fn accept(&mut self, candidates: &mut FrameCandidates, latest: &PerceptionResult) {
        if candidates.valid && candidates.stamp_ns == latest.stamp_ns {
            std::mem::swap(&mut self.current, candidates);
            self.evaluated = [None; MAX_POINTS];
            self.evaluated_world = [None; MAX_POINTS];
            // A new frame: the next cycle evaluates it, whatever the rate's phase.
            self.counter = 0;
        }
    }

    /// A new frame result was applied: its distances are for the capture-time pose.
    pub fn frame_applied(&mut self, result: &PerceptionResult) {
        self.pose_ns = [result.stamp_ns; MAX_POINTS];
        self.evaluated = [None; MAX_POINTS];
        self.evaluated_world = [None; MAX_POINTS];
    }

    /// How old the pose behind the oldest of `latest`'s point results is at `now_ns`, ns.
    pub fn pose_age_ns(&self, now_ns: u64, latest: &PerceptionResult) -> u64 {
        let count = latest.count.min(MAX_POINTS);
        let oldest = self.pose_ns[..count].iter().min().copied();
        now_ns.saturating_sub(oldest.unwrap_or(latest.stamp_ns))
    }

    /// Re-evaluates `latest`'s points at the measured joints `q_rad` (when due and the
    /// candidates are `latest`'s); true if every point was evaluated at this pose.
    pub fn update(&mut self, now_ns: u64, q_rad: &[f64; 7], latest: &mut PerceptionResult) -> bool {
        if self.every == 0 {
            return false;
        }
        let due = self.counter.is_multiple_of(self.every);
        self.counter = self.counter.wrapping_add(1);
        let c = &self.current;
        if !due || latest.invalid || !c.valid || c.stamp_ns != latest.stamp_ns {
            return false;
        }
        if c.multi.is_some() {
            return self.update_cameras(now_ns, q_rad, latest);
        }
        let Some(camera) = c.cameras.first() else {
            return false;
        };
        self.chain.forward(q_rad, &mut self.poses);
        self.points
            .positions_in_world(&self.poses, &mut self.centers_in_world);
        let camera_from_world = camera.world_from_camera.inverse();
        let count = latest.count.min(self.points.len());
        let mut all = true;
        for i in 0..count {
            let p = camera_from_world * self.centers_in_world[i];
            let sphere = ControlSphere {
                center_in_camera_m: [p.x as f32, p.y as f32, p.z as f32],
                radius_m: self.points.radius_m(i) as f32,
            };
            if let Some((_, result)) = self.evaluated[i].filter(|e| same_sphere(&e.0, &sphere)) {
                latest.points[i] = result;
                self.pose_ns[i] = now_ns;
                continue;
            }
            self.evaluated[i] = None;
            let mut d = PointDistance::default();
            let exact = camera.set.evaluate_distance(i, &sphere, &mut d) == Coverage::Exact;
            if exact && self.apply(i, &d, camera, latest) {
                self.pose_ns[i] = now_ns;
                self.evaluated[i] = Some((sphere, latest.points[i]));
            } else {
                all = false;
            }
        }
        self.updates += u64::from(all);
        all
    }

    /// Writes point `i`'s new distance into `latest` (world frame, rotated as perception
    /// does); false (nothing written) if a value is not finite.
    fn apply(
        &self,
        i: usize,
        d: &PointDistance,
        camera: &CameraCandidates,
        latest: &mut PerceptionResult,
    ) -> bool {
        let seen = d.min_distance_m.map(|min_distance| {
            let [x, y, z] = d.closest_point_in_camera_m.map(f64::from);
            let closest_in_world = camera.world_from_camera * Point3::new(x, y, z);
            let [rx, ry, rz] = d.repulsive_in_camera_m_s.map(f64::from);
            let repulsive = camera.world_from_camera.rotation * Vector3::new(rx, ry, rz);
            (min_distance, closest_in_world, repulsive, d.pixels_in_range)
        });
        self.store(i, seen, latest)
    }

    /// Writes point `i`'s new result (`seen`: distance, closest point and repulsion in the
    /// world frame, pixels in range; `None`: nothing in range) into `latest`, the repulsion
    /// rotated as perception does; false (nothing written) if a value is not finite.
    fn store(
        &self,
        i: usize,
        seen: Option<(f32, Point3<f64>, Vector3<f64>, u32)>,
        latest: &mut PerceptionResult,
    ) -> bool {
        let point = &mut latest.points[i];
        let Some((min_distance, closest_in_world, mut repulsive, pixels_in_range)) = seen else {
            point.min_distance_m = None;
            point.closest_in_world = Point3::origin();
            point.repulsive_in_world_m_s = Vector3::zeros();
            point.pixels_in_range = 0;
            return true;
        };
        if self.velocity_rotation {
            repulsive = rotate_repulsive(
                &repulsive,
                &point.obstacle_velocity_in_world_m_s,
                self.robot_max_speed_m_s,
                &self.current.own_velocity_in_world_m_s[i],
            );
        }
        if !(min_distance.is_finite() && repulsive.iter().all(|v| v.is_finite())) {
            return false;
        }
        point.min_distance_m = Some(f64::from(min_distance));
        point.closest_in_world = closest_in_world;
        point.repulsive_in_world_m_s = repulsive;
        point.pixels_in_range = pixels_in_range;
        true
    }
}

/// Whether two spheres are the same bit for bit (so their results are).
fn same_sphere(a: &ControlSphere, b: &ControlSphere) -> bool {
    a.radius_m.to_bits() == b.radius_m.to_bits()
        && a.center_in_camera_m
            .iter()
            .zip(&b.center_in_camera_m)
            .all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The packages of frames whose results wait for their latency (lockstep and replay
/// drivers): pushed in the order of the results, applied with them, buffers reused.
#[derive(Debug, Default)]
pub struct CandidateQueue {
    pending: std::collections::VecDeque<FrameCandidates>,
    free: Vec<FrameCandidates>,
}

impl CandidateQueue {
    /// Takes the candidates of the frame `perception` just processed (nothing when
    /// per-cycle distances are off). Call once per result queued.
    pub fn push_from(&mut self, perception: &mut crate::Perception) {
        if let Some(mut buffer) = self.free.pop().or_else(|| perception.candidate_buffer()) {
            perception.swap_candidates(&mut buffer);
            self.pending.push_back(buffer);
        }
    }

    /// Moves `other`'s packages behind this queue's, in their order, and gives `other` this
    /// queue's spare buffers to fill next (a driver that perceives on another thread stages
    /// packages there). Allocates only while the spare lists grow.
    pub fn take_pending_from(&mut self, other: &mut CandidateQueue) {
        self.pending.extend(other.pending.drain(..));
        other.free.append(&mut self.free);
    }

    /// Hands the oldest package to `core` (call right after applying its result).
    pub fn apply_next<R: crate::RecordSink>(&mut self, core: &mut crate::ControlCore<R>) {
        if let Some(mut c) = self.pending.pop_front() {
            core.apply_candidates(&mut c);
            self.free.push(c);
        }
    }
}
