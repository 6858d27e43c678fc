"""The paper's controller at 1 kHz: us per tick (one RK4 CLIK step of eq. 19 + one computed-torque
evaluation of eq. 25), compiled and numpy-reference ticks in the same run, and the wall time of
`cobot7 reproduce`.

The reference samples (eta_d, eta_d_dot at t, t + dt/2, t + dt) are computed before the loop:
trajectory sampling is the planner's job, not the controller's. One tick:

    q_c(t + dt), qdot_c(t) = RK4 step of eq. (19) from q_c(t)    (ik.clik_rk4_step; the reference
                                                                   tick: 4 x clik_rate_ref + RK4)
    set_goal(q_c(t), qdot_c(t), (qdot_c(t) - qdot_c(t - dt)) / dt)
    tau = run_controller(q, qd)                                   (computed torque, eq. 25)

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

from cobot7_env.motion import clik as ik  # noqa: E402
from cobot7_env.motion.control import ComputedTorqueController  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.experiments.reproduce import reproduce  # noqa: E402
from cobot7_env.motion.cases import paper_case, start_configuration  # noqa: E402

DT = 1e-3


def reference_samples(traj, n: int):
    """(n, 3, 6) eta_d and eta_d_dot at t, t + dt/2, t + dt for t = k dt, k < n."""
    t = np.arange(n) * DT
    E, V = np.empty((n, 3, 6)), np.empty((n, 3, 6))
    for j, s in enumerate((0.0, DT / 2, DT)):
        e, v, _ = traj.sample(t + s)
        E[:, j], V[:, j] = e, v
    return E, V


def rk4_step_ref(model, q, E, V, cfg):
    """The numpy reference tick (ik.clik_rk4_step_ref)."""
    return ik.clik_rk4_step_ref(model, q, E, V, cfg, DT)


def run_ticks(model, cfg, step, E, V, q0, ticks: int):
    """Per-tick times (ns) and the CLIK joint path, looping over the samples (restart every len(E))."""
    ctl = ComputedTorqueController(model)
    n = len(E)
    q = q0.copy()
    qd_prev = np.zeros(7)
    qd_meas = np.zeros(7)
    samples = np.empty(ticks, dtype=np.int64)
    path = np.empty((min(ticks, n), 7))
    clock = time.perf_counter_ns
    for k in range(ticks):
        i = k % n
        t0 = clock()
        q_next, qd_cmd, _ = step(model, q, E[i], V[i], cfg)
        ctl.set_goal(q, qd_cmd, (qd_cmd - qd_prev) / DT)
        ctl.run_controller(q, qd_meas)
        samples[k] = clock() - t0
        if k < len(path):
            path[k] = q
        qd_prev = qd_cmd
        q = q_next if (k + 1) % n else q0.copy()
    return samples, path


def stats(ns):
    us = ns / 1e3
    q1, med, q3 = np.percentile(us, [25, 50, 75])
    return med, q3 - q1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--no-reproduce", action="store_true")
    args = ap.parse_args()
    model = Model.default()
    traj = paper_case("line")
    cfg = ik.ClikConfig()
    E, V = reference_samples(traj, 3000)
    q0 = start_configuration(model, "line")

    def fast(model, q, E, V, cfg):
        return ik.clik_rk4_step(model, q, E, V, cfg, DT)

    fast_ns, fast_path = run_ticks(model, cfg, fast, E, V, q0, args.ticks)
    ref_ns, ref_path = run_ticks(model, cfg, rk4_step_ref, E, V, q0, min(args.ticks, 3000))
    m = min(len(fast_path), len(ref_path))
    dq = float(np.abs(fast_path[:m] - ref_path[:m]).max())
    f_med, f_iqr = stats(fast_ns)
    r_med, r_iqr = stats(ref_ns)
    print(f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{args.ticks} ticks\n")
    print("| what | median | IQR | target |")
    print("|---|---:|---:|---:|")
    print(f"| controller tick, compiled CLIK step (ik.clik_rk4_step) + computed torque, us | "
          f"{f_med:.1f} | {f_iqr:.1f} | 100 |")
    print(f"| controller tick, numpy reference (4 x clik_rate_ref + RK4) + computed torque, us | "
          f"{r_med:.1f} | {r_iqr:.1f} | |")
    print(f"| speed-up of the tick, reference / compiled | {r_med / f_med:.1f}x | | |")
    one_fast = time_one(lambda *a: ik.clik_rate(*a), model, cfg)
    one_ref = time_one(lambda *a: ik.clik_rate_ref(*a), model, cfg)
    ctl = ComputedTorqueController(model)
    ctl.set_goal(q0)
    one_ct = time_call(lambda: ctl.run_controller(q0, np.zeros(7)))
    print(f"| one clik_rate evaluation (eq. 19), compiled / reference, us | {one_fast:.1f} / "
          f"{one_ref:.1f} | | |")
    print(f"| one computed-torque evaluation (run_controller), us | {one_ct:.1f} | | |")
    print(f"| max joint difference, compiled vs reference CLIK path over {m} ticks, rad | {dq:.1e} | | |")
    if not args.no_reproduce:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            reproduce(tmp, log=lambda *_: None)
            print(f"| `cobot7 reproduce` wall time, s | {time.perf_counter() - t0:.1f} | | < 60 |")


def time_call(fn, n: int = 3000) -> float:
    ts = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        ts[i] = time.perf_counter_ns() - t0
    return float(np.median(ts) / 1e3)


def time_one(rate, model, cfg) -> float:
    q = start_configuration(model, "line")
    e, v, _ = paper_case("line").sample(1.0)
    return time_call(lambda: rate(model, q, e, v, cfg))


if __name__ == "__main__":
    main()
