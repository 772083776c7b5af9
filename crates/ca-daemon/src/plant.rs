//! The simulated plant: the LWR backend, the scene (human, ball) and the ground-truth
//! monitor, advanced once per control cycle. Ground truth is for evaluation only; the
//! controller never sees it.

use anyhow::{Context, Result};
use ca_depth::Primitive;
use ca_kin::{Chain, LinkPoses};
use ca_sim::{ground_truth, GroundTruthSample, LwrLimits, SimFault, SimLwr, World};
use nalgebra::{Isometry3, Point3};

use crate::config::Config;
use crate::core::ControlCore;
use crate::records::Sink;
use crate::session::DriverReport;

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

/// The simulated arm and its surroundings.
#[derive(Debug)]
pub struct Plant {
    lwr: SimLwr,
    world: World,
    chain: Chain,
    poses: LinkPoses,
    robot_in_world: Vec<Primitive>,
    mounted_primitives: usize,
}

impl Plant {
    /// Builds the plant at session time 0 with the arm at rest at `robot.start_q_rad`.
    pub fn new(config: &Config, chain: Chain) -> Result<Self> {
        let lwr = backend(config, &chain)?;
        let world = World::new(&config.scene, &config.human, &config.ball)
            .context("cannot build the simulated scene")?;
        let mounted_primitives = chain.mounted_primitives();
        let mut plant = Self {
            lwr,
            world,
            poses: LinkPoses::new(&chain),
            robot_in_world: chain.primitive_buffer(),
            chain,
            mounted_primitives,
        };
        plant.update_robot_geometry();
        Ok(plant)
    }

    /// Measured joint positions, rad.
    pub fn measured_rad(&self) -> [f64; 7] {
        self.lwr.measured_rad()
    }

    /// The scene now.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Robot collision primitives at the measured joints, world frame.
    pub fn robot_in_world(&self) -> &[Primitive] {
        &self.robot_in_world
    }

    /// Sends one joint-position command to the arm.
    pub fn command(&mut self, q_cmd_rad: &[f64; 7], period_ns: u64) -> Result<(), SimFault> {
        self.lwr.command(q_cmd_rad, period_ns)
    }

    /// Advances the scene to `t_ns` (the pursuing hand aims at `tool_in_world`) and moves the
    /// robot geometry to the measured joints.
    pub fn advance(&mut self, t_ns: u64, tool_in_world: &Point3<f64>) {
        self.world.step(t_ns, tool_in_world);
        self.update_robot_geometry();
    }

    /// Exact robot–obstacle distances now.
    pub fn ground_truth(&self) -> GroundTruthSample {
        ground_truth(&self.robot_in_world, self.mounted_primitives, &self.world)
    }

    /// The plant side of control cycle `k` at `t_ns`, shared by the lockstep and realtime
    /// drivers: run the core's cycle on the measured joints `q`, send its command to the arm
    /// (a rejection is a backend fault), advance the scene one period, record and count the
    /// ground truth (every `record_every` cycles).
    #[allow(clippy::too_many_arguments)] // the cycle's clock, its stages and its sinks
    pub fn cycle(
        &mut self,
        core: &mut ControlCore,
        q: &[f64; 7],
        (k, t_ns, period_ns): (u64, u64, u64),
        record_every: u64,
        report: &mut DriverReport,
        recorder: Option<&Sink>,
    ) {
        let (out, _status) = core.cycle(t_ns, q);
        let (command, tool) = (out.command.position_rad, out.tool_in_world);
        let verdict = self.command(&command, period_ns);
        core.backend_fault(verdict.is_err(), t_ns);
        self.advance(t_ns + period_ns, &tool);
        let truth = self.ground_truth();
        report.truth.add(&truth);
        if let Some(rec) = recorder {
            if k % record_every == 0 {
                rec.send(crate::records::ground_truth(t_ns, &truth));
            }
        }
        report.end_ns = t_ns + period_ns;
    }

    fn update_robot_geometry(&mut self) {
        let q = self.lwr.measured_rad();
        self.chain.forward(&q, &mut self.poses);
        self.chain.collision_primitives(
            &self.poses,
            &Isometry3::identity(),
            &mut self.robot_in_world,
        );
    }
}
