//! The simulated plant: the LWR backend, the scene (human, ball) and the ground-truth
//! monitor, advanced once per control cycle. Ground truth is for evaluation only; the
//! controller never sees it: the plant records it and keeps its statistics itself.

use anyhow::{Context, Result};
use ca_control::{CommandRejected, RobotBackend, Scene};
use ca_depth::Primitive;
use ca_kin::{Chain, LinkPoses};
use ca_sim::{ground_truth, LwrLimits, SimFault, SimLwr, World};
use ca_traj::JointSample;
use nalgebra::{Isometry3, Point3};

use crate::config::Config;
use crate::records::Sink;
use crate::session::TruthStats;

/// The simulated LWR at rest at `robot.start_q_rad`, with the URDF's limits.
pub fn backend(config: &Config, chain: &Chain) -> Result<SimLwr> {
    let limits = LwrLimits {
        position_min_rad: chain.position_min_rad(),
        position_max_rad: chain.position_max_rad(),
        max_velocity_rad_s: chain.max_velocity_rad_s(),
    };
    SimLwr::new(
        &limits,
        config.robot.start_q_rad,
        config.robot.backend_delay_cycles,
    )
    .context("cannot build the simulated LWR")
}

/// What the simulated Kinect renders: the scene and the arm's collision primitives (world
/// frame) at one instant.
#[derive(Debug, Clone)]
pub struct SimScene {
    /// Static scene, human and ball.
    pub world: World,
    /// Robot collision primitives, world frame.
    pub robot_in_world: Vec<Primitive>,
}

impl Scene for SimScene {
    fn copy_from(&mut self, other: &Self) {
        self.world.copy_obstacles_from(&other.world);
        self.robot_in_world.clear();
        self.robot_in_world.extend_from_slice(&other.robot_in_world);
    }
}

/// Why the simulated arm refused a command.
fn rejection(fault: SimFault) -> CommandRejected {
    let why = match fault {
        SimFault::NotFinite { .. } => "non-finite set-point",
        SimFault::PositionLimit { .. } => "set-point beyond a position limit",
        SimFault::VelocityLimit { .. } => "set-point step beyond a velocity limit",
        SimFault::ZeroPeriod => "zero period",
        _ => "rejected",
    };
    CommandRejected { why }
}

/// The simulated arm and its surroundings: a [`RobotBackend`] whose scene the simulated
/// Kinect renders.
#[derive(Debug)]
pub struct Plant {
    lwr: SimLwr,
    scene: SimScene,
    chain: Chain,
    poses: LinkPoses,
    mounted_primitives: usize,
    recorder: Option<Sink>,
    record_every: u64,
    cycle: (u64, u64),
    truth: TruthStats,
    ssm_truth: crate::ssm_truth::SsmGroundTruth,
    period_s: f64,
}

impl Plant {
    /// Builds the plant at session time 0 with the arm at rest at `robot.start_q_rad`;
    /// ground truth goes to `recorder` every `record.every_n_cycles` cycles.
    pub fn new(config: &Config, chain: Chain, recorder: Option<Sink>) -> Result<Self> {
        let lwr = backend(config, &chain)?;
        let world = World::new(&config.scene, &config.human, &config.ball)
            .context("cannot build the simulated scene")?;
        let mounted_primitives = chain.mounted_primitives();
        let ssm_truth = ssm_ground_truth(config, &chain)?;
        let mut plant = Self {
            lwr,
            scene: SimScene {
                world,
                robot_in_world: chain.primitive_buffer(),
            },
            poses: LinkPoses::new(&chain),
            chain,
            mounted_primitives,
            recorder,
            record_every: u64::from(config.record.every_n_cycles),
            cycle: (0, 0),
            truth: TruthStats::default(),
            ssm_truth,
            period_s: 1.0 / config.session.control_rate_hz,
        };
        plant.update_robot_geometry();
        Ok(plant)
    }

    /// Ground-truth statistics so far.
    pub fn truth(&self) -> TruthStats {
        let mut truth = self.truth;
        truth.ssm = self.ssm_truth.stats();
        truth
    }

    fn update_robot_geometry(&mut self) {
        let q = self.lwr.measured_rad();
        self.chain.forward(&q, &mut self.poses);
        self.chain.collision_primitives(
            &self.poses,
            &Isometry3::identity(),
            &mut self.scene.robot_in_world,
        );
    }
}

impl RobotBackend for Plant {
    type Scene = SimScene;

    fn measured_rad(&mut self, _t_ns: u64) -> [f64; 7] {
        self.lwr.measured_rad()
    }

    /// One joint-position command to the arm; an `Err` is a backend fault (the arm held its
    /// last accepted set-point).
    fn command(
        &mut self,
        t_ns: u64,
        command: &JointSample,
        period_ns: u64,
    ) -> Result<(), CommandRejected> {
        self.cycle = (self.cycle.0, t_ns);
        self.lwr
            .command(&command.position_rad, period_ns)
            .map_err(rejection)
    }

    /// Advances the scene to `t_next_ns` (the pursuing hand aims at `tool_in_world`), moves
    /// the robot geometry to the measured joints, counts and records the ground truth.
    fn advance(&mut self, t_next_ns: u64, tool_in_world: &Point3<f64>) {
        self.scene.world.step(t_next_ns, tool_in_world);
        self.update_robot_geometry();
        let truth = ground_truth(
            &self.scene.robot_in_world,
            self.mounted_primitives,
            &self.scene.world,
        );
        self.truth.add(&truth);
        self.ssm_truth.update(
            &self.chain,
            &self.poses,
            &self.lwr.measured_rad(),
            &self.scene.robot_in_world,
            &self.scene.world,
            self.period_s,
        );
        let (k, t_ns) = self.cycle;
        if let (Some(rec), true) = (&self.recorder, k.is_multiple_of(self.record_every)) {
            rec.send(crate::records::ground_truth(t_ns, &truth));
        }
        self.cycle.0 = k + 1;
    }

    fn scene(&self) -> &SimScene {
        &self.scene
    }
}

/// The SSM ground-truth evaluator with the session's trajectory limits, rates and terms.
fn ssm_ground_truth(config: &Config, chain: &Chain) -> Result<crate::ssm_truth::SsmGroundTruth> {
    let settings = ca_control::Settings {
        trajectory: config.trajectory.clone(),
        ..Default::default()
    };
    let limits = ca_control::joint_limits(&settings, chain)?;
    let world_from_camera = config.camera.world_from_camera().context("key `camera`")?;
    Ok(crate::ssm_truth::SsmGroundTruth::new(
        chain.num_primitives(),
        limits,
        &config.safety,
        crate::session::depth_uncertainty(&config.camera, &world_from_camera),
        config.camera.frame_period_ns(),
        (1e9 / config.session.control_rate_hz).round() as u64,
    ))
}
