"""Write a small ROS 2 MCAP bag with `rosbags` (a third-party writer) and print its values.

Usage: python3 tests/python/write_rosbags_bag.py OUT_DIR   (OUT_DIR must not exist)

Topics (Humble types, rosbags' own CDR serializer and MCAP storage):
  /camera/depth/image_rect_raw   sensor_msgs/msg/Image 16UC1 (mm), 3 frames, row padding
  /camera/depth_f32/image        sensor_msgs/msg/Image 32FC1 (m), 2 frames, NaN/inf/-1 pixels
  /camera/depth/camera_info      sensor_msgs/msg/CameraInfo
  /joint_states                  sensor_msgs/msg/JointState, 7 joints, 5 messages
Also writes OUT_DIR/expected.json with the same JSON it prints. Values are deterministic.
"""
import json
import sys

from _common import exact, require_packages

require_packages()

import numpy as np  # noqa: E402
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

W, H = 12, 8


def main():
    out_dir = sys.argv[1]
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Image, Info = T["sensor_msgs/msg/Image"], T["sensor_msgs/msg/CameraInfo"]
    Joint, Roi = T["sensor_msgs/msg/JointState"], T["sensor_msgs/msg/RegionOfInterest"]

    def header(ns, frame="camera_depth_optical_frame"):
        return Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame)

    expected = {"depth_u16": [], "depth_f32": [], "joint_states": []}
    t0 = 1_700_000_000_000_000_000
    with Writer(out_dir, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        c16 = writer.add_connection("/camera/depth/image_rect_raw", Image.__msgtype__, typestore=ts)
        c32 = writer.add_connection("/camera/depth_f32/image", Image.__msgtype__, typestore=ts)
        cinfo = writer.add_connection("/camera/depth/camera_info", Info.__msgtype__, typestore=ts)
        cjs = writer.add_connection("/joint_states", Joint.__msgtype__, typestore=ts)

        k = [570.3, 0.0, 5.5, 0.0, 571.1, 3.5, 0.0, 0.0, 1.0]
        info = Info(header=header(t0), height=H, width=W, distortion_model="plumb_bob",
                    d=np.zeros(5), k=np.array(k), r=np.eye(3).flatten(),
                    p=np.array([570.3, 0, 5.5, 0, 0, 571.1, 3.5, 0, 0, 0, 1, 0], dtype=float),
                    binning_x=0, binning_y=0,
                    roi=Roi(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
        writer.write(cinfo, t0, ts.serialize_cdr(info, Info.__msgtype__))
        expected["camera_info"] = {"k": [exact(v) for v in k], "width": W, "height": H}

        for i in range(5):
            stamp = t0 + i * 10_000_000
            names = [f"lwr_joint_{j + 1}" for j in range(7)]
            pos = [0.1 * j - 0.05 * i for j in range(7)]
            vel = [0.01 * i] * 7
            msg = Joint(header=header(stamp, ""), name=names, position=np.array(pos),
                        velocity=np.array(vel), effort=np.array([], dtype=float))
            # Logged 1 ms after the stamp, like a real recorder.
            writer.write(cjs, stamp + 1_000_000, ts.serialize_cdr(msg, Joint.__msgtype__))
            expected["joint_states"].append(
                {"stamp_ns": stamp, "name": names, "position": [exact(v) for v in pos],
                 "velocity": [exact(v) for v in vel]})

        for i in range(3):
            stamp = t0 + i * 33_333_333
            mm = ((np.arange(W * H, dtype=np.uint32) * 97 + 400 + 1000 * i) % 65536).astype("<u2")
            mm[::7] = 0
            step = W * 2 + 4  # rows padded by 4 bytes
            rows = np.zeros((H, step), dtype=np.uint8)
            rows[:, : W * 2] = mm.reshape(H, W).view(np.uint8).reshape(H, W * 2)
            msg = Image(header=header(stamp), height=H, width=W, encoding="16UC1",
                        is_bigendian=0, step=step, data=rows.flatten())
            writer.write(c16, stamp + 2_000_000, ts.serialize_cdr(msg, Image.__msgtype__))
            expected["depth_u16"].append({"stamp_ns": stamp, "log_time_ns": stamp + 2_000_000,
                                          "width": W, "height": H,
                                          "values": [int(v) for v in mm]})

        for i in range(2):
            stamp = t0 + 5_000_000 + i * 33_333_333
            m = (0.5 + np.arange(W * H, dtype=np.float32) * 0.013 + i).astype("<f4")
            m[3], m[4], m[5] = np.nan, np.inf, -1.0
            msg = Image(header=header(stamp), height=H, width=W, encoding="32FC1",
                        is_bigendian=0, step=W * 4, data=m.view(np.uint8))
            writer.write(c32, stamp + 2_000_000, ts.serialize_cdr(msg, Image.__msgtype__))
            expected["depth_f32"].append({
                "stamp_ns": stamp, "log_time_ns": stamp + 2_000_000, "width": W, "height": H,
                "values": [exact(v) for v in m]})

    text = json.dumps(expected)
    with open(f"{out_dir}/expected.json", "w") as f:
        f.write(text)
    sys.stdout.write(text + "\n")


if __name__ == "__main__":
    main()
