#!/usr/bin/env python3
"""Runs the touch, touch-two-cameras (issue 17) and sweep scenarios at three obstacle
speeds, with and without the velocity rotation (paper §IV), and prints a Markdown table of collisions, ground-truth
minimum distance, maximum tool displacement and the largest control-point speed (from the
measured joints; bounded by control.max_point_speed_m_s).

    python3 scripts/scenario_table.py [--daemon target/debug/ca-daemon]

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


def run(daemon, scenario, key, speed, rotation, workdir):
    summary = Path(workdir) / f"{scenario}-{speed}-{rotation}.json"
    cmd = [
        daemon, f"config/scenarios/{scenario}.toml", "--no-record", "-q",
        "--summary-json", str(summary),
        "--set", f"{key}={speed}",
        "--set", f"perception.velocity_rotation={'true' if rotation else 'false'}",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed: {done.stderr.strip()}")
    return json.loads(summary.read_text())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--daemon", default="target/debug/ca-daemon")
    args = parser.parse_args()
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


if __name__ == "__main__":
    main()
