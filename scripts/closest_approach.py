#!/usr/bin/env python3
"""Perceived minus true robot–human distance at the closest approach of a recorded session
(issue 17): the time of the smallest ground-truth robot–human distance (/sim/ground_truth
human_m), the smallest perceived control-point distance of the latest /ca/distances message
at or before it, and their difference.

    target/python/venv/bin/python scripts/closest_approach.py RECORDING.mcap

Uses the pinned `mcap` and `mcap-ros2-support` of tests/python/requirements.txt.
"""
import math
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path):
    reader = make_reader(open(path, "rb"), decoder_factories=[DecoderFactory()])
    perceived = None  # latest perceived minimum over the control points
    best = None  # (true, perceived, t)
    for _, channel, _, m in reader.iter_decoded_messages(
            topics=["/ca/distances", "/sim/ground_truth"]):
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if channel.topic == "/ca/distances":
            values = [p.min_distance_m for p in m.points if not math.isnan(p.min_distance_m)]
            perceived = min(values) if values else None
        elif not math.isnan(m.human_m) and perceived is not None:
            if best is None or m.human_m < best[0]:
                best = (m.human_m, perceived, t)
    if best is None:
        sys.exit("no closest approach: no ground truth with a perceived distance")
    true_m, perceived_m, t = best
    print(f"closest approach at {t:.3f} s: true {true_m:+.3f} m, perceived {perceived_m:+.3f} m, "
          f"perceived - true {perceived_m - true_m:+.3f} m")


if __name__ == "__main__":
    main(sys.argv[1])
