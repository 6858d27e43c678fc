"""What the model's joint-speed limit ``qd_limit`` costs a step, per plant (issue 24, item 2).

    python benchmarks/bench_speed_limit.py [--steps N] [--repeats R] [--plants ...]

TrackLine-v0 in torque mode at 100 Hz under uniform random actions (seed 0), the ``step`` calls
timed alone, without a limit (the default, inf) and with ``qd_limit`` = 10 rad/s on every joint
(which random full torques reach): env steps per second, the median of ``--repeats`` runs, the
two settings alternating in fresh processes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
from pathlib import Path

from bench_friction import TIMED_STEPS  # the same timing loop (the script runs from benchmarks/)

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import cobot7_env.envs  # registers the IDs
from cobot7_env.model import Model
plant, limit, steps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
model = Model.default().replace(qd_limit=np.full(7, limit))
env = gym.make("cobot7/TrackLine-v0", plant=plant, model=model, control="torque")
""" + TIMED_STEPS


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plants", nargs="+", default=["pybullet", "mujoco", "ideal", "fmu"])
    args = ap.parse_args(argv)
    limits = ("inf", "10")
    rates: dict[tuple[str, str], list[float]] = {}
    for _ in range(args.repeats):
        for plant in args.plants:
            for limit in limits:
                out = subprocess.run([sys.executable, "-c", _CHILD, plant, limit, str(args.steps)], cwd=ROOT,
                                     capture_output=True, text=True, check=True)
                rates.setdefault((plant, limit), []).append(float(json.loads(out.stdout.strip().splitlines()[-1])))
    cpu = platform.processor() or platform.machine()
    if Path("/proc/cpuinfo").exists():
        cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                    if ln.startswith("model name")), cpu)
    print(f"{cpu}, {os.cpu_count()} cores; median env steps/s of {args.repeats} runs\n")
    print("| plant | no limit | qd_limit 10 rad/s | ratio |\n|---|---|---|---|")
    for plant in args.plants:
        free, limited = (statistics.median(rates[(plant, k)]) for k in limits)
        print(f"| {plant} | {free:,.0f} | {limited:,.0f} | {limited / free:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
