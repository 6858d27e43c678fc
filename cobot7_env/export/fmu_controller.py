"""The FMU of the paper's controller, ``Cobot7Controller`` (Co-Simulation, FMI 2.0 or 3.0): its table of
variables and its spec (:data:`CONTROLLER`); the C model is ``fmu/Cobot7Controller/model.c`` over
the controller core ``cobot7_env/csrc/c7ctrl.c`` (with c7clik.c and c7dyn.c, the same C the
Python package runs).

It is the two-stage method of the paper and of ``cobot7 cosim``: at initialisation the start
configuration (IK at the path's start, from ``q_seed``) and the CLIK joint reference of the whole
path (eq. 19, RK4 at ``step_size``); at each communication point t, computed torque (eq. 25) on
the nominal model, from the measured ``q_meas``, ``qd_meas`` to the reference sample at t
(sample-and-hold: the sample k = round((t - startTime) / step_size), held at the end of the
path). ``tau`` depends directly on the inputs (a Simulink-style discrete controller with direct
feedthrough: the master calls the controller, then the plant, with no delay).

The defaults are the paper's Case 2 (the line); ``shape`` 1 with Case 1's points and duration
gives the circle (:func:`case_parameters`). Every default comes from the model file, its
cases and the Python defaults (ClikConfig, solve_ik, the controller gains), never typed again.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from ..errors import Cobot7ValueError, order_of
from ..model.params import N_JOINTS, Model
from ..model.spec import MAX_CASE_DURATION_S, SPEC
from ..motion import clik
from ..motion.cases import CASE_DURATION_S, CASE_POINTS, CASES, SPEC_START_Q_DEG
from ..motion.ik import solve_ik
from ..motion.trajectory import TOOL_DOWN
from .fmu_spec import FmuSpec
from .fmu_variables import DEFAULT_STEP_SIZE, STEP_SIZE_MAX, STEP_SIZE_MIN, Variable, fmt_num, time_row

CONTROLLER_IDENTIFIER = "Cobot7Controller"
#: shape: 0 = the straight line from A to B (Case 2), 1 = the half circle with diameter AB (Case 1).
SHAPES = {"line": 0.0, "circle": 1.0}


def check_t_f(t_f: float, step_size: float = DEFAULT_STEP_SIZE) -> float:
    """The controller's final time ``t_f``, s: in [1e-6, MAX_CASE_DURATION_S] (its reference holds
    t_f / step_size samples of 21 float64, computed at initialisation), else what it would cost."""
    t_f = float(t_f)
    if not 1e-6 <= t_f <= MAX_CASE_DURATION_S:
        samples = t_f / step_size
        raise Cobot7ValueError(
            f"t_f = {t_f!r} s: the controller's reference would hold {order_of(samples)} samples at step_size = "
            f"{step_size:g} s ({order_of(samples * 21 * 8)} bytes); expected 1e-06 .. {MAX_CASE_DURATION_S:g} s"
        )
    return t_f


def case_parameters(case: str) -> dict[str, float]:
    """The parameter values (scalar names) that make the controller run a paper case."""
    A, B = CASE_POINTS[case]
    seed = np.radians(SPEC_START_Q_DEG[case])
    values = {"shape": SHAPES[case], "t_f": check_t_f(CASE_DURATION_S[case])}
    values.update({f"A[{k + 1}]": float(A[k]) for k in range(3)})
    values.update({f"B[{k + 1}]": float(B[k]) for k in range(3)})
    values.update({f"q_seed[{i + 1}]": float(seed[i]) for i in range(N_JOINTS)})
    return values


def _vector(name, c_name, n, causality, unit, what, group=None, starts=None, **kw):
    rows = []
    for i in range(n):
        rows.append(
            dict(
                name=f"{name}[{i + 1}]",
                c_name=f"{c_name}{i + 1}",
                causality=causality,
                unit=unit,
                description=what.format(i=i + 1),
                group=group or c_name,
                start=None if starts is None else float(starts[i]),
                **kw,
            )
        )
    return rows


def parameter_row(name: str, unit: str, start, what: str, **kw) -> dict:
    """The row of the scalar parameter ``name`` (its C name and group the same), start ``start``."""
    return dict(
        name=name, c_name=name, causality="parameter", unit=unit, start=float(start), group=name, description=what, **kw
    )


def measured_rows(q_starts, note: str = "") -> list[dict]:
    """The inputs of a controller of the arm: the measured angles ``q_meas`` (start values
    ``q_starts``; ``note`` appended to their description) and velocities ``qd_meas`` (start 0)."""
    inp: dict[str, Any] = dict(variability="continuous", initial=None)
    return [
        *_vector(
            "q_meas", "q_meas", N_JOINTS, "input", "rad", "measured joint {i} angle" + note, starts=q_starts, **inp
        ),
        *_vector(
            "qd_meas",
            "qd_meas",
            N_JOINTS,
            "input",
            "rad/s",
            "measured joint {i} velocity",
            starts=np.zeros(N_JOINTS),
            **inp,
        ),
    ]


def position_error_row() -> dict:
    """The output ``position_error`` of a controller: |p_d - p(q_meas)|, m."""
    return dict(
        name="position_error",
        c_name="position_error",
        causality="output",
        variability="continuous",
        initial="calculated",
        unit="m",
        group="position_error",
        description="the end-effector position error at the measured joints, norm of p_d - p(q_meas)",
    )


def _rows(model: Model) -> list[dict]:
    out: dict[str, Any] = dict(variability="continuous", initial="calculated")
    par: dict[str, Any] = dict(variability="fixed", initial="exact")
    line = case_parameters("line")
    rows: list[dict[str, Any]] = [time_row(), *measured_rows(np.zeros(N_JOINTS))]
    rows += _vector(
        "tau",
        "tau",
        N_JOINTS,
        "output",
        "N.m",
        "joint {i} torque command, computed torque eq. (25) on the nominal model, saturated at tau_max",
        **out,
    )
    rows += _vector("q_d", "q_d", N_JOINTS, "output", "rad", "joint {i} reference angle (the CLIK path, eq. 19)", **out)
    rows += _vector("qd_d", "qd_d", N_JOINTS, "output", "rad/s", "joint {i} reference velocity", **out)
    rows += [
        dict(
            name=f"eta_d[{k + 1}]",
            c_name=f"eta_d{k + 1}",
            causality="output",
            unit="m" if k < 3 else "rad",
            group="eta_d",
            description="desired end-effector pose (eq. 26): x, y, z (m), then the Z-Y-X angles psi, theta, phi (rad)",
            **out,
        )
        for k in range(6)
    ]
    rows.append(position_error_row())
    rows.append(
        dict(
            name="saturated",
            c_name="saturated",
            causality="output",
            unit="",
            group="saturated",
            description="1 if the torque command was clipped at tau_max at this sample, else 0",
            **out,
        )
    )
    rows += _vector(
        "A",
        "A",
        3,
        "parameter",
        "m",
        "path start point A (x, y, z), base frame",
        starts=[line[f"A[{k}]"] for k in (1, 2, 3)],
        **par,
    )
    rows += _vector(
        "B",
        "B",
        3,
        "parameter",
        "m",
        "path end point B (x, y, z), base frame",
        starts=[line[f"B[{k}]"] for k in (1, 2, 3)],
        **par,
    )
    rows.append(
        dict(
            name="shape",
            c_name="shape",
            causality="parameter",
            unit="",
            start=0.0,
            min=0.0,
            max=1.0,
            group="shape",
            description="0: the straight line A to B "
            "(Case 2); 1: the half circle with diameter AB in the horizontal plane, "
            "counter-clockwise about z from A (Case 1)",
            **par,
        )
    )
    rows.append(
        dict(
            name="t_f",
            c_name="t_f",
            causality="parameter",
            unit="s",
            start=line["t_f"],
            min=1e-6,
            max=MAX_CASE_DURATION_S,  # the reference holds a sample per step_size: 6 x 10^5 at 1 ms
            group="t_f",
            description="path duration (eq. 26 timing law)",
            **par,
        )
    )
    rows += _vector(
        "eta2",
        "eta2",
        3,
        "parameter",
        "rad",
        "tool orientation, the Z-Y-X angles psi, theta, phi, held along the path (default: tool down)",
        starts=TOOL_DOWN,
        **par,
    )
    rows += _vector(
        "q_seed",
        "q_seed",
        N_JOINTS,
        "parameter",
        "rad",
        "IK seed of the start configuration, joint {i} (default: Case 2 seed)",
        starts=[line[f"q_seed[{i}]"] for i in range(1, 8)],
        **par,
    )
    config = clik.ClikConfig()
    for name, value, unit, what, extra in (
        ("K", config.K, "1/s", "CLIK feedback gain (eq. 19)", {"min": 0.0}),
        ("alpha", config.alpha, "", "CLIK null-space gain (eq. 15)", {}),
        ("null_space", 1.0, "", "1: CLIK with the null-space term z0, 0: without", {"min": 0.0, "max": 1.0}),
        ("kp", SPEC.kp, "1/s2", "computed-torque position gain Kp (eq. 24)", {"min": 0.0}),
        ("kd", SPEC.kd, "1/s", "computed-torque velocity gain Kd (eq. 24)", {"min": 0.0}),
    ):
        rows.append(parameter_row(name, unit, value, what, **extra, **par))
    rows.append(
        dict(
            name="step_size",
            c_name="step_size",
            causality="parameter",
            unit="s",
            start=DEFAULT_STEP_SIZE,
            min=STEP_SIZE_MIN,
            max=STEP_SIZE_MAX,
            group="step_size",
            description="controller period: the CLIK step and the sampling of the reference",
            **par,
        )
    )
    return rows


def controller_variables(model: Model | None = None) -> list[Variable]:
    """The controller FMU's variables in value-reference order."""
    model = model if model is not None else Model.default()
    return [Variable(vr=k, **row) for k, row in enumerate(_rows(model))]


def _depends(v: Variable, vs: list[Variable]) -> list[str]:
    """tau depends on both inputs, position_error on q_meas; the reference outputs on time only."""
    q = [u.name for u in vs if u.group == "q_meas"]
    if v.group == "tau":
        return q + [u.name for u in vs if u.group == "qd_meas"]
    return q if v.group == "position_error" else []


def _config_lines(model: Model) -> list[str]:
    """The nominal model's torque limits, ClikConfig()'s packed options (clik.py's own packing:
    K, alpha and the null-space switch are then overwritten from the parameters) and solve_ik's
    defaults."""
    from .fmu_config import c_initializer

    opts = clik._pack_opts(model, clik.ClikConfig())
    assert opts is not None  # the default config (JointMidrange only) packs
    ik = inspect.signature(solve_ik).parameters
    return [
        "/* The nominal model's torque limits, N m (saturation of eq. 25). */",
        "#define TAU_MAX {" + c_initializer([fmt_num(x) for x in model.tau_max]) + "}",
        "/* motion/clik.py _pack_opts(model, ClikConfig()): the c7clik.h options. */",
        f"#define N_CLIK_OPTS {opts.size}",
        "#define START_CLIK_OPTS {" + c_initializer([fmt_num(x) for x in opts]) + "}",
        "/* motion/ik.py solve_ik defaults: tolerance, iterations, limit margin (rad). */",
        f"#define IK_TOL {fmt_num(ik['tol'].default)}",
        f"#define IK_MAX_ITER {ik['max_iter'].default}",
        f"#define IK_MARGIN {fmt_num(ik['limit_margin'].default)}",
        "",
    ]


#: The FMU of the controller (Co-Simulation; FMI 2.0, and FMI 3.0 with arrays).
CONTROLLER = FmuSpec(
    identifier=CONTROLLER_IDENTIFIER,
    description="The paper's controller for the cobot7 arm: CLIK joint reference (eq. 19, null "
    "space) of a timed path (eq. 26), computed torque (eq. 25) on the nominal model",
    variables=controller_variables,
    sources=("model.c", "c7ctrl.c", "c7clik.c", "c7dyn.c"),
    headers=("discrete.h", "c7ctrl.h", "c7clik.h", "c7dyn.h", "c7geom.h"),
    depends=_depends,
    config_lines=_config_lines,
    stop_time=float(CASE_DURATION_S["line"]),
    nx=0,
    model_exchange=False,
    directional_derivatives=False,
    fmi_versions=(2, 3),
)

__all__ = ["CONTROLLER", "CONTROLLER_IDENTIFIER", "SHAPES", "CASES", "case_parameters", "controller_variables"]
