#!/usr/bin/env python3
"""Runs the realtime lab session several times unloaded and several times under busy
processes, in one invocation, and prints one row per run: late cycles, perception p50/p99,
faults, collisions, ground-truth minimum distance, and what the threads were granted.

    python3 scripts/load_test.py [--daemon target/debug/ca-daemon] [--runs 5] [--busy 2]
                                 [--duration-s 20] [--config config/lab.toml] [--set KEY=VALUE]...

The busy processes are plain CPU spinners at normal priority (as a build, a logger or a
browser on the robot PC would be). The script starts them itself before each loaded run and
stops them by process id after it; each also ends by itself after the run's time plus a
margin, so none outlives the script even if it is killed. Builds nothing: run
`cargo build --bin ca-daemon` first (or pass --daemon). Not part of the test suite: it takes
2 × runs × duration seconds.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

SPINNER = "import time\nend = time.monotonic() + {limit}\nwhile time.monotonic() < end:\n    pass\n"


def start_busy(count, limit_s):
    """`count` CPU spinners, each ending by itself after `limit_s` seconds."""
    code = SPINNER.format(limit=float(limit_s))
    return [subprocess.Popen([sys.executable, "-c", code]) for _ in range(count)]


def stop_busy(procs):
    for p in procs:
        if p.poll() is None:
            os.kill(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait()


def run_session(args, summary_path):
    cmd = [args.daemon, args.config, "--no-record", "-q", "--duration-s", str(args.duration_s),
           "--summary-json", str(summary_path)]
    for item in args.set:
        cmd += ["--set", item]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=args.duration_s * 3 + 60)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed: {done.stderr.strip()}")
    return json.loads(summary_path.read_text())


def granted(summary):
    sched = summary.get("scheduling") or {}
    threads = sched.get("threads", {})
    roles = sorted({role.split("-")[0]: g["policy"] for role, g in threads.items()}.items())
    text = ", ".join(f"{role} {policy}" for role, policy in roles)
    return text + (", mlock" if sched.get("memory_locked") else "")


def row(load, i, s):
    gt = s["ground_truth_min_distance_m"]
    p = s["perception_time_us"]
    return (f"| {load} | {i} | {s['deadline_misses']} | {p['p50']:.0f} | {p['p99']:.0f} | "
            f"{s['faults']['total']} | {s['collisions']} | "
            f"{'none' if gt is None else f'{gt:+.3f}'} | {granted(s)} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--daemon", default="target/debug/ca-daemon")
    parser.add_argument("--config", default="config/lab.toml")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--busy", type=int, default=2, help="busy processes in the loaded runs")
    parser.add_argument("--duration-s", type=float, default=20.0)
    parser.add_argument("--set", action="append", default=[], help="config override, repeatable")
    args = parser.parse_args()
    if not Path(args.daemon).exists():
        sys.exit(f"{args.daemon} not found: run `cargo build --bin ca-daemon` first")

    print(f"{args.runs} runs unloaded, then {args.runs} under {args.busy} busy processes, "
          f"{args.duration_s:g} s each ({args.config})", file=sys.stderr)
    print("| load | run | late cycles | perception p50 µs | perception p99 µs | faults | "
          "collisions | ground-truth min m | granted |")
    print("|---|---|---|---|---|---|---|---|---|")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for load in ("unloaded", f"{args.busy} busy"):
            results[load] = []
            for i in range(1, args.runs + 1):
                busy = start_busy(args.busy, args.duration_s + 30) if load != "unloaded" else []
                try:
                    s = run_session(args, Path(tmp) / f"{load}-{i}.json")
                finally:
                    stop_busy(busy)
                results[load].append(s)
                print(row(load, i, s), flush=True)
    for load, runs in results.items():
        p99 = max(s["perception_time_us"]["p99"] for s in runs)
        gts = [s["ground_truth_min_distance_m"] for s in runs if s["ground_truth_min_distance_m"] is not None]
        print(f"{load}: worst perception p99 {p99:.0f} µs, collisions "
              f"{sum(s['collisions'] for s in runs)}, smallest ground-truth distance "
              f"{min(gts) if gts else float('nan'):+.3f} m, late cycles "
              f"{sum(s['deadline_misses'] for s in runs)}", file=sys.stderr)


if __name__ == "__main__":
    main()
