//! `ca-daemon node CONFIG`: perception and control as the ROS 2 node `/ca` (issue 15). The
//! realtime driver runs unchanged on ca-ros2's depth source and robot backend; the session
//! starts once a joint state (the held pose), a camera_info (the camera model) and a depth
//! image have arrived, so no command goes out before.

use std::process::ExitCode;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{Context, Result};
use ca_control::{
    CapturedFrame, CycleRecord, FaultEvent, Perception, PerceptionResult, RecordSink,
};
use ca_record::{ControlStateRecord, FaultRecord, Record};
use ca_ros2::{CaNode, FirstInputs};
use crossbeam_channel::{bounded, Receiver, Sender};

use crate::cli::NodeArgs;
use crate::config::ClockMode;
use crate::records::Sink;
use crate::session::{RunOptions, Setup, CAMERA_FRAME};

/// The node's record sink: the MCAP recording, the state topics, and the latency from a
/// frame's capture stamp to the first command computed from it.
#[derive(Debug, Clone)]
struct NodeSink {
    rec: Option<Sink>,
    state: Option<Sender<Record>>,
    latency_ns: Sender<u64>,
    last_frame_ns: u64,
    /// The backend's "measured joints were NaN" flag (control thread only).
    measured_invalid: Arc<AtomicBool>,
}

impl RecordSink for NodeSink {
    fn cycle(&mut self, c: &CycleRecord) {
        if c.frame_stamp_ns != 0 && c.frame_stamp_ns != self.last_frame_ns {
            self.last_frame_ns = c.frame_stamp_ns;
            let _ = self
                .latency_ns
                .try_send(c.stamp_ns.saturating_sub(c.frame_stamp_ns));
        }
        if self.measured_invalid.load(Ordering::Relaxed) {
            // What the controller was given (it holds its last good state internally).
            let mut nan = *c;
            nan.q_measured_rad = [f64::NAN; 7];
            self.rec.cycle(&nan);
        } else {
            self.rec.cycle(c);
        }
        if let Some(state) = &self.state {
            let (r, tool) = (&c.repulsive_ee_in_world_m_s, &c.tool_in_world);
            let _ = state.try_send(Record::ControlState(ControlStateRecord {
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
    }

    fn fault(&mut self, e: &FaultEvent) {
        self.rec.fault(e);
        if let Some(state) = &self.state {
            let _ = state.try_send(Record::Fault(FaultRecord {
                stamp_ns: e.t_ns,
                kind: e.edge.kind.name().into(),
                message: e.why.into(),
                active: e.edge.active,
            }));
        }
    }

    fn frame(&mut self, frame: &CapturedFrame, perception: &Perception, result: &PerceptionResult) {
        self.rec.frame(frame, perception, result);
        if let Some(state) = &self.state {
            // Perception thread, frame rate: the record's Vec is allowed here.
            let _ = state.try_send(Record::Distances(crate::records::distances(result)));
            let spheres = perception.spheres_in_world();
            let markers = crate::records::markers(result, spheres);
            let _ = state.try_send(Record::Markers(markers));
            let _ = state.try_send(crate::records::link_tf(perception, result.stamp_ns));
        }
    }
}

/// Runs the node.
pub fn run(args: &NodeArgs) -> Result<ExitCode> {
    let mut config = crate::config::load(&args.config, &args.overrides)?;
    if let Some(d) = args.duration_s {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration-s must be a number > 0, got {d}"
        );
        config.session.duration_s = d;
    }
    config.session.clock = ClockMode::Realtime;
    config.live.apply_flag(args.live.as_deref())?;
    let chain = ca_kin::Chain::from_urdf_path(&config.robot.urdf)
        .with_context(|| format!("key `robot.urdf` ({})", config.robot.urdf.display()))?;
    let r = &config.ros2;
    let topics = format!(
        "{}, {}, {}",
        r.joint_states_topic, r.camera_info_topic, r.depth_topic
    );
    let mut node = CaNode::start(r, chain.joint_names().clone())?;
    tracing::info!(node = %format!("/{}", r.node_name), domain = ?node.peer.domain, "waiting for {topics}");
    let first = node.wait_for_inputs(r.wait_for_inputs_s, &topics)?;
    config.robot.start_q_rad = first.q0_rad;
    let info = &first.info;
    (config.camera.width, config.camera.height) = (info.width, info.height);
    (config.camera.fx, config.camera.fy) = (info.fx, info.fy);
    (config.camera.cx, config.camera.cy) = (info.cx, info.cy);
    let setup = Setup::new(config)?;
    let options = RunOptions {
        record_path: args.record.clone(),
        progress: !args.quiet,
    };
    let summary = drive(&setup, &mut node, &first, &options)?;
    crate::sim_node_cmd::write_summary(&summary, args.summary_json.as_deref())?;
    Ok(ExitCode::SUCCESS)
}

/// Builds the session's stages and sinks and runs the realtime driver on the node's source
/// and backend; the summary as JSON (the session's keys plus `ros2`).
fn drive(
    setup: &Setup,
    node: &mut CaNode,
    first: &FirstInputs,
    options: &RunOptions,
) -> Result<serde_json::Value> {
    let perception = setup.perception()?;
    node.set_point_names(perception.point_names());
    let recorder = match &options.record_path {
        Some(p) => Some(setup.recorder(p, perception.point_names())?),
        None => None,
    };
    let sender = recorder
        .as_ref()
        .map(|r| Sink::new(r.sender(), false, *setup.camera.intrinsics()));
    if let Some(rec) = &sender {
        crate::records::send_static(
            rec,
            &setup.world_from_camera,
            CAMERA_FRAME,
            setup.camera.intrinsics(),
        );
    }
    let c = &setup.config;
    let frames_max = (c.session.duration_s * c.camera.rate_hz * 2.0) as usize + 64;
    let (latency_tx, latency_rx) = bounded::<u64>(frames_max);
    let every_n = (c.session.control_rate_hz / c.ros2.command_rate_hz)
        .round()
        .max(1.0) as u64;
    let (source, robot) = node
        .take_parts(
            setup.camera.clone(),
            setup.world_from_camera,
            first,
            (c.faults.stale_frame_ms * 1e6) as u64,
            setup.frame_period_ns,
            (c.ros2.joint_state_timeout_s * 1e9) as u64,
            every_n,
        )
        .context("the node's source and backend were already taken")?;
    let state = node.state.clone();
    let invalid = robot.measured_invalid();
    let sink = |rec: Option<Sink>| NodeSink {
        rec,
        state: state.clone(),
        latency_ns: latency_tx.clone(),
        last_frame_ns: 0,
        measured_invalid: Arc::clone(&invalid),
    };
    let stop = crate::session::stop_flag()?;
    let wall = std::time::Instant::now();
    let ring = sender.as_ref().map(|r| r.ring(c.record.queue_capacity));
    let live = setup.live_view(&perception)?;
    let live_sink = || live.as_ref().and_then(crate::live::LiveView::sink);
    let (report, outcome, robot) = crate::realtime::run(
        setup,
        perception,
        vec![source],
        robot,
        (sink(sender.clone()), live_sink()),
        (sink(ring), live_sink()),
        &stop,
        options,
    )?;
    let live_dropped = live.map(crate::live::LiveView::finish);
    let wall_s = wall.elapsed().as_secs_f64();
    let mut dropped = sender.as_ref().map_or(0, Sink::dropped);
    drop(sender);
    if let Some(r) = recorder {
        let stats = r.finish().context("recording did not finish cleanly")?;
        dropped = dropped.max(stats.dropped);
    }
    let mut summary = crate::session::summarise(
        &report,
        &outcome,
        wall_s,
        dropped,
        options.record_path.as_deref(),
    );
    summary.live_dropped = live_dropped;
    print!("{}", summary.table());
    let mut json = serde_json::to_value(&summary).context("cannot encode the summary")?;
    let ros2 = ros2_summary(&latency_rx, robot.commands_sent(), &node.faults);
    println!("ros2: {ros2}");
    if let Some(obj) = json.as_object_mut() {
        obj.insert("ros2".into(), ros2);
    }
    Ok(json)
}

/// The node's own summary keys.
fn ros2_summary(
    latency: &Receiver<u64>,
    commands: u64,
    faults: &ca_ros2::InputFaults,
) -> serde_json::Value {
    let mut ns: Vec<u64> = latency.try_iter().collect();
    ns.sort_unstable();
    let n = ns.len();
    // Nearest rank.
    let q = |p: f64| {
        let rank = ((p * n as f64).ceil() as usize).clamp(1, n.max(1));
        ns.get(rank - 1).map(|v| *v as f64 * 1e-6)
    };
    let refused: serde_json::Map<String, serde_json::Value> = faults
        .seen()
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.into()))
        .collect();
    serde_json::json!({
        "commands_sent": commands,
        "frames_with_latency": n,
        "capture_to_command_latency_ms": { "p50": q(0.5), "p99": q(0.99) },
        "inputs_refused": refused,
    })
}
