"""Timing of the dynamics functions: median and IQR of microseconds per call, as a Markdown table.

    python benchmarks/bench_dynamics.py [--calls N]

Each sample times one call with time.perf_counter_ns (timer overhead, ~0.05 us, included), on a
pool of random in-limit states so that no branch or cache is favoured. "public" rows go through
cobot7_env.model.dynamics (input conversion and checks, output allocation); "raw C" rows call
cobot7_env._c7 directly with preallocated buffers; "ref" rows are the numpy references.
"""
from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from cobot7_env import _c7  # noqa: E402
from cobot7_env.model import dynamics as dyn  # noqa: E402
from cobot7_env.model import Model  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peers import pinocchio_model, pybullet_body, time_calls as _time  # noqa: E402

TARGETS_US = {"M": 30.0, "g": 30.0, "ID": 30.0, "C": 60.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000, help="timed calls per function")
    ap.add_argument("--ref-calls", type=int, default=200, help="timed calls per reference")
    args = ap.parse_args()

    model = Model.default()
    rng = np.random.default_rng(0)
    pool = [(rng.uniform(model.q_min, model.q_max), rng.uniform(-2, 2, 7), rng.uniform(-5, 5, 7))
            for _ in range(256)]
    taus = [dyn.rnea(model, q, qd, qdd) for q, qd, qdd in pool]
    p = dyn._params(model)
    M_out, v_out, v2_out = np.empty((7, 7)), np.empty(7), np.empty(7)

    m = model
    rows = [
        # (label, kind, fn, args)
        ("M (mass_matrix)", "public", lambda q: dyn.mass_matrix(m, q), [(s[0],) for s in pool]),
        ("C (compute_coriolis_matrix)", "public", lambda q, qd: dyn.compute_coriolis_matrix(m, q, qd),
         [s[:2] for s in pool]),
        ("g (compute_gravity)", "public", lambda q: dyn.compute_gravity(m, q), [(s[0],) for s in pool]),
        ("ID (rnea)", "public", lambda q, qd, qdd: dyn.rnea(m, q, qd, qdd), pool),
        ("FD (forward_dynamics)", "public", lambda q, qd, tau: dyn.forward_dynamics(m, q, qd, tau),
         [(s[0], s[1], t) for s, t in zip(pool, taus)]),
        ("rk4_step", "public", lambda q, qd, tau: dyn.rk4_step(m, q, qd, tau, 1e-3),
         [(s[0], s[1], t) for s, t in zip(pool, taus)]),
        ("kinetic_energy", "public", lambda q, qd: dyn.kinetic_energy(m, q, qd), [s[:2] for s in pool]),
        ("potential_energy", "public", lambda q: dyn.potential_energy(m, q), [(s[0],) for s in pool]),
        ("M", "raw C", lambda q: _c7.mass_matrix(p, q, M_out), [(s[0],) for s in pool]),
        ("C", "raw C", lambda q, qd: _c7.coriolis(p, q, qd, M_out), [s[:2] for s in pool]),
        ("g", "raw C", lambda q: _c7.gravity(p, q, v_out), [(s[0],) for s in pool]),
        ("ID", "raw C", lambda q, qd, qdd: _c7.rnea(p, q, qd, qdd, v_out), pool),
        ("FD", "raw C", lambda q, qd, tau: _c7.forward_dynamics(p, q, qd, tau, v_out),
         [(s[0], s[1], t) for s, t in zip(pool, taus)]),
        ("rk4_step", "raw C", lambda q, qd, tau: _c7.rk4_step(p, q, qd, tau, 1e-3, v_out, v2_out),
         [(s[0], s[1], t) for s, t in zip(pool, taus)]),
        ("M (mass_matrix_ref, eq. 21)", "ref", lambda q: dyn.mass_matrix_ref(m, q), [(s[0],) for s in pool]),
        ("g (gravity_ref, eq. 22)", "ref", lambda q: dyn.gravity_ref(m, q), [(s[0],) for s in pool]),
        ("C (coriolis_ref, eq. 23)", "ref", lambda q, qd: dyn.coriolis_ref(m, q, qd), [s[:2] for s in pool]),
    ]
    client, body = pybullet_body()
    zeros = [0.0] * 7
    rows += [
        ("M (calculateMassMatrix)", "PyBullet", lambda q: client.calculateMassMatrix(body, list(q)),
         [(s[0],) for s in pool]),
        ("ID (calculateInverseDynamics)", "PyBullet",
         lambda q, qd, qdd: client.calculateInverseDynamics(body, list(q), list(qd), list(qdd)), pool),
        ("g (calculateInverseDynamics, qd = qdd = 0)", "PyBullet",
         lambda q: client.calculateInverseDynamics(body, list(q), zeros, zeros), [(s[0],) for s in pool]),
    ]
    pinned = pinocchio_model()
    if pinned is not None:
        pin, pm, pd = pinned
        rows += [
            ("M (crba)", "Pinocchio", lambda q: pin.crba(pm, pd, q), [(s[0],) for s in pool]),
            ("C (computeCoriolisMatrix)", "Pinocchio", lambda q, qd: pin.computeCoriolisMatrix(pm, pd, q, qd),
             [s[:2] for s in pool]),
            ("g (computeGeneralizedGravity)", "Pinocchio", lambda q: pin.computeGeneralizedGravity(pm, pd, q),
             [(s[0],) for s in pool]),
            ("ID (rnea)", "Pinocchio", lambda q, qd, qdd: pin.rnea(pm, pd, q, qd, qdd), pool),
            ("FD (aba)", "Pinocchio", lambda q, qd, tau: pin.aba(pm, pd, q, qd, tau),
             [(s[0], s[1], t) for s, t in zip(pool, taus)]),
        ]
    else:
        print("(Pinocchio not installed: `pip install pin` adds its rows)")

    print(f"Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
          f"{args.calls} calls per function ({args.ref_calls} per reference)\n")
    print("| function | path | median (us) | IQR (us) | target (us) |")
    print("|---|---|---:|---:|---:|")
    for label, kind, fn, arg_pool in rows:
        t = _time(fn, arg_pool, args.ref_calls if kind == "ref" else args.calls)
        q1, med, q3 = np.percentile(t, [25, 50, 75])
        key = label.split()[0]
        target = f"{TARGETS_US[key]:g}" if kind == "public" and key in TARGETS_US else ""
        print(f"| {label} | {kind} | {med:.2f} | {q3 - q1:.2f} | {target} |")


if __name__ == "__main__":
    main()
