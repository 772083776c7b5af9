//! The simulated world: static scene solids plus the dynamic obstacles (human, ball).

use ca_depth::{Capsule, Primitive, Sphere};
use nalgebra::{Point3, Vector3};

use crate::config::{
    check_finite3, check_positive, BallConfig, HumanConfig, PathScript, SceneConfig,
};
use crate::error::SimError;
use crate::human::{Human, HUMAN_PRIMITIVES};
use crate::script::Path;
use crate::shapes::{oriented_box, HalfSpace, SceneShape};

/// What a static solid is, for the ground truth's separate reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeRole {
    /// The shape named `table`.
    Table,
    /// The shape named `floor`.
    Floor,
    /// Any other static solid (walls, props).
    Other,
}

/// A named static solid, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticShape {
    /// Name from the config.
    pub name: String,
    /// Role derived from the name.
    pub role: ShapeRole,
    /// Geometry, world frame.
    pub shape: SceneShape,
}

#[derive(Debug, Clone)]
struct Ball {
    radius_m: f64,
    path: Path,
}

/// Scene state at the current scene time. `new` validates and allocates; `step` does not
/// allocate.
#[derive(Debug, Clone)]
pub struct World {
    statics: Vec<StaticShape>,
    human: Option<Human>,
    ball: Option<Ball>,
    /// Human primitives (if any) then the ball (if present), world frame.
    dynamic: Vec<Primitive>,
    human_count: usize,
    time_ns: u64,
}

fn role_of(name: &str) -> ShapeRole {
    match name {
        "table" => ShapeRole::Table,
        "floor" => ShapeRole::Floor,
        _ => ShapeRole::Other,
    }
}

fn static_shapes(scene: &SceneConfig) -> Result<Vec<StaticShape>, SimError> {
    let mut out = Vec::new();
    for (i, p) in scene.planes.iter().enumerate() {
        check_finite3(&format!("scene.planes[{i}].point_m"), &p.point_m)?;
        check_finite3(&format!("scene.planes[{i}].normal"), &p.normal)?;
        let n = Vector3::from(p.normal);
        if !(n.norm() > 1e-9) {
            return Err(SimError::config(
                format!("scene.planes[{i}].normal"),
                "must be non-zero",
            ));
        }
        let shape = SceneShape::HalfSpace(HalfSpace {
            point: Point3::from(p.point_m),
            normal: n.normalize(),
        });
        out.push(StaticShape {
            name: p.name.clone(),
            role: role_of(&p.name),
            shape,
        });
    }
    for (i, b) in scene.boxes.iter().enumerate() {
        check_finite3(&format!("scene.boxes[{i}].center_m"), &b.center_m)?;
        check_finite3(&format!("scene.boxes[{i}].rpy_rad"), &b.rpy_rad)?;
        for (k, s) in b.size_m.iter().enumerate() {
            check_positive(&format!("scene.boxes[{i}].size_m[{k}]"), *s)?;
        }
        let shape = SceneShape::Box(oriented_box(Point3::from(b.center_m), b.rpy_rad, b.size_m));
        out.push(StaticShape {
            name: b.name.clone(),
            role: role_of(&b.name),
            shape,
        });
    }
    for (i, s) in scene.spheres.iter().enumerate() {
        check_finite3(&format!("scene.spheres[{i}].center_m"), &s.center_m)?;
        check_positive(&format!("scene.spheres[{i}].radius_m"), s.radius_m)?;
        let prim = Primitive::Sphere(Sphere {
            center: Point3::from(s.center_m),
            radius_m: s.radius_m,
        });
        out.push(StaticShape {
            name: s.name.clone(),
            role: role_of(&s.name),
            shape: SceneShape::Primitive(prim),
        });
    }
    for (i, c) in scene.capsules.iter().enumerate() {
        check_finite3(&format!("scene.capsules[{i}].a_m"), &c.a_m)?;
        check_finite3(&format!("scene.capsules[{i}].b_m"), &c.b_m)?;
        check_positive(&format!("scene.capsules[{i}].radius_m"), c.radius_m)?;
        let prim = Primitive::Capsule(Capsule {
            a: Point3::from(c.a_m),
            b: Point3::from(c.b_m),
            radius_m: c.radius_m,
        });
        out.push(StaticShape {
            name: c.name.clone(),
            role: role_of(&c.name),
            shape: SceneShape::Primitive(prim),
        });
    }
    Ok(out)
}

impl World {
    /// Builds the world at scene time 0 (human at its start position). Fails on invalid
    /// config values, naming the key.
    pub fn new(
        scene: &SceneConfig,
        human: &HumanConfig,
        ball: &BallConfig,
    ) -> Result<Self, SimError> {
        let statics = static_shapes(scene)?;
        let human = if human.enabled {
            Some(Human::new(human)?)
        } else {
            None
        };
        let ball = if ball.enabled {
            check_positive("ball.radius_m", ball.radius_m)?;
            let path = match &ball.path {
                PathScript::Keyframes { keyframes } => {
                    Path::keyframes("ball.path.keyframes", keyframes)?
                }
                PathScript::Pass(pass) => Path::pass("ball.path", pass)?,
            };
            Some(Ball {
                radius_m: ball.radius_m,
                path,
            })
        } else {
            None
        };
        let mut world = Self {
            statics,
            human,
            ball,
            dynamic: Vec::with_capacity(HUMAN_PRIMITIVES + 1),
            human_count: 0,
            time_ns: 0,
        };
        world.rebuild_dynamic();
        Ok(world)
    }

    /// Advances the human and the ball to scene time `t_ns` (nanoseconds). The pursuit hand
    /// aims at `tool_point_in_world` (world frame, metres; held for the whole step). Going
    /// back in time re-integrates from 0 (allocation-free, O(t) once). Never allocates.
    pub fn step(&mut self, t_ns: u64, tool_point_in_world: &Point3<f64>) {
        self.time_ns = t_ns;
        if let Some(h) = self.human.as_mut() {
            h.step(t_ns, tool_point_in_world);
        }
        self.rebuild_dynamic();
    }

    fn rebuild_dynamic(&mut self) {
        self.dynamic.clear();
        if let Some(h) = &self.human {
            h.write_primitives(&mut self.dynamic);
        }
        self.human_count = self.dynamic.len();
        if let Some(ball) = &self.ball {
            if let Some(center) = ball.path.position_at(self.time_ns as f64 * 1e-9) {
                self.dynamic.push(Primitive::Sphere(Sphere {
                    center,
                    radius_m: ball.radius_m,
                }));
            }
        }
    }

    /// Makes this world render like `other` at its current time: copies the dynamic
    /// obstacles (human and ball primitives) and the time, not the scripts' internal state
    /// (so the copy renders, and gives ground truth, like `other`, but does not step like it).
    /// Both worlds must come from the same config (the static scene is not copied). No
    /// allocation: the obstacle buffer is sized in `new` for the human and the ball.
    pub fn copy_obstacles_from(&mut self, other: &World) {
        self.dynamic.clear();
        self.dynamic.extend_from_slice(&other.dynamic);
        self.human_count = other.human_count;
        self.time_ns = other.time_ns;
    }

    /// Current scene time, nanoseconds.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// All dynamic obstacles (the human's primitives, then the ball if present), world frame.
    pub fn obstacles(&self) -> &[Primitive] {
        &self.dynamic
    }

    /// The human's primitives (empty when disabled), world frame; order as in
    /// [`HUMAN_PRIMITIVES`].
    pub fn human_primitives(&self) -> &[Primitive] {
        &self.dynamic[..self.human_count]
    }

    /// The ball, if enabled and its path is active now, world frame.
    pub fn ball(&self) -> Option<&Primitive> {
        self.dynamic.get(self.human_count)
    }

    /// Centre of the human's scripted hand, world frame, metres (`None` without a human).
    pub fn hand_in_world(&self) -> Option<Point3<f64>> {
        self.human.as_ref().map(Human::hand_in_world)
    }

    /// Static solids (floor, walls, table, props), world frame.
    pub fn static_shapes(&self) -> &[StaticShape] {
        &self.statics
    }
}
