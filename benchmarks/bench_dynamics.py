"""Timing of the dynamics functions: median and IQR of microseconds per call, as a Markdown table.

    python benchmarks/bench_dynamics.py [--calls N]

Each sample times one call with time.perf_counter_ns (timer overhead, ~0.05 us, included), on a
pool of random in-limit states so that no branch or cache is favoured. "public" rows go through
cobot7_env.model.dynamics (input conversion and checks, output allocation); "raw C" rows call
cobot7_env._c7 (the hand-written binding, csrc/_c7module.c) directly with preallocated buffers;
"cffi" rows call the same C functions through a cffi API-mode module compiled here (optional:
`pip install cffi`; skipped when it is missing), to measure the binding itself; "ref" rows are
the numpy references.
"""
from __future__ import annotations

import argparse
import importlib
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from cobot7_env import _c7  # noqa: E402
from cobot7_env.model import dynamics as dyn  # noqa: E402
from cobot7_env.model import Model  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peers import pinocchio_model, pybullet_body, time_calls as _time  # noqa: E402

TARGETS_US = {"M": 30.0, "g": 30.0, "ID": 30.0, "C": 60.0}
CSRC = Path(__file__).resolve().parents[1] / "cobot7_env" / "csrc"
#: The c7dyn.h declarations the cffi module binds (API mode: checked against the header when
#: the module is compiled).
CFFI_CDEF = """
int c7_mass_matrix(const double *p, const double *q, double *M);
int c7_gravity(const double *p, const double *q, double *g);
int c7_coriolis(const double *p, const double *q, const double *qd, double *C);
int c7_rnea(const double *p, const double *q, const double *qd, const double *qdd, double *tau);
int c7_forward_dynamics(const double *p, const double *q, const double *qd, const double *tau,
                        double *qdd);
"""


def _public_rows(m: Model, pool, fd_pool) -> list:
    q_only, q_qd = [(s[0],) for s in pool], [s[:2] for s in pool]
    return [
        ("M (mass_matrix)", "public", lambda q: dyn.mass_matrix(m, q), q_only),
        ("C (compute_coriolis_matrix)", "public", lambda q, qd: dyn.compute_coriolis_matrix(m, q, qd),
         q_qd),
        ("g (compute_gravity)", "public", lambda q: dyn.compute_gravity(m, q), q_only),
        ("ID (rnea)", "public", lambda q, qd, qdd: dyn.rnea(m, q, qd, qdd), pool),
        ("FD (forward_dynamics)", "public", lambda q, qd, tau: dyn.forward_dynamics(m, q, qd, tau),
         fd_pool),
        ("rk4_step", "public", lambda q, qd, tau: dyn.rk4_step(m, q, qd, tau, 1e-3), fd_pool),
        ("kinetic_energy", "public", lambda q, qd: dyn.kinetic_energy(m, q, qd), q_qd),
        ("potential_energy", "public", lambda q: dyn.potential_energy(m, q), q_only),
    ]


def _raw_rows(p, pool, fd_pool) -> list:
    M_out, v_out, v2_out = np.empty((7, 7)), np.empty(7), np.empty(7)
    q_only, q_qd = [(s[0],) for s in pool], [s[:2] for s in pool]
    return [
        ("M", "raw C", lambda q: _c7.mass_matrix(p, q, M_out), q_only),
        ("C", "raw C", lambda q, qd: _c7.coriolis(p, q, qd, M_out), q_qd),
        ("g", "raw C", lambda q: _c7.gravity(p, q, v_out), q_only),
        ("ID", "raw C", lambda q, qd, qdd: _c7.rnea(p, q, qd, qdd, v_out), pool),
        ("FD", "raw C", lambda q, qd, tau: _c7.forward_dynamics(p, q, qd, tau, v_out), fd_pool),
        ("rk4_step", "raw C", lambda q, qd, tau: _c7.rk4_step(p, q, qd, tau, 1e-3, v_out, v2_out),
         fd_pool),
    ]


def _cffi_module():
    """The cffi API-mode binding of c7dyn.c, compiled into a temporary folder; None (with a
    message) when cffi is not installed."""
    try:
        import cffi
    except ImportError:
        print("(cffi not installed: `pip install cffi` adds the cffi binding rows)")
        return None
    ffibuilder = cffi.FFI()
    ffibuilder.cdef(CFFI_CDEF)
    ffibuilder.set_source("_c7_cffi_bench", '#include "c7dyn.h"', sources=[str(CSRC / "c7dyn.c")],
                          include_dirs=[str(CSRC)], extra_compile_args=["-O2", "-std=c99"])
    tmp = tempfile.mkdtemp(prefix="bench_c7_cffi_")
    ffibuilder.compile(tmpdir=tmp, verbose=False)
    sys.path.insert(0, tmp)
    return importlib.import_module("_c7_cffi_bench")


def _cffi_rows(p, pool, fd_pool) -> list:
    """The raw C calls through cffi. The parameter vector and the outputs are converted once
    (persistent buffers); the inputs with ffi.from_buffer per call, as a caller must. No return
    code check and no input checks (the hand-written binding does both), so this favours cffi."""
    mod = _cffi_module()
    if mod is None:
        return []
    ffi, lib = mod.ffi, mod.lib
    fb = ffi.from_buffer
    P = fb("double[]", p)
    M_out, v_out = fb("double[]", np.empty(49)), fb("double[]", np.empty(7))
    q_only, q_qd = [(s[0],) for s in pool], [s[:2] for s in pool]
    return [
        ("M", "cffi", lambda q: lib.c7_mass_matrix(P, fb("double[]", q), M_out), q_only),
        ("C", "cffi", lambda q, qd: lib.c7_coriolis(P, fb("double[]", q), fb("double[]", qd),
                                                      M_out), q_qd),
        ("g", "cffi", lambda q: lib.c7_gravity(P, fb("double[]", q), v_out), q_only),
        ("ID", "cffi", lambda q, qd, qdd: lib.c7_rnea(P, fb("double[]", q), fb("double[]", qd),
                                                        fb("double[]", qdd), v_out), pool),
        ("FD", "cffi", lambda q, qd, tau: lib.c7_forward_dynamics(
            P, fb("double[]", q), fb("double[]", qd), fb("double[]", tau), v_out), fd_pool),
    ]


def _ref_rows(m: Model, pool) -> list:
    return [
        ("M (mass_matrix_ref, eq. 21)", "ref", lambda q: dyn.mass_matrix_ref(m, q), [(s[0],) for s in pool]),
        ("g (gravity_ref, eq. 22)", "ref", lambda q: dyn.gravity_ref(m, q), [(s[0],) for s in pool]),
        ("C (coriolis_ref, eq. 23)", "ref", lambda q, qd: dyn.coriolis_ref(m, q, qd), [s[:2] for s in pool]),
    ]


def _peer_rows(pool, fd_pool) -> list:
    client, body = pybullet_body()
    zeros = [0.0] * 7
    q_only = [(s[0],) for s in pool]
    rows = [
        ("M (calculateMassMatrix)", "PyBullet", lambda q: client.calculateMassMatrix(body, list(q)),
         q_only),
        ("ID (calculateInverseDynamics)", "PyBullet",
         lambda q, qd, qdd: client.calculateInverseDynamics(body, list(q), list(qd), list(qdd)), pool),
        ("g (calculateInverseDynamics, qd = qdd = 0)", "PyBullet",
         lambda q: client.calculateInverseDynamics(body, list(q), zeros, zeros), q_only),
    ]
    pinned = pinocchio_model()
    if pinned is None:
        print("(Pinocchio not installed: `pip install pin` adds its rows)")
        return rows
    pin, pm, pd = pinned
    return rows + [
        ("M (crba)", "Pinocchio", lambda q: pin.crba(pm, pd, q), q_only),
        ("C (computeCoriolisMatrix)", "Pinocchio", lambda q, qd: pin.computeCoriolisMatrix(pm, pd, q, qd),
         [s[:2] for s in pool]),
        ("g (computeGeneralizedGravity)", "Pinocchio", lambda q: pin.computeGeneralizedGravity(pm, pd, q),
         q_only),
        ("ID (rnea)", "Pinocchio", lambda q, qd, qdd: pin.rnea(pm, pd, q, qd, qdd), pool),
        ("FD (aba)", "Pinocchio", lambda q, qd, tau: pin.aba(pm, pd, q, qd, tau), fd_pool),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000, help="timed calls per function")
    ap.add_argument("--ref-calls", type=int, default=200, help="timed calls per reference")
    ap.add_argument("--binding-only", action="store_true",
                    help="only the raw C and cffi rows (the binding comparison)")
    args = ap.parse_args()

    model = Model.default()
    rng = np.random.default_rng(0)
    pool = [(rng.uniform(model.q_min, model.q_max), rng.uniform(-2, 2, 7), rng.uniform(-5, 5, 7))
            for _ in range(256)]
    fd_pool = [(s[0], s[1], dyn.rnea(model, *s)) for s in pool]
    p = dyn._params(model)
    rows = _raw_rows(p, pool, fd_pool) + _cffi_rows(p, pool, fd_pool)
    if not args.binding_only:
        rows = (_public_rows(model, pool, fd_pool) + rows + _ref_rows(model, pool)
                + _peer_rows(pool, fd_pool))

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
