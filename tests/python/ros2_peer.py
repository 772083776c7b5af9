"""A ROS 2 camera and robot played by a third-party DDS (Cyclone DDS from PyPI) against
`ca-daemon node` (crates/ca-daemon/tests/ros2.rs runs it).

Publishes depth images (16UC1 mm or 32FC1 m, rows padded), camera_info and joint states
(names shuffled, one extra joint, integrated from the commands received: a perfect position
controller), in phases given on the command line; records every command it receives and
whether node /ca appeared in ros_discovery_info; prints one JSON object at the end.

Usage: ros2_peer.py FRAMES.json OUT.json  (FRAMES.json: width, height, fx, fy, cx, cy, q0,
joint_names, frames {name: path of raw little-endian u16 mm}, phases [[seconds, frame name,
variant], ...]). Variants: good16, good32, wrong_encoding, big_endian, info_mismatch,
missing_joint, nan_joint, stale_image.
"""
import json
import math
import os
import random
import sys
import time
from dataclasses import dataclass

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, char, float64, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    x_offset: uint32
    y_offset: uint32
    height: uint32
    width: uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    header: Header
    height: uint32
    width: uint32
    distortion_model: str
    d: sequence[float64]
    k: array[float64, 9]
    r: array[float64, 9]
    p: array[float64, 12]
    binning_x: uint32
    binning_y: uint32
    roi: RegionOfInterest


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str
    size: uint32
    stride: uint32


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension]
    data_offset: uint32


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout
    data: sequence[float64]


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class ControlPointDistance(IdlStruct, typename="ca_msgs::msg::dds_::ControlPointDistance_"):
    name: str
    min_distance_m: float64
    closest_point_in_world: Point
    repulsive_in_world: Vector3
    obstacle_velocity_in_world: Vector3
    pixels_in_range: uint32


@dataclass
class ControlPointDistances(IdlStruct, typename="ca_msgs::msg::dds_::ControlPointDistances_"):
    header: Header
    points: sequence[ControlPointDistance]


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]


XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)


def stamp(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def image_msg(mm, width, height, variant, now_ns):
    """The frame `mm` (u16 mm, height × width) in `variant`'s encoding, rows padded."""
    if variant == "good32":
        pixels = (mm.astype("<f4") * np.float32(1e-3))
        pixels[mm == 0] = np.nan
        encoding, bpp = "32FC1", 4
    else:
        pixels = mm.astype("<u2")
        encoding, bpp = "16UC1", 2
    if variant == "big_endian":
        pixels = pixels.astype(">u2")
    if variant == "wrong_encoding":
        encoding = "rgb8"
    pad = 12  # bytes of padding after each row
    step = width * bpp + pad
    rows = np.zeros((height, step), dtype=np.uint8)
    rows[:, : width * bpp] = pixels.view(np.uint8).reshape(height, width * bpp)
    t = now_ns - (1_000_000_000 if variant == "stale_image" else 0)
    return Image(
        header=Header(stamp=stamp(t), frame_id="camera_depth_optical_frame"),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=1 if variant == "big_endian" else 0,
        step=step,
        data=rows.tobytes(),
    )


def camera_info_msg(cfg, variant, now_ns):
    w = cfg["width"] + (2 if variant == "info_mismatch" else 0)
    fx, fy, cx, cy = cfg["fx"], cfg["fy"], cfg["cx"], cfg["cy"]
    return CameraInfo(
        header=Header(stamp=stamp(now_ns), frame_id="camera_depth_optical_frame"),
        height=cfg["height"],
        width=w,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x=0,
        binning_y=0,
        roi=RegionOfInterest(0, 0, 0, 0, False),
    )


def joint_state_msg(names, q, variant, now_ns, rng):
    order = list(range(len(names)))
    rng.shuffle(order)
    n = [names[i] for i in order] + ["gripper_finger_joint"]
    p = [q[i] for i in order] + [0.01]
    if variant == "missing_joint":
        n, p = n[1:], p[1:]
    if variant == "nan_joint":
        p[0] = math.nan
    return JointState(
        header=Header(stamp=stamp(now_ns), frame_id=""),
        name=n,
        position=p,
        velocity=[0.0] * len(p),
        effort=[],
    )


def main():
    cfg = json.load(open(sys.argv[1]))
    out_path = sys.argv[2]
    w, h = cfg["width"], cfg["height"]
    frames = {
        k: np.fromfile(v, dtype="<u2").reshape(h, w) for k, v in cfg["frames"].items()
    }
    names = cfg["joint_names"]
    q = list(cfg["q0"])
    rng = random.Random(7)

    dp = DomainParticipant(int(os.environ.get("ROS_DOMAIN_ID", "0")))
    sensor_qos = Qos(
        Policy.Reliability.BestEffort,
        Policy.History.KeepLast(1),
        Policy.Durability.Volatile,
        XCDR1,
    )
    command_qos = Qos(
        Policy.Reliability.Reliable(max_blocking_time=0), Policy.History.KeepLast(1000), XCDR1
    )
    graph_qos = Qos(
        Policy.Reliability.Reliable(max_blocking_time=0),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(1),
        XCDR1,
    )
    img_w = DataWriter(dp, Topic(dp, "rt/camera/depth/image_raw", Image), sensor_qos)
    info_w = DataWriter(dp, Topic(dp, "rt/camera/depth/camera_info", CameraInfo), sensor_qos)
    js_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), sensor_qos)
    cmd_r = DataReader(
        dp, Topic(dp, "rt/forward_position_controller/commands", Float64MultiArray), command_qos
    )
    dist_r = DataReader(
        dp, Topic(dp, "rt/ca/distances", ControlPointDistances), command_qos
    )
    tf_r = DataReader(dp, Topic(dp, "rt/tf", TFMessage), command_qos)
    tf_frames = set()
    tf_count = 0
    graph_r = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo), graph_qos)

    commands = []  # (phase index, monotonic s, values)
    distances = []  # (phase index, nearest control-point distance or None, point names)
    nodes_seen = set()
    phases = cfg["phases"]
    start = time.monotonic()
    phase_starts = []
    next_frame = next_js = start
    t_end = start + sum(p[0] for p in phases)
    k = 0
    phase_end = start + phases[0][0]
    phase_starts.append(0.0)
    while True:
        now = time.monotonic()
        if now >= phase_end:
            k += 1
            if k >= len(phases):
                break
            phase_end += phases[k][0]
            phase_starts.append(now - start)
        _, frame_name, variant = phases[k]
        now_ns = time.time_ns()
        if now >= next_frame:
            next_frame += 1.0 / 30.0
            info_w.write(camera_info_msg(cfg, variant, now_ns))
            img_w.write(image_msg(frames[frame_name], w, h, variant, now_ns))
        if now >= next_js:
            next_js += 0.01
            js_w.write(joint_state_msg(names, q, variant, now_ns, rng))
        for c in cmd_r.take(N=200):
            if not isinstance(c, Float64MultiArray):
                continue  # a writer went away (InvalidSample)
            values = list(c.data)
            commands.append((k, now - start, values))
            if len(values) == 7 and all(math.isfinite(v) for v in values):
                q = values
        for d in dist_r.take(N=10):
            if not isinstance(d, ControlPointDistances):
                continue
            finite = [p.min_distance_m for p in d.points if math.isfinite(p.min_distance_m)]
            distances.append((k, min(finite) if finite else None, [p.name for p in d.points]))
        for m in tf_r.take(N=10):
            if isinstance(m, TFMessage):
                tf_count += 1
                tf_frames.update((t.header.frame_id, t.child_frame_id) for t in m.transforms)
        for info in graph_r.take(N=10):
            if not isinstance(info, ParticipantEntitiesInfo):
                continue
            for n in info.node_entities_info_seq:
                nodes_seen.add(n.node_namespace.rstrip("/") + "/" + n.node_name)
        time.sleep(0.001)

    per_phase = []
    for i, p in enumerate(phases):
        cs = [c for c in commands if c[0] == i]
        vals = np.array([c[2] for c in cs]) if cs else np.zeros((0, 7))
        per_phase.append({
            "seconds": p[0],
            "frame": p[1],
            "variant": p[2],
            "commands": len(cs),
            "first": vals[0].tolist() if len(vals) else None,
            "last": vals[-1].tolist() if len(vals) else None,
            "max_step": float(np.abs(np.diff(vals, axis=0)).max()) if len(vals) > 1 else 0.0,
            "distances": len([d for d in distances if d[0] == i]),
            "nearest_m": min(
                (d[1] for d in distances if d[0] == i and d[1] is not None), default=None
            ),
        })
    all_vals = np.array([c[2] for c in commands]) if commands else np.zeros((0, 7))
    json.dump({
        "nodes_seen": sorted(nodes_seen),
        "commands": len(commands),
        "lengths": sorted({len(c[2]) for c in commands}),
        "all_finite": bool(np.isfinite(all_vals).all()) if len(all_vals) else True,
        "min": all_vals.min(axis=0).tolist() if len(all_vals) else None,
        "max": all_vals.max(axis=0).tolist() if len(all_vals) else None,
        "first_command_s": commands[0][1] if commands else None,
        "point_names": distances[0][2] if distances else [],
        "tf_messages": tf_count,
        "tf_frames": sorted(f"{p}>{c}" for p, c in tf_frames),
        "phases": per_phase,
    }, open(out_path, "w"))


if __name__ == "__main__":
    main()
