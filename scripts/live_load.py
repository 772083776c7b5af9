#!/usr/bin/env python3
"""The realtime lab session with the live view and no client, one reading client, one
stalled client (and, as a baseline, without the live view), interleaved in one invocation;
one row per run: deadline misses, loop period p50/p99/max, frames, live_dropped.

    python3 scripts/live_load.py [--python target/python/venv/bin/python]
        [--daemon target/debug/ca-daemon] [--rounds 3] [--duration-s 10] [--set KEY=VALUE]...

Each session runs inside its own network namespace (`unshare -n`, only `lo` up; needs root)
through tests/python/live_session.py, the same driver as the tests; --python must have the
pinned packages of tests/python/requirements.txt (the tests' own environment, made by
`cargo test -p ca-daemon --test live`, has them). Builds nothing. Not part of the test
suite: it takes 4 × rounds × duration seconds.
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODES = ["off", "none", "read", "stall"]


def run(args, mode, summary):
    daemon = [args.daemon, "config/lab.toml", "--clock", "realtime", "--no-record", "-q",
              "--duration-s", str(args.duration_s)]
    for item in args.set:
        daemon += ["--set", item]
    if mode == "off":
        inner = daemon + ["--summary-json", str(summary)]
    else:
        inner = [args.python, "tests/python/live_session.py", mode, str(args.duration_s),
                 str(summary), "--"] + daemon
    cmd = ["unshare", "-n", "--", "sh", "-c", 'ip link set lo up && exec "$@"', "sh"] + inner
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                          timeout=args.duration_s * 3 + 60)
    if done.returncode != 0:
        sys.exit(f"{mode}: {' '.join(cmd)} failed: {done.stderr.strip()}")
    return json.loads(Path(summary).read_text())


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--python", default="target/python/venv/bin/python")
    p.add_argument("--daemon", default="target/debug/ca-daemon")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--duration-s", type=float, default=10.0)
    p.add_argument("--set", action="append", default=[])
    args = p.parse_args()
    print("| round | live client | deadline misses | loop p50 / p99 / max µs | frames | live_dropped |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for mode in MODES:
                s = run(args, mode, Path(tmp) / f"{mode}-{r}.json")
                lp = s["loop_period_us"]
                dropped = s.get("live_dropped")
                print(f"| {r + 1} | {mode} | {s['deadline_misses']} | "
                      f"{lp['p50']:.0f} / {lp['p99']:.0f} / {lp['max']:.0f} | {s['frames']} | "
                      f"{'—' if dropped is None else dropped} |", flush=True)


if __name__ == "__main__":
    main()
