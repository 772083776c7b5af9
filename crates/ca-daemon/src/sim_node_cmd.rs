//! `ca-daemon sim-node CONFIG`: the simulated Kinect and LWR as a ROS 2 peer of `node`
//! (issue 15). The arm and the scene run at the control rate, paced by the wall clock: each
//! cycle takes the newest joint-position command received, moves the simulated LWR, steps
//! the scene, scores ground truth and publishes `/joint_states`; at the camera rate a
//! render thread draws the frame of that instant and publishes it with its camera_info.
//! Messages are ca-record's encoder, as in a recording.

use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::Ordering;

use anyhow::{Context, Result};
use ca_control::{CapturedFrame, DepthSource, RobotBackend};
use ca_record::wire::{encode_record, CdrReader, WireNames};
use ca_record::{DepthImageRecord, JointStateRecord, JointTopic, Record};
use ca_ros2::{ros_now_ns, Encoded, Peer, TopicSpec};
use ca_traj::JointSample;
use crossbeam_channel::{bounded, Sender};

use crate::cli::NodeArgs;
use crate::plant::Plant;
use crate::sensor::SimSensor;
use crate::session::{Setup, CAMERA_FRAME};

/// Writes `summary` as pretty JSON to `path` if given.
pub fn write_summary(summary: &serde_json::Value, path: Option<&Path>) -> Result<()> {
    if let Some(p) = path {
        let json = serde_json::to_string_pretty(summary).context("cannot encode the summary")?;
        std::fs::write(p, json + "\n").with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

/// The 7 values of a `std_msgs/msg/Float64MultiArray` payload, if it has 7 finite ones.
fn decode_command(payload: &[u8]) -> Option<[f64; 7]> {
    let mut r = CdrReader::new(payload).ok()?;
    for _ in 0..r.seq_len(12).ok()? {
        r.string().ok()?; // dim label, size, stride
        r.u32().ok()?;
        r.u32().ok()?;
    }
    r.u32().ok()?; // data_offset
    let v = r.f64_seq().ok()?;
    let q: [f64; 7] = v.try_into().ok()?;
    q.iter().all(|x| x.is_finite()).then_some(q)
}

/// A position set-point for the simulated LWR (it checks the step against its limits).
fn command_sample(q: &[f64; 7]) -> JointSample {
    JointSample {
        position_rad: *q,
        ..JointSample::default()
    }
}

/// Runs the simulated cell as a ROS 2 peer.
pub fn run(args: &NodeArgs) -> Result<ExitCode> {
    anyhow::ensure!(
        args.live.is_none(),
        "sim-node serves no live view: give --live to `node`"
    );
    let mut config = crate::config::load(&args.config, &args.overrides)?;
    if let Some(d) = args.duration_s {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration-s must be a number > 0, got {d}"
        );
        config.session.duration_s = d;
    }
    let setup = Setup::new(config)?;
    let c = &setup.config;
    let r = &c.ros2;
    let spec = |topic: &str, ros_type: &str| TopicSpec {
        topic: topic.to_string(),
        ros_type: ros_type.to_string(),
        depth: 1,
    };
    // Deep enough to keep every command between two cycles.
    let mut commands = spec(r.command_topic(), r.command_type.ros_type());
    commands.depth = 64;
    let readers = vec![commands];
    let writers = vec![
        spec(&r.depth_topic, "sensor_msgs/msg/Image"),
        spec(&r.camera_info_topic, "sensor_msgs/msg/CameraInfo"),
        spec(&r.joint_states_topic, "sensor_msgs/msg/JointState"),
    ];
    anyhow::ensure!(
        r.command_type == ca_ros2::CommandType::ForwardPosition,
        "sim-node takes forward_position commands (ros2.command_type)"
    );
    let (peer, ends, inputs) = Peer::start(r, "ca_sim", readers, writers, Box::new(|_| false))?;
    let names = setup.chain.joint_names().clone();
    let mut plant = Plant::new(c, setup.chain.clone(), None)?;
    let sensor = SimSensor::new(c, &setup.camera, &setup.world_from_camera)?;
    let (render_tx, render_rx) = bounded::<(u64, u64, <Plant as RobotBackend>::Scene)>(1);
    let (img_w, info_w) = (inputs[0].clone(), inputs[1].clone());
    let (intrinsics, names_r) = (*setup.camera.intrinsics(), names.clone());
    let renderer = std::thread::Builder::new()
        .name("render".into())
        .spawn(move || render_loop(sensor, render_rx, img_w, info_w, intrinsics, names_r))
        .context("cannot spawn the render thread")?;
    let stop = crate::session::stop_flag()?;
    let mut pacer = crate::pacer::Pacer::new(setup.period_ns);
    let mut poses = ca_kin::LinkPoses::new(&setup.chain);
    let mut commanded = plant.measured_rad(0);
    let (mut received, mut rejected, mut next_frame_ns, mut buf) = (0u64, 0u64, 0u64, Vec::new());
    // Once commands came, a controller silent for 0.1 s has ended its session: so
    // does the simulated cell (an arm nobody steers any more is not the session's).
    let (mut last_command_k, silence_cycles) = (0u64, (0.1e9 / setup.period_ns as f64) as u64);
    let wire = WireNames {
        world_frame: "world",
        camera_frame: CAMERA_FRAME,
        joint_names: &names,
        control_point_names: &[],
    };
    let mut cycles_run = 0;
    for k in 0..setup.cycles {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        cycles_run = k + 1;
        if k > 0 {
            pacer.wait_next();
        }
        let t = k * setup.period_ns;
        // Every command received, in order, one control period each (two that arrived
        // within one cycle are two steps of the arm, as the controller meant them); a
        // cycle without one holds the last.
        let mut applied = false;
        for p in ends[0].samples.try_iter() {
            if let Some(q) = decode_command(&p.0) {
                received += 1;
                last_command_k = k;
                rejected += u64::from(
                    plant
                        .command(t, &command_sample(&q), setup.period_ns)
                        .is_err(),
                );
                commanded = q;
                applied = true;
            }
            ends[0].give_back(p);
        }
        if received > 0 && k - last_command_k > silence_cycles {
            tracing::info!(
                t_s = t as f64 * 1e-9,
                "no command for 0.1 s: the controller has ended"
            );
            break;
        }
        if !applied {
            let _ = plant.command(t, &command_sample(&commanded), setup.period_ns);
        }
        setup.chain.forward(&plant.measured_rad(t), &mut poses);
        // The tool point the person's hand pursues, as the controller computes it.
        let tool = nalgebra::Point3::from(poses.world_from_tool().translation.vector);
        let before = plant.truth().collisions;
        plant.advance(t + setup.period_ns, &tool);
        if plant.truth().collisions > before {
            tracing::warn!(t_s = t as f64 * 1e-9, commands = received, "collision");
        }
        let record = Record::JointState(JointStateRecord {
            topic: JointTopic::Measured,
            stamp_ns: ros_now_ns(),
            position_rad: plant.measured_rad(t),
            velocity_rad_s: [0.0; 7],
            effort_nm: None,
        });
        encode_record(&record, &wire, &mut buf);
        let _ = inputs[2].try_send(Encoded(buf.clone()));
        if t >= next_frame_ns {
            next_frame_ns += setup.frame_period_ns;
            let _ = render_tx.try_send((t, ros_now_ns(), plant.scene().clone()));
        }
    }
    drop(render_tx);
    let frames = renderer
        .join()
        .map_err(|_| anyhow::anyhow!("the render thread panicked"))??;
    drop(peer);
    let truth = plant.truth();
    let summary = serde_json::json!({
        "duration_s": cycles_run as f64 * setup.period_ns as f64 * 1e-9,
        "collisions": truth.collisions,
        "ground_truth_min_distance_m": truth.min_distance_m,
        "frames_published": frames,
        "commands_received": received,
        "commands_rejected": rejected,
    });
    println!("{summary}");
    write_summary(&summary, args.summary_json.as_deref())?;
    Ok(ExitCode::SUCCESS)
}

/// Renders and publishes each requested frame (t session ns, stamp ROS ns, scene).
fn render_loop(
    mut sensor: SimSensor,
    requests: crossbeam_channel::Receiver<(u64, u64, <Plant as RobotBackend>::Scene)>,
    images: Sender<Encoded>,
    infos: Sender<Encoded>,
    intrinsics: ca_depth::CameraIntrinsics,
    names: [String; 7],
) -> Result<u64> {
    let mut frame = CapturedFrame::new(sensor.camera());
    let (mut buf, mut count) = (Vec::new(), 0);
    let wire = WireNames {
        world_frame: "world",
        camera_frame: CAMERA_FRAME,
        joint_names: &names,
        control_point_names: &[],
    };
    for (t, stamp_ns, scene) in requests.iter() {
        if !sensor.capture(t, &scene, &mut frame)? {
            continue;
        }
        let info = crate::records::camera_info(stamp_ns, &intrinsics);
        encode_record(&info, &wire, &mut buf);
        let _ = infos.try_send(Encoded(buf.clone()));
        let image = Record::DepthImage(DepthImageRecord {
            stamp_ns,
            width: intrinsics.width,
            height: intrinsics.height,
            mm: frame.mm.clone(),
        });
        encode_record(&image, &wire, &mut buf);
        let _ = images.try_send(Encoded(buf.clone()));
        count += 1;
    }
    Ok(count)
}
