#!/usr/bin/env python3
"""Runs the touch, touch-two-cameras (issue 17) and sweep scenarios at three obstacle
speeds, with and without the velocity rotation (paper §IV), and prints a Markdown table of collisions, ground-truth
minimum distance, maximum tool displacement and the largest control-point speed (from the
measured joints; bounded by control.max_point_speed_m_s).

    python3 scripts/scenario_table.py [--daemon target/debug/ca-daemon]

With --distances: the sweep at 1.5 and 2.0 m/s and the touch at 0.8 m/s (rotation on), with
per-cycle distances on (perception.distance_rate_hz = 1000) and off (0): ground-truth minimum
distance and the largest joint jerk of the commands.

Builds nothing itself: run `cargo build --bin ca-daemon` first (or pass --daemon).
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CASES = [
    ("touch", "human.hand.max_speed_m_s", [0.3, 0.5, 0.8], "hand"),
    ("touch-two-cameras", "human.hand.max_speed_m_s", [0.3, 0.5, 0.8], "hand"),
    ("sweep", "ball.path.speed_m_s", [1.2, 1.5, 2.0], "ball"),
]


DISTANCE_CASES = [
    ("sweep", "ball.path.speed_m_s", 1.5, "ball"),
    ("sweep", "ball.path.speed_m_s", 2.0, "ball"),
    ("touch", "human.hand.max_speed_m_s", 0.8, "hand"),
]


def run(daemon, scenario, key, speed, rotation, workdir, extra=()):
    summary = Path(workdir) / f"{scenario}-{speed}-{rotation}-{len(extra)}.json"
    cmd = [
        daemon, f"config/scenarios/{scenario}.toml", "--no-record", "-q",
        "--summary-json", str(summary),
        "--set", f"{key}={speed}",
        "--set", f"perception.velocity_rotation={'true' if rotation else 'false'}",
        *extra,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed: {done.stderr.strip()}")
    return json.loads(summary.read_text())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--daemon", default="target/debug/ca-daemon")
    parser.add_argument("--distances", action="store_true",
                        help="per-cycle distances on/off instead of the rotation table")
    args = parser.parse_args()
    if args.distances:
        distance_table(args.daemon)
        return
    print("| scenario | obstacle speed | rotation | collisions | ground-truth min distance "
          "| max tool displacement | max control-point speed |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as workdir:
        for scenario, key, speeds, what in CASES:
            for speed in speeds:
                for rotation in (False, True):
                    s = run(args.daemon, scenario, key, speed, rotation, workdir)
                    gt = s["ground_truth_min_distance_m"]
                    gt = "—" if gt is None else f"{gt:+.3f} m"
                    print(f"| {scenario} | {what} {speed} m/s | {'on' if rotation else 'off'} "
                          f"| {s['collisions']} | {gt} | {s['max_tool_displacement_m']:.3f} m "
                          f"| {s['max_control_point_speed_m_s']:.3f} m/s |",
                          flush=True)


def distance_table(daemon):
    print("| scenario | obstacle speed | distances | collisions | ground-truth min distance "
          "| max command joint jerk |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as workdir:
        for scenario, key, speed, what in DISTANCE_CASES:
            for rate, label in ((0, "per frame"), (1000, "per cycle")):
                extra = ("--set", f"perception.distance_rate_hz={rate}")
                s = run(daemon, scenario, key, speed, True, workdir, extra)
                gt = s["ground_truth_min_distance_m"]
                gt = "—" if gt is None else f"{gt:+.3f} m"
                print(f"| {scenario} | {what} {speed} m/s | {label} | {s['collisions']} | {gt} "
                      f"| {s['max_command_jerk_rad_s3']:.1f} rad/s³ |", flush=True)


if __name__ == "__main__":
    main()
