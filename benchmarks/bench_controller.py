"""The paper's controller at 1 kHz: us per tick (one RK4 CLIK step of eq. 19 + one computed-torque
evaluation of eq. 25), and the wall time of `cobot7 reproduce`.

    python benchmarks/bench_controller.py [--ticks N] [--no-reproduce]
"""
from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cobot7_env import ik  # noqa: E402
from cobot7_env.control import ComputedTorqueController  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.reproduce import reproduce, start_configuration  # noqa: E402
from cobot7_env.trajectory import paper_case  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--no-reproduce", action="store_true")
    args = ap.parse_args()
    model = Model.default()
    traj = paper_case("line")
    cfg = ik.ClikConfig()
    ctl = ComputedTorqueController(model)
    dt = 1e-3
    q = start_configuration(model, "line")
    qd_meas = np.zeros(7)
    samples = np.empty(args.ticks)
    clock = time.perf_counter_ns
    for k in range(args.ticks):
        t = (k % 3000) * dt
        t0 = clock()
        e0, v0, _ = traj.sample(t)
        eh, vh, _ = traj.sample(t + dt / 2)
        e1, v1, _ = traj.sample(t + dt)
        k1, _ = ik.clik_rate(model, q, e0, v0, cfg)
        k2, _ = ik.clik_rate(model, q + dt / 2 * k1, eh, vh, cfg)
        k3, _ = ik.clik_rate(model, q + dt / 2 * k2, eh, vh, cfg)
        k4, _ = ik.clik_rate(model, q + dt * k3, e1, v1, cfg)
        q_next = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ctl.set_goal(q_next, k4, (k4 - k1) / dt)
        ctl.run_controller(q, qd_meas)
        samples[k] = clock() - t0
        q = q_next if (k + 1) % 3000 else start_configuration(model, "line")
    us = samples / 1e3
    q1, med, q3 = np.percentile(us, [25, 50, 75])
    print(f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}\n")
    print("| what | median | IQR | target |")
    print("|---|---:|---:|---:|")
    print(f"| controller tick (RK4 CLIK step + computed torque), us | {med:.1f} | {q3 - q1:.1f} | 100 |")
    one = time_one_clik_rate(model, cfg)
    print(f"| one clik_rate evaluation (eq. 19), us | {one:.1f} | | |")
    if not args.no_reproduce:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            reproduce(tmp, log=lambda *_: None)
            print(f"| `cobot7 reproduce` wall time, s | {time.perf_counter() - t0:.1f} | | < 60 |")


def time_one_clik_rate(model, cfg) -> float:
    q = start_configuration(model, "line")
    e, v, _ = paper_case("line").sample(1.0)
    ts = []
    for _ in range(3000):
        t0 = time.perf_counter_ns()
        ik.clik_rate(model, q, e, v, cfg)
        ts.append(time.perf_counter_ns() - t0)
    return float(np.median(ts) / 1e3)


if __name__ == "__main__":
    main()
