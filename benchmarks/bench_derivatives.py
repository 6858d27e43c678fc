"""Timing of the exact forward-dynamics derivatives (cobot7_env/csrc/c7deriv.c) against the
forward dynamics itself and a central-difference Jacobian, as a Markdown table.

    python benchmarks/bench_derivatives.py [--batches B] [--calls N]

c7deriv.c, c7dyn.c and a small C timing loop are compiled here with the system cc (-std=c99 -O2)
into a temporary shared library; each sample times N calls in C (clock_gettime, no Python or
ctypes in the loop) over a pool of random in-limit states, and the table gives the median over B
samples of the time per call. The central-difference Jacobian is d qdd/d q and d qdd/d qd by 28
c7_forward_dynamics calls (step 1e-6 max(1, |x|)); the exact call also returns M^{-1}.
"""
from __future__ import annotations

import argparse
import ctypes
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from cobot7_env.export.fmu_binaries import find_c_compiler  # noqa: E402
from cobot7_env.model import Model  # noqa: E402

CSRC = Path(__file__).resolve().parents[1] / "cobot7_env" / "csrc"
HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "c7deriv.h"

static void cd_jacobian(const double *p, const double *q, const double *qd, const double *tau,
                        double *A, double *B)
{
    double x[7], y[7], fp[7], fm[7];
    int j, i, k;
    for (k = 0; k < 2; ++k) {
        for (j = 0; j < 7; ++j) {
            const double *v = k ? qd : q;
            double h = 1e-6 * (v[j] > 1.0 ? v[j] : (v[j] < -1.0 ? -v[j] : 1.0));
            for (i = 0; i < 7; ++i) { x[i] = q[i]; y[i] = qd[i]; }
            (k ? y : x)[j] = v[j] + h;
            c7_forward_dynamics(p, x, y, tau, fp);
            (k ? y : x)[j] = v[j] - h;
            c7_forward_dynamics(p, x, y, tau, fm);
            for (i = 0; i < 7; ++i) { (k ? B : A)[7 * i + j] = (fp[i] - fm[i]) / (2.0 * h); }
        }
    }
}

/* ns per call of `which` (0 exact derivatives, 1 forward dynamics, 2 central differences),
 * over `calls` calls cycling through the n states S (n x 21: q, qd, tau). */
double c7b_time(int which, const double *p, const double *S, int n, int calls)
{
    struct timespec t0, t1;
    double qdd[7], A[49], B[49], Mi[49], sink = 0.0;
    int c;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (c = 0; c < calls; ++c) {
        const double *s = S + 21 * (c % n);
        if (which == 0) {
            c7_forward_dynamics_derivatives(p, s, s + 7, s + 14, qdd, A, B, Mi);
        } else if (which == 1) {
            c7_forward_dynamics(p, s, s + 7, s + 14, qdd);
        } else {
            cd_jacobian(p, s, s + 7, s + 14, A, B);
        }
        sink += A[c % 49] + qdd[c % 7];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    if (sink == 12345.678) { return -1.0; }  /* keep the results live */
    return ((t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec)) / calls;
}
"""
ROWS = [("c7_forward_dynamics_derivatives (exact dq, dqd, Minv)", 0),
        ("c7_forward_dynamics (one call)", 1),
        ("central-difference Jacobian dq, dqd (28 FD calls)", 2)]


def build(tmp: Path) -> ctypes.CDLL:
    (tmp / "harness.c").write_text(HARNESS)
    so = tmp / "libbench.so"
    subprocess.run([find_c_compiler(), "-std=c99", "-O2", "-fPIC", "-shared", "-I", str(CSRC),
                    str(tmp / "harness.c"), str(CSRC / "c7deriv.c"), str(CSRC / "c7dyn.c"),
                    "-o", str(so), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    lib.c7b_time.restype = ctypes.c_double
    lib.c7b_time.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                             ctypes.c_int]
    return lib


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=31, help="samples per row (median)")
    ap.add_argument("--calls", type=int, default=2000, help="calls per sample")
    args = ap.parse_args(argv)
    model = Model.default()
    rng = np.random.default_rng(0)
    n = 64
    states = np.ascontiguousarray(np.hstack([rng.uniform(model.q_min, model.q_max, (n, 7)),
                                             rng.uniform(-2, 2, (n, 7)),
                                             rng.uniform(-30, 30, (n, 7))]))
    p = np.ascontiguousarray(model.c_params())
    with tempfile.TemporaryDirectory() as tmp:
        lib = build(Path(tmp))
        med = {}
        for name, which in ROWS:
            lib.c7b_time(which, p.ctypes.data, states.ctypes.data, n, args.calls)  # warm-up
            t = [lib.c7b_time(which, p.ctypes.data, states.ctypes.data, n, args.calls) / 1e3
                 for _ in range(args.batches)]
            med[name] = (float(np.median(t)), float(np.percentile(t, 75) - np.percentile(t, 25)))
    fd = med[ROWS[1][0]][0]
    print(f"Machine: {platform.processor() or platform.machine()} ({platform.system()}, "
          f"Python {platform.python_version()}); cc -std=c99 -O2; median of {args.batches} "
          f"samples of {args.calls} calls\n")
    print("| function | us per call (median) | IQR (us) | x FD |")
    print("|---|---:|---:|---:|")
    for name, _ in ROWS:
        m, iqr = med[name]
        print(f"| {name} | {m:.2f} | {iqr:.2f} | {m / fd:.1f} |")


if __name__ == "__main__":
    main()
