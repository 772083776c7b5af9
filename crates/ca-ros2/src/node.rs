//! The `ca` node's DDS side: subscriptions to depth, camera_info and joint states, the
//! command publisher, and (with `ros2.publish_state`) the controller's own topics. The DDS
//! thread decodes joint states (matched by name) and encodes commands; the control thread
//! sees fixed-size values through wait-free rings only.

use std::sync::Arc;

use ca_depth::Camera;
use ca_record::wire::{encode_record, WireNames};
use ca_record::Record;
use crossbeam_channel::{bounded, Receiver, Sender};
use nalgebra::Isometry3;

use crate::commands::{float64_multi_array, joint_trajectory};
use crate::inputs::{InputFault, InputFaults};
use crate::joints::positions_by_name;
use crate::peer::{Peer, Pump, ReaderEnd, TopicSpec};
use crate::robot::{CommandOut, DdsRobot, JointInput};
use crate::source::DdsDepthSource;
use crate::wire::Encoded;
use crate::{CommandType, Ros2Config, Ros2Error};

/// State topics the node publishes, in writer order after the command writer.
const STATE_TOPICS: [(&str, &str); 5] = [
    (ca_record::TOPIC_CONTROL_STATE, "ca_msgs/msg/ControlState"),
    (ca_record::TOPIC_FAULTS, "ca_msgs/msg/Fault"),
    (
        ca_record::TOPIC_DISTANCES,
        "ca_msgs/msg/ControlPointDistances",
    ),
    (
        ca_record::TOPIC_MARKERS,
        "visualization_msgs/msg/MarkerArray",
    ),
    (ca_record::TOPIC_TF, "tf2_msgs/msg/TFMessage"),
];

/// The node's DDS side, before the session starts.
#[derive(Debug)]
pub struct CaNode {
    /// The DDS thread (stops when dropped).
    pub peer: Peer,
    images: Option<ReaderEnd>,
    infos: Option<ReaderEnd>,
    joints: Option<rtrb::Consumer<JointInput>>,
    commands: Option<rtrb::Producer<CommandOut>>,
    /// Refused inputs by cause.
    pub faults: Arc<InputFaults>,
    /// Records to publish on the state topics (control state, faults, distances).
    pub state: Option<Sender<Record>>,
    point_names: Sender<Vec<String>>,
}

/// What the node learnt before starting: the held pose and the camera model.
#[derive(Debug, Clone)]
pub struct FirstInputs {
    /// The first good joint state, rad, URDF order.
    pub q0_rad: [f64; 7],
    /// The first camera_info.
    pub info: ca_record::CameraInfoInput,
}

impl CaNode {
    /// Starts the DDS thread for node `config.node_name` (joints named `joint_names`).
    pub fn start(config: &Ros2Config, joint_names: [String; 7]) -> Result<CaNode, Ros2Error> {
        let depth = config.sensor_qos_depth;
        let spec = |topic: &str, ros_type: &str, depth: u32| TopicSpec {
            topic: topic.to_string(),
            ros_type: ros_type.to_string(),
            depth,
        };
        let readers = vec![
            spec(&config.depth_topic, "sensor_msgs/msg/Image", depth),
            spec(
                &config.camera_info_topic,
                "sensor_msgs/msg/CameraInfo",
                depth,
            ),
            spec(
                &config.joint_states_topic,
                "sensor_msgs/msg/JointState",
                depth.max(10),
            ),
        ];
        let mut writers = vec![spec(
            config.command_topic(),
            config.command_type.ros_type(),
            config.command_qos_depth,
        )];
        if config.publish_state {
            writers.extend(STATE_TOPICS.iter().map(|(t, ty)| spec(t, ty, 10)));
        }
        let faults = Arc::new(InputFaults::default());
        let (joints_tx, joints_rx) = rtrb::RingBuffer::<JointInput>::new(256);
        let (commands_tx, commands_rx) = rtrb::RingBuffer::<CommandOut>::new(256);
        let (state_tx, state_rx) = bounded::<Record>(4096);
        // The joint-state reader's end goes into the pump; filled in after start.
        let (joint_end_tx, joint_end_rx) = bounded::<ReaderEnd>(1);
        let (names_tx, names_rx) = bounded::<Vec<String>>(1);
        let pump = NodePump {
            joint_end: None,
            joint_end_rx,
            joints: joints_tx,
            commands: commands_rx,
            state: state_rx,
            names: joint_names,
            command_type: config.command_type,
            faults: Arc::clone(&faults),
            buf: Vec::new(),
            point_names: Vec::new(),
            point_names_rx: names_rx,
        };
        let (peer, mut ends, _inputs) =
            Peer::start(config, &config.node_name, readers, writers, pump.boxed())?;
        let joint_end = ends.pop();
        let infos = ends.pop();
        let images = ends.pop();
        if let Some(end) = joint_end {
            let _ = joint_end_tx.send(end);
        }
        Ok(CaNode {
            peer,
            images,
            infos,
            joints: Some(joints_rx),
            commands: Some(commands_tx),
            faults,
            state: config.publish_state.then_some(state_tx),
            point_names: names_tx,
        })
    }

    /// The control point names `/ca/distances` carries (known once perception is built).
    pub fn set_point_names(&self, names: Vec<String>) {
        let _ = self.point_names.try_send(names);
    }

    /// Waits up to `timeout_s` for the first good joint state, a camera_info and a depth
    /// image; no command is sent before (the session has not started).
    pub fn wait_for_inputs(
        &mut self,
        timeout_s: f64,
        topics: &str,
    ) -> Result<FirstInputs, Ros2Error> {
        let start = std::time::Instant::now();
        let (mut q0, mut info, mut image) = (None, None, false);
        while start.elapsed().as_secs_f64() < timeout_s {
            if let Some(j) = self.joints.as_mut() {
                while let Ok(input) = j.pop() {
                    if let JointInput::Good(q) = input {
                        q0 = Some(q);
                    }
                }
            }
            if let Some(p) = self.infos.as_ref().and_then(ReaderEnd::newest) {
                if let Ok(i) = ca_record::wire::decode_camera_info(&p.0) {
                    info = Some(i);
                }
                if let Some(e) = &self.infos {
                    e.give_back(p);
                }
            }
            image |= self.images.as_ref().is_some_and(|e| !e.samples.is_empty());
            if let (Some(q0_rad), Some(info), true) = (q0, info.clone(), image) {
                return Ok(FirstInputs { q0_rad, info });
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        let missing: Vec<&str> = [
            (q0.is_none(), "joint state"),
            (info.is_none(), "camera_info"),
            (!image, "depth image"),
        ]
        .iter()
        .filter(|(m, _)| *m)
        .map(|(_, n)| *n)
        .collect();
        Err(Ros2Error::NoInput {
            missing: missing.join(", "),
            waited_s: timeout_s,
            topics: topics.to_string(),
        })
    }

    /// The depth source and the robot backend for the driver (once).
    #[allow(clippy::too_many_arguments)]
    pub fn take_parts(
        &mut self,
        camera: Camera,
        world_from_camera: Isometry3<f64>,
        first: &FirstInputs,
        stale_image_ns: u64,
        frame_period_ns: u64,
        joint_timeout_ns: u64,
        command_every_n: u64,
    ) -> Option<(DdsDepthSource, DdsRobot)> {
        let mut source = DdsDepthSource::new(
            self.images.take()?,
            self.infos.take()?,
            camera,
            world_from_camera,
            Arc::clone(&self.faults),
            stale_image_ns,
            frame_period_ns,
        );
        source.set_info_size((first.info.width, first.info.height));
        let robot = DdsRobot::new(
            self.joints.take()?,
            self.commands.take()?,
            first.q0_rad,
            joint_timeout_ns,
            command_every_n,
            Arc::clone(&self.faults),
        );
        Some((source, robot))
    }
}

/// The node's work on the DDS thread besides moving samples.
struct NodePump {
    joint_end: Option<ReaderEnd>,
    joint_end_rx: Receiver<ReaderEnd>,
    joints: rtrb::Producer<JointInput>,
    commands: rtrb::Consumer<CommandOut>,
    state: Receiver<Record>,
    names: [String; 7],
    command_type: CommandType,
    faults: Arc<InputFaults>,
    buf: Vec<u8>,
    point_names: Vec<String>,
    point_names_rx: Receiver<Vec<String>>,
}

impl NodePump {
    fn boxed(mut self) -> Pump {
        Box::new(move |send| self.turn(send))
    }

    fn turn(&mut self, send: &mut dyn FnMut(usize, Encoded)) -> bool {
        if self.joint_end.is_none() {
            self.joint_end = self.joint_end_rx.try_recv().ok();
        }
        let mut busy = false;
        if let Some(end) = &self.joint_end {
            for p in end.samples.try_iter() {
                busy = true;
                let input = match ca_record::wire::decode_joint_state(&p.0) {
                    Ok(js) => match positions_by_name(&js.names, &js.position_rad, &self.names) {
                        Ok(q) => JointInput::Good(q),
                        Err((fault, detail)) => {
                            self.faults.raise(fault, &detail);
                            JointInput::Refused
                        }
                    },
                    Err(e) => {
                        self.faults.raise(
                            InputFault::MalformedJointState,
                            &format!("{} at byte {}", e.what, e.offset),
                        );
                        JointInput::Refused
                    }
                };
                end.give_back(p);
                let _ = self.joints.push(input);
            }
        }
        while let Ok(c) = self.commands.pop() {
            busy = true;
            match self.command_type {
                CommandType::ForwardPosition => float64_multi_array(&c.position_rad, &mut self.buf),
                CommandType::JointTrajectory => joint_trajectory(
                    &self.names,
                    &c.position_rad,
                    &c.velocity_rad_s,
                    c.period_ns,
                    &mut self.buf,
                ),
            }
            send(0, Encoded(self.buf.clone()));
        }
        if let Ok(names) = self.point_names_rx.try_recv() {
            self.point_names = names;
        }
        for record in self.state.try_iter() {
            busy = true;
            let writer = match record {
                Record::ControlState(_) => 1,
                Record::Fault(_) => 2,
                Record::Distances(_) => 3,
                Record::Markers(_) => 4,
                Record::Tf(_) => 5,
                _ => continue,
            };
            let names = WireNames {
                world_frame: "world",
                camera_frame: "camera_depth_optical_frame",
                joint_names: &self.names,
                control_point_names: &self.point_names,
            };
            encode_record(&record, &names, &mut self.buf);
            send(writer, Encoded(self.buf.clone()));
        }
        busy
    }
}
