"""Microseconds per FK and Jacobian, single and batched, with PyBullet's on the same URDF.

    python benchmarks/bench_kinematics.py [--calls N]
"""
from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peers import pybullet_body, time_calls  # noqa: E402

from cobot7_env.model import kinematics as kin  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.model.robot import Robot  # noqa: E402
from cobot7_env.export.urdf import PYBULLET_LINK_INDEX, REVOLUTE_JOINT_INDEX  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5000)
    args = ap.parse_args()
    model, robot = Model.default(), Robot.default()
    rng = np.random.default_rng(0)
    pool = [(rng.uniform(model.q_min, model.q_max),) for _ in range(256)]
    batch = rng.uniform(model.q_min, model.q_max, size=(1000, 7))
    client, body = pybullet_body()
    ee = PYBULLET_LINK_INDEX["ee"]
    zeros = [0.0] * 7

    def pb_fk(q):
        for j, qi in zip(REVOLUTE_JOINT_INDEX, q):
            client.resetJointState(body, j, qi)
        return client.getLinkState(body, ee, computeForwardKinematics=True)

    rows = [
        ("FK, Robot.fk (C core)", "single", lambda q: robot.fk(q), pool, 1),
        ("FK, kinematics.fk (numpy)", "single", lambda q: kin.fk(model, q), pool, 1),
        ("FK, kinematics.fk (numpy), 1000 configs", "batch / config", lambda: kin.fk(model, batch), [()], 1000),
        ("FK, PyBullet resetJointState x7 + getLinkState", "single", pb_fk, pool, 1),
        ("Jacobian, Robot.jacobian (C core)", "single", lambda q: robot.jacobian(q), pool, 1),
        ("Jacobian, kinematics.geometric_jacobian (numpy)", "single", lambda q: kin.geometric_jacobian(model, q), pool, 1),
        ("Jacobian, Robot.analytic_jacobian (eq. 10)", "single", lambda q: robot.analytic_jacobian(q), pool, 1),
        ("Jacobian, PyBullet calculateJacobian", "single",
         lambda q: client.calculateJacobian(body, ee, [0, 0, 0], list(q), zeros, zeros), pool, 1),
    ]
    print(f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}\n")
    print("| what | kind | median (us) | IQR (us) |")
    print("|---|---|---:|---:|")
    for label, kind, fn, p, per in rows:
        t = time_calls(fn, p, args.calls if per == 1 else max(20, args.calls // 100)) / per
        q1, med, q3 = np.percentile(t, [25, 50, 75])
        print(f"| {label} | {kind} | {med:.2f} | {q3 - q1:.2f} |")


if __name__ == "__main__":
    main()
