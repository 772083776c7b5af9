//! The simulated human: capsules for legs, torso and arms, spheres for head and hands; one
//! hand scripted (keyframes, passes, or pursuit of the robot's tool point with bounded speed
//! and acceleration, paper §VI); the arm links follow the hand by two-link inverse
//! kinematics; the body walks in, stands, and walks out.

use ca_depth::{Capsule, Primitive, Sphere};
use nalgebra::{Point3, Vector3};

use crate::config::{check_positive, HandScript, HumanConfig, Side};
use crate::error::SimError;
use crate::script::Path;

/// Number of primitives of the human, in this order: torso, head, left upper arm, left
/// forearm, left hand, right upper arm, right forearm, right hand, left leg, right leg.
pub const HUMAN_PRIMITIVES: usize = 10;

/// Integration step of the pursuit dynamics, nanoseconds (1 ms).
const SUBSTEP_NS: u64 = 1_000_000;

#[derive(Debug, Clone)]
enum HandMode {
    Rest,
    Path(Path),
    Pursuit {
        start_s: f64,
        end_s: f64,
        max_speed_m_s: f64,
        max_accel_m_s2: f64,
        offset: Vector3<f64>,
    },
}

/// Human state; `step` advances it, `write_primitives` emits its geometry (world frame).
#[derive(Debug, Clone)]
pub(crate) struct Human {
    cfg: HumanConfig,
    mode: HandMode,
    arrive_s: f64,
    out_arrive_s: f64,
    time_ns: u64,
    /// Active hand centre relative to the body origin (floor point of the body axis), m.
    hand_offset: Vector3<f64>,
    /// Its rate, m/s.
    hand_velocity: Vector3<f64>,
    hand_world: Point3<f64>,
}

fn xy(p: [f64; 2], z: f64) -> Point3<f64> {
    Point3::new(p[0], p[1], z)
}

impl Human {
    pub(crate) fn new(cfg: &HumanConfig) -> Result<Self, SimError> {
        let b = &cfg.body;
        for (key, v) in [
            ("human.walk_speed_m_s", cfg.walk_speed_m_s),
            ("human.body.torso_radius_m", b.torso_radius_m),
            ("human.body.hip_height_m", b.hip_height_m),
            ("human.body.shoulder_height_m", b.shoulder_height_m),
            ("human.body.shoulder_half_width_m", b.shoulder_half_width_m),
            ("human.body.head_radius_m", b.head_radius_m),
            ("human.body.head_height_m", b.head_height_m),
            ("human.body.upper_arm_length_m", b.upper_arm_length_m),
            ("human.body.forearm_length_m", b.forearm_length_m),
            ("human.body.arm_radius_m", b.arm_radius_m),
            ("human.body.hand_radius_m", b.hand_radius_m),
            ("human.body.leg_radius_m", b.leg_radius_m),
        ] {
            check_positive(key, v)?;
        }
        let finite = [cfg.floor_z_m, cfg.enter_time_s, cfg.leave_time_s]
            .into_iter()
            .chain(cfg.start_xy_m)
            .chain(cfg.stand_xy_m)
            .chain(cfg.face_xy_m);
        if finite.into_iter().any(|v| !v.is_finite()) {
            return Err(SimError::config(
                "human",
                "positions and times must be finite",
            ));
        }
        let walk_s =
            (xy(cfg.stand_xy_m, 0.0) - xy(cfg.start_xy_m, 0.0)).norm() / cfg.walk_speed_m_s;
        let arrive_s = cfg.enter_time_s + walk_s;
        if cfg.leave_time_s < arrive_s {
            return Err(SimError::config(
                "human.leave_time_s",
                format!("must be at or after the arrival at {arrive_s:.3} s"),
            ));
        }
        let mode = hand_mode(&cfg.hand)?;
        let mut human = Self {
            cfg: cfg.clone(),
            mode,
            arrive_s,
            out_arrive_s: cfg.leave_time_s + walk_s,
            time_ns: 0,
            hand_offset: Vector3::zeros(),
            hand_velocity: Vector3::zeros(),
            hand_world: Point3::origin(),
        };
        human.reset();
        Ok(human)
    }

    fn reset(&mut self) {
        let origin = self.body_origin(0.0);
        self.time_ns = 0;
        self.hand_offset = self.rest_hand(&origin, self.cfg.active_arm) - origin;
        self.hand_velocity = Vector3::zeros();
        self.hand_world = origin + self.hand_offset;
    }

    /// Floor point of the body axis at scene time `t_s`, world frame.
    pub(crate) fn body_origin(&self, t_s: f64) -> Point3<f64> {
        let c = &self.cfg;
        let (start, stand) = (xy(c.start_xy_m, c.floor_z_m), xy(c.stand_xy_m, c.floor_z_m));
        let lerp = |a: &Point3<f64>, b: &Point3<f64>, t0: f64, t1: f64| {
            let s = if t1 > t0 {
                ((t_s - t0) / (t1 - t0)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            a + (b - a) * s
        };
        if t_s < c.leave_time_s {
            lerp(&start, &stand, c.enter_time_s, self.arrive_s)
        } else {
            lerp(&stand, &start, c.leave_time_s, self.out_arrive_s)
        }
    }

    /// Unit forward (toward `face_xy_m`) and left vectors of a body at `origin`.
    fn heading(&self, origin: &Point3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let to_face = xy(self.cfg.face_xy_m, origin.z) - origin;
        let forward = if to_face.norm() > 1e-9 {
            to_face.normalize()
        } else {
            Vector3::x()
        };
        (forward, Vector3::z().cross(&forward))
    }

    fn shoulder(&self, origin: &Point3<f64>, side: Side) -> Point3<f64> {
        let b = &self.cfg.body;
        let (_, left) = self.heading(origin);
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        origin + Vector3::z() * b.shoulder_height_m + left * (sign * b.shoulder_half_width_m)
    }

    /// Hand centre of an arm hanging relaxed, slightly forward, world frame.
    fn rest_hand(&self, origin: &Point3<f64>, side: Side) -> Point3<f64> {
        let b = &self.cfg.body;
        let (forward, _) = self.heading(origin);
        let reach = b.upper_arm_length_m + b.forearm_length_m;
        self.shoulder(origin, side) - Vector3::z() * (0.95 * reach) + forward * (0.2 * reach)
    }

    /// Active hand centre, world frame, metres.
    pub(crate) fn hand_in_world(&self) -> Point3<f64> {
        self.hand_world
    }

    /// Advances to scene time `t_ns`. Going back in time restarts from t = 0 (the pursuit
    /// dynamics are integrated in fixed 1 ms steps, so the state at a time is reproducible).
    pub(crate) fn step(&mut self, t_ns: u64, tool_point_in_world: &Point3<f64>) {
        if t_ns < self.time_ns {
            self.reset();
        }
        match &self.mode {
            HandMode::Rest | HandMode::Path(_) => {
                self.time_ns = t_ns;
                let t_s = t_ns as f64 * 1e-9;
                let origin = self.body_origin(t_s);
                let rest = self.rest_hand(&origin, self.cfg.active_arm);
                self.hand_world = match &self.mode {
                    HandMode::Path(path) => path.position_at(t_s).unwrap_or(rest),
                    _ => rest,
                };
            }
            HandMode::Pursuit { .. } => {
                while self.time_ns < t_ns {
                    let dt_ns = SUBSTEP_NS.min(t_ns - self.time_ns);
                    self.time_ns += dt_ns;
                    self.pursuit_substep(dt_ns as f64 * 1e-9, tool_point_in_world);
                }
                let origin = self.body_origin(self.time_ns as f64 * 1e-9);
                self.hand_world = origin + self.hand_offset;
            }
        }
    }

    /// One step of the bounded-speed, bounded-acceleration pursuit (relative to the body):
    /// the desired velocity points at the target with speed min(v_max, √(2·a_max·dist),
    /// dist/dt) so the hand brakes in time; the velocity moves toward it by at most a_max·dt.
    /// Both bounds hold exactly: the new velocity lies between the old one and the desired
    /// one, both inside the v_max ball.
    fn pursuit_substep(&mut self, dt_s: f64, tool: &Point3<f64>) {
        let HandMode::Pursuit {
            start_s,
            end_s,
            max_speed_m_s,
            max_accel_m_s2,
            offset,
        } = self.mode
        else {
            return;
        };
        let t_s = self.time_ns as f64 * 1e-9;
        let origin = self.body_origin(t_s);
        let side = self.cfg.active_arm;
        let target = if t_s >= start_s && t_s < end_s && tool.coords.iter().all(|v| v.is_finite()) {
            let shoulder = self.shoulder(&origin, side);
            let reach = 0.98 * (self.cfg.body.upper_arm_length_m + self.cfg.body.forearm_length_m);
            let to = tool + offset - shoulder;
            shoulder
                + if to.norm() > reach {
                    to * (reach / to.norm())
                } else {
                    to
                }
        } else {
            self.rest_hand(&origin, side)
        };
        let error = target - origin - self.hand_offset;
        let dist = error.norm();
        let desired = if dist > 1e-12 {
            let speed = max_speed_m_s
                .min((2.0 * max_accel_m_s2 * dist).sqrt())
                .min(dist / dt_s);
            error * (speed / dist)
        } else {
            Vector3::zeros()
        };
        let mut dv = desired - self.hand_velocity;
        let max_dv = max_accel_m_s2 * dt_s;
        if dv.norm() > max_dv {
            dv *= max_dv / dv.norm();
        }
        self.hand_velocity += dv;
        self.hand_offset += self.hand_velocity * dt_s;
    }

    /// Appends the human's `HUMAN_PRIMITIVES` primitives (world frame) to `out`.
    pub(crate) fn write_primitives(&self, out: &mut Vec<Primitive>) {
        let b = &self.cfg.body;
        let origin = self.body_origin(self.time_ns as f64 * 1e-9);
        let (forward, left) = self.heading(&origin);
        let up = Vector3::z();
        out.push(Primitive::Capsule(Capsule {
            a: origin + up * b.hip_height_m,
            b: origin + up * b.shoulder_height_m,
            radius_m: b.torso_radius_m,
        }));
        out.push(Primitive::Sphere(Sphere {
            center: origin + up * b.head_height_m,
            radius_m: b.head_radius_m,
        }));
        for side in [Side::Left, Side::Right] {
            let shoulder = self.shoulder(&origin, side);
            let hand = if side == self.cfg.active_arm {
                self.hand_world
            } else {
                self.rest_hand(&origin, side)
            };
            let outward = if side == Side::Left { left } else { -left };
            let pole = -up + outward * 0.5 - forward * 0.2;
            let elbow = elbow_position(
                &shoulder,
                &hand,
                b.upper_arm_length_m,
                b.forearm_length_m,
                &pole,
            );
            out.push(Primitive::Capsule(Capsule {
                a: shoulder,
                b: elbow,
                radius_m: b.arm_radius_m,
            }));
            out.push(Primitive::Capsule(Capsule {
                a: elbow,
                b: hand,
                radius_m: b.arm_radius_m,
            }));
            out.push(Primitive::Sphere(Sphere {
                center: hand,
                radius_m: b.hand_radius_m,
            }));
        }
        for sign in [1.0, -1.0] {
            let foot = origin + left * (sign * 0.1);
            out.push(Primitive::Capsule(Capsule {
                a: foot + up * b.leg_radius_m,
                b: foot + up * b.hip_height_m,
                radius_m: b.leg_radius_m,
            }));
        }
    }
}

/// Validates the hand script.
fn hand_mode(hand: &HandScript) -> Result<HandMode, SimError> {
    Ok(match hand {
        HandScript::Rest => HandMode::Rest,
        HandScript::Keyframes { keyframes } => {
            HandMode::Path(Path::keyframes("human.hand.keyframes", keyframes)?)
        }
        HandScript::Pass(pass) => HandMode::Path(Path::pass("human.hand", pass)?),
        HandScript::Pursuit {
            start_s,
            end_s,
            max_speed_m_s,
            max_accel_m_s2,
            target_offset_m,
        } => {
            check_positive("human.hand.max_speed_m_s", *max_speed_m_s)?;
            check_positive("human.hand.max_accel_m_s2", *max_accel_m_s2)?;
            if !(start_s.is_finite()
                && end_s.is_finite()
                && target_offset_m.iter().all(|v| v.is_finite()))
            {
                return Err(SimError::config(
                    "human.hand",
                    "times and offset must be finite",
                ));
            }
            HandMode::Pursuit {
                start_s: *start_s,
                end_s: *end_s,
                max_speed_m_s: *max_speed_m_s,
                max_accel_m_s2: *max_accel_m_s2,
                offset: Vector3::from(*target_offset_m),
            }
        }
    })
}

/// Elbow of a two-link arm (lengths l1, l2) from shoulder to hand, bent toward `pole`. Beyond
/// reach the arm points straight at the hand and the forearm stretches (scripts should keep
/// the hand within reach; pursuit clamps its target to it).
pub(crate) fn elbow_position(
    shoulder: &Point3<f64>,
    hand: &Point3<f64>,
    l1: f64,
    l2: f64,
    pole: &Vector3<f64>,
) -> Point3<f64> {
    let d = hand - shoulder;
    let dist = d.norm();
    if dist < 1e-9 {
        return shoulder + pole.normalize() * l1;
    }
    let u = d / dist;
    if dist >= l1 + l2 {
        return shoulder + u * l1;
    }
    let dist = dist.max((l1 - l2).abs() + 1e-9);
    let along = (l1 * l1 - l2 * l2 + dist * dist) / (2.0 * dist);
    let across = (l1 * l1 - along * along).max(0.0).sqrt();
    let mut perp = pole - u * u.dot(pole);
    if perp.norm() < 1e-9 {
        perp = u.cross(&Vector3::x());
        if perp.norm() < 1e-9 {
            perp = u.cross(&Vector3::y());
        }
    }
    shoulder + u * along + perp.normalize() * across
}
