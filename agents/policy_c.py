"""A trained policy's deterministic actor as generated C: :func:`generate` writes one C file from
an :class:`cobot7_agents.actor.Actor` (the description ``cobot7 export onnx`` reads too).

The file defines ``void c7_policy_act(const double *obs, double *action)``: the stages of
:mod:`cobot7_agents.actor` (normalisation, the goal-error feature, the layers, the output stage)
with every weight a ``static const double`` array, evaluated in float64. Its ``obs`` holds
float32 numbers (the env's observation, which the caller rounds as the env does), so its actions
are ``Actor(obs, np.float64)``'s to round-off (the summation order of C's loops and BLAS differ)
and SB3's float32 ``predict`` to float32's. Plain C99 with libm only (``tanh``); the sizes are
macros (``C7_POLICY_OBS_SIZE``, ``C7_POLICY_ACTION_SIZE``) so that a model file can check them.
"""

from __future__ import annotations

import ctypes
import math
import tempfile
from pathlib import Path

import numpy as np

from cobot7_env.errors import Cobot7ValueError

from .actor import Actor

__all__ = ["generate", "compile_library", "CPolicy"]

#: Numbers per line of a generated array (the file stays diffable and its lines short).
PER_LINE = 6


def _number(v: float, what: str) -> str:
    v = float(v)
    if math.isinf(v) and what.startswith("norm_clip"):
        return "DBL_MAX" if v > 0 else "-DBL_MAX"  # no clip: min/max with DBL_MAX leave a finite x as it is
    if not math.isfinite(v):
        raise Cobot7ValueError(f"policy {what}: {v} is not finite; a policy with finite weights is expected")
    return repr(v)  # the shortest text that reads back as the same double (a float32 number exactly)


def _array(name: str, values) -> str:
    flat = [_number(v, name) for v in np.asarray(values, np.float64).ravel()]
    rows = [", ".join(flat[i : i + PER_LINE]) for i in range(0, len(flat), PER_LINE)]
    return f"static const double {name}[{len(flat)}] = {{\n    " + ",\n    ".join(rows) + "\n};\n"


def generate(actor: Actor, header: str = "") -> str:
    """The C source of ``actor``'s network (see the module); ``header``: a comment line about its origin."""
    arrays: list[str] = []
    body: list[str] = []
    width = actor.obs_size + (actor.goal_error["achieved"][1] if actor.goal_error else 0)
    n = actor.obs_size
    body.append("    for (i = 0; i < C7_POLICY_OBS_SIZE; ++i) x[i] = obs[i];")
    if actor.norm is not None:  # VecNormalize.normalize_obs, in float64
        for key in ("mean", "std", "clip"):
            arrays.append(_array(f"norm_{key}", actor.norm[key]))
        body.append("    for (i = 0; i < C7_POLICY_OBS_SIZE; ++i) {")
        body.append("        double v = (x[i] - norm_mean[i]) / norm_std[i];")
        body.append("        x[i] = v < -norm_clip[i] ? -norm_clip[i] : (v > norm_clip[i] ? norm_clip[i] : v);")
        body.append("    }")
    if actor.goal_error is not None:  # GoalErrorExtractor: (desired - achieved) / error_scale appended
        g = actor.goal_error
        (a0, na), (d0, _) = g["achieved"], g["desired"]
        body.append(
            f"    for (i = 0; i < {na}; ++i) x[{n} + i] = (x[{d0} + i] - x[{a0} + i]) / {_number(g['scale'], 'scale')};"
        )
        n += na
    for k, layer in enumerate(actor.layers):
        if layer[0] == "linear":
            W, b = np.asarray(layer[1]), np.asarray(layer[2])
            out, inp = W.shape
            if inp != n:
                raise Cobot7ValueError(
                    f"policy layer {k}: {inp} inputs after {n} features; a consistent network is expected"
                )
            arrays.append(_array(f"W{k}", W))
            arrays.append(_array(f"b{k}", b))
            body.append(f"    for (i = 0; i < {out}; ++i) {{  /* linear {inp} -> {out}: y = W x + b */")
            body.append("        double s = 0.0;")
            body.append(f"        for (j = 0; j < {inp}; ++j) s += W{k}[i * {inp} + j] * x[j];")
            body.append(f"        y[i] = s + b{k}[i];")
            body.append("    }")
            body.append(f"    for (i = 0; i < {out}; ++i) x[i] = y[i];")
            n, width = out, max(width, out)
        elif layer[0] == "relu":
            body.append(f"    for (i = 0; i < {n}; ++i) x[i] = x[i] > 0.0 ? x[i] : 0.0;")
        elif layer[0] == "tanh":
            body.append(f"    for (i = 0; i < {n}; ++i) x[i] = tanh(x[i]);")
        else:  # affine: BatchRenorm in evaluation mode, (x - mean) / std * scale + bias
            for j, key in enumerate(("mean", "std", "scale", "bias")):
                arrays.append(_array(f"{key}{k}", layer[1 + j]))
            body.append(
                f"    for (i = 0; i < {n}; ++i) x[i] = (x[i] - mean{k}[i]) / std{k}[i] * scale{k}[i] + bias{k}[i];"
            )
    if n != actor.action_size:
        raise Cobot7ValueError(f"policy network: {n} outputs; {actor.action_size} (the action size) expected")
    arrays.append(_array("action_low", actor.low))
    arrays.append(_array("action_high", actor.high))
    if actor.output == "unscale":  # SB3's unscale_action
        body.append("    for (i = 0; i < C7_POLICY_ACTION_SIZE; ++i)")
        body.append("        action[i] = action_low[i] + 0.5 * (x[i] + 1.0) * (action_high[i] - action_low[i]);")
    else:  # np.clip(a, low, high)
        body.append("    for (i = 0; i < C7_POLICY_ACTION_SIZE; ++i)")
        body.append("        action[i] = x[i] < action_low[i] ? action_low[i]")
        body.append("                  : (x[i] > action_high[i] ? action_high[i] : x[i]);")
    lines = [
        f"/* Generated by cobot7_agents.policy_c: do not edit. {header} */".replace("  */", " */"),
        f"/* The deterministic actor of a {actor.algo.upper()} policy, evaluated in float64. */",
        "#include <float.h>",
        "#include <math.h>",
        "",
        f"#define C7_POLICY_OBS_SIZE {actor.obs_size}",
        f"#define C7_POLICY_ACTION_SIZE {actor.action_size}",
        f"#define C7_POLICY_WIDTH {width}",
        "",
        *arrays,
        "/* The action of one observation (C7_POLICY_OBS_SIZE float32 numbers as doubles). */",
        "void c7_policy_act(const double *obs, double *action)",
        "{",
        "    double x[C7_POLICY_WIDTH], y[C7_POLICY_WIDTH];",
        "    int i, j;",
        "    (void)j;",
        "    (void)y;",
        *body,
        "}",
        "",
    ]
    return "\n".join(lines)


def compile_library(source: str, out_lib: Path, cc: str | None = None) -> Path:
    """Compile a generated network into a shared library (the system compiler, the FMUs' flags)."""
    import subprocess

    from cobot7_env.export.fmu_binaries import C_FLAGS, FmuBuildError, find_c_compiler

    src = out_lib.with_suffix(".c")
    src.write_text(source)
    flags = [f for f in C_FLAGS if f != "-fvisibility=hidden"]
    cmd = [cc or find_c_compiler(), *flags, "-fPIC", "-shared", str(src), "-o", str(out_lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)  # the code is read below
    if proc.returncode != 0:
        raise FmuBuildError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
    return out_lib


class CPolicy:
    """A generated network compiled and loaded with ctypes: ``CPolicy(actor)(obs)`` (N x obs_size)."""

    def __init__(self, actor: Actor, cc: str | None = None):
        self.actor = actor
        self._tmp = tempfile.TemporaryDirectory(prefix="cobot7_policy_c_")
        lib = compile_library(generate(actor), Path(self._tmp.name) / "policy.so", cc)
        self._lib = ctypes.CDLL(str(lib))
        self._act = self._lib.c7_policy_act
        self._act.restype = None
        self._act.argtypes = [ctypes.POINTER(ctypes.c_double)] * 2

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(np.asarray(obs, np.float32), np.float64)
        out = np.empty((x.shape[0], self.actor.action_size))
        p = ctypes.POINTER(ctypes.c_double)
        for i in range(x.shape[0]):
            self._act(x[i].ctypes.data_as(p), out[i].ctypes.data_as(p))
        return out
