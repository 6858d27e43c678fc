"""The one table of the FMU's variables (:func:`variables`), from which :mod:`.fmu` generates
``config.h`` and :mod:`.fmu_xml` ``modelDescription.xml``, and fmu/README.md's table
(:func:`variables_markdown`). Every start value comes from the model file through :class:`Model`
or from Case 2's start configuration (docs/model.md#cases), never typed again.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from ..errors import FmuBuildError
from ..model.params import N_JOINTS, Model
from .fmu_drive_rows import drive_parameter_rows, scalar_parameter
from .fmu_spec import FmuSpec
from .fmu_stop_rows import stop_indicator_rows, stop_parameter_rows

MODEL_IDENTIFIER = "Cobot7Dynamics"
#: Co-Simulation RK4 step, s (docs/model.md#gains: RK4 at dt = 1 ms). A parameter of the FMU.
DEFAULT_STEP_SIZE = 1e-3
#: Default experiment: Case 2 (the line) lasts 3 s (docs/model.md#cases).
DEFAULT_STOP_TIME = 3.0
#: The range of ``step_size``, s (min/max in modelDescription.xml; model.c refuses others): below
#: 1 us a 1 ms communication step already needs 1000 RK4 steps, and above 0.1 s explicit RK4 is
#: unstable for this arm anyway.
STEP_SIZE_MIN = 1e-6
STEP_SIZE_MAX = 0.1
#: At most this many RK4 substeps in one fmi2DoStep (about 0.5 s of CPU); a longer step is refused
#: with fmi2Error instead of blocking the importer (e.g. a huge communication step, or a time so
#: large that adding step_size to it no longer changes it).
MAX_SUBSTEPS = 100000
#: Runaway bounds of the continuous states: a state beyond them ends the step with fmi2Error (the
#: RK4 solution diverged). No motion of the arm comes near them (1e4 rad/s is ~1600 rev/s).
RUNAWAY_Q = 1e6  # rad
RUNAWAY_QD = 1e4  # rad/s

#: Units used by the variables: name -> SI base-unit exponents (kg, m, s, rad).
UNITS = {
    "s": {"s": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "m/s2": {"m": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1": {},  # a switch, an event indicator (rad or N.m, by the joint's phase)
}


@dataclasses.dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU: a row of the table that generates config.h and the XML.

    ``vr`` is also the variable's position in ModelVariables minus one (the XML index), and the
    C enum entry is ``vr_<c_name>``.
    """

    vr: int
    name: str  # FMI name (structured naming: "q[1]", "der(q[1])")
    c_name: str  # enum ValueReference entry without the "vr_" prefix
    causality: str  # independent, input, output, local, parameter
    variability: str  # continuous, fixed
    initial: str | None  # exact, calculated, or None (not allowed, e.g. for inputs)
    unit: str
    description: str
    start: float | None = None
    min: float | None = None
    max: float | None = None
    derivative_of: str | None = None  # name of the state this is the derivative of
    state: bool = False
    group: str = ""  # ModelData field
    event_indicator: bool = False  # one of the FMU's event indicators (FMI 3.0 EventIndicator)


def fmt_num(x: float) -> str:
    """Shortest round-trip decimal of a float (the same double in C, XML and Python)."""
    s = repr(float(x))
    if not np.isfinite(x):
        raise FmuBuildError(f"non-finite number {s} cannot be a start value")
    return s


def _idx(i: int) -> str:
    return str(i + 1)


def time_row() -> dict:
    """The independent variable every FMU's table starts with (value reference 0)."""
    return dict(
        name="time",
        c_name="time",
        causality="independent",
        variability="continuous",
        initial=None,
        unit="s",
        description="simulation time",
        group="",
    )


def _state_rows(n: int) -> list[dict]:
    """time, the states q, qd and their derivatives."""
    rows: list[dict] = [time_row()]
    for i in range(n):
        rows.append(
            dict(
                name=f"q[{_idx(i)}]",
                c_name=f"q{_idx(i)}",
                causality="output",
                variability="continuous",
                initial="calculated",
                unit="rad",
                state=True,
                description=f"joint {i + 1} angle q{i + 1} (DH theta_{i + 1}); a "
                "continuous state, q0[{0}] at the start".format(i + 1),
                group="q",
            )
        )
    for i in range(n):
        rows.append(
            dict(
                name=f"qd[{_idx(i)}]",
                c_name=f"qd{_idx(i)}",
                causality="output",
                variability="continuous",
                initial="calculated",
                unit="rad/s",
                state=True,
                description=f"joint {i + 1} velocity; a continuous state, qd0[{i + 1}] at the start",
                group="qd",
            )
        )
    for i in range(n):
        rows.append(
            dict(
                name=f"der(q[{_idx(i)}])",
                c_name=f"der_q{_idx(i)}",
                causality="local",
                variability="continuous",
                initial="calculated",
                unit="rad/s",
                derivative_of=f"q[{_idx(i)}]",
                description=f"derivative of q[{i + 1}] (equals qd[{i + 1}])",
                group="qd",
            )
        )
    for i in range(n):
        rows.append(
            dict(
                name=f"der(qd[{_idx(i)}])",
                c_name=f"der_qd{_idx(i)}",
                causality="local",
                variability="continuous",
                initial="calculated",
                unit="rad/s2",
                derivative_of=f"qd[{_idx(i)}]",
                description=f"joint {i + 1} acceleration, forward dynamics M(q) qdd = tau - C(q, qd) qd - g(q) - b qd",
                group="qdd",
            )
        )
    return rows


def _input_output_rows(n: int) -> list[dict]:
    """The torque inputs and the end-effector pose outputs."""
    rows = [
        dict(
            name=f"tau[{_idx(i)}]",
            c_name=f"tau{_idx(i)}",
            causality="input",
            variability="continuous",
            initial=None,
            unit="N.m",
            start=0.0,
            description=f"joint {i + 1} actuator torque (held constant over each Co-Simulation step)",
            group="tau",
        )
        for i in range(n)
    ]
    for axis, unit, what in (
        ("x", "m", "end-effector position x, base frame"),
        ("y", "m", "end-effector position y, base frame"),
        ("z", "m", "end-effector position z, base frame"),
        ("psi", "rad", "end-effector Z-Y-X angle psi (about z), R = Rz(psi) Ry(theta) Rx(phi)"),
        ("theta", "rad", "end-effector Z-Y-X angle theta (about y), in [-pi/2, pi/2]"),
        ("phi", "rad", ("end-effector Z-Y-X angle phi (about x), in (-pi, pi]; set to 0 at theta = +-pi/2")),
    ):
        rows.append(
            dict(
                name=f"ee_{axis}",
                c_name=f"ee_{axis}",
                causality="output",
                variability="continuous",
                initial="calculated",
                unit=unit,
                description=what,
                group="ee",
            )
        )
    return rows


def _parameter_rows(model: Model, q0: np.ndarray, n: int) -> list[dict]:
    """The fixed parameters (the last block of value references: model.c relies on it)."""
    par = dict(causality="parameter", variability="fixed", initial="exact")
    rows = [
        dict(
            name=f"q0[{_idx(i)}]",
            c_name=f"q0_{_idx(i)}",
            unit="rad",
            start=float(q0[i]),
            description=f"initial joint {i + 1} angle (default: Case 2 start seed); within q_min, q_max "
            "when limit_stops = 1",
            group="q0",
            **par,
        )
        for i in range(n)
    ]
    rows += [
        dict(
            name=f"qd0[{_idx(i)}]",
            c_name=f"qd0_{_idx(i)}",
            unit="rad/s",
            start=0.0,
            description=f"initial joint {i + 1} velocity",
            group="qd0",
            **par,
        )
        for i in range(n)
    ]
    rows.append(
        scalar_parameter(
            "payload_mass",
            "kg",
            model.payload_mass,
            "payload point mass rigidly fixed in frame 7, merged into link 7 (>= 0)",
            min=0.0,
        )
    )
    rows += [
        dict(
            name=f"payload_offset[{k + 1}]",
            c_name=f"payload_offset{k + 1}",
            unit="m",
            start=float(model.payload_offset[k]),
            description=f"payload position {axis} in frame 7",
            group="payload_offset",
            **par,
        )
        for k, axis in enumerate("xyz")
    ]
    rows += [
        dict(
            name=f"damping[{_idx(i)}]",
            c_name=f"damping{_idx(i)}",
            unit="N.m.s/rad",
            min=0.0,
            start=float(model.damping[i]),
            description=f"viscous damping of joint {i + 1}, tau_f = -b qd (>= 0)",
            group="damping",
            **par,
        )
        for i in range(n)
    ]
    rows += [
        dict(
            name=f"gravity[{k + 1}]",
            c_name=f"gravity{k + 1}",
            unit="m/s2",
            start=float(model.gravity[k]),
            description=f"gravitational acceleration {axis}, base frame",
            group="gravity",
            **par,
        )
        for k, axis in enumerate("xyz")
    ]
    rows.append(
        dict(
            name="step_size",
            c_name="step_size",
            unit="s",
            start=DEFAULT_STEP_SIZE,
            min=STEP_SIZE_MIN,
            max=STEP_SIZE_MAX,
            description=f"Co-Simulation RK4 step ({STEP_SIZE_MIN:g} to {STEP_SIZE_MAX:g} "
            "s); a communication step that is not a multiple of it ends with one shorter "
            "RK4 step",
            group="step_size",
            **par,
        )
    )
    return rows


def variables(model: Model | None = None) -> list[Variable]:
    """The FMU's variables in value-reference order (time, states, derivatives, inputs, outputs,
    parameters). Start values come from ``model`` (default ``Model.default()``)."""
    from ..motion.cases import SPEC_START_Q_DEG

    model = model if model is not None else Model.default()
    q0 = np.radians(SPEC_START_Q_DEG["line"])
    rows = _state_rows(N_JOINTS) + _input_output_rows(N_JOINTS) + _parameter_rows(model, q0, N_JOINTS)
    rows += stop_parameter_rows(model, N_JOINTS) + stop_indicator_rows(N_JOINTS)
    rows += drive_parameter_rows(model, N_JOINTS)  # last: every value reference before is as it was
    return [Variable(vr=k, **row) for k, row in enumerate(rows)]


@dataclasses.dataclass(frozen=True)
class ArrayVariable:
    """One FMI 3.0 variable: a run of scalars of :func:`variables` (an array when ``elements``
    holds more than one). Its value reference is its first element's, so the C code maps it to
    the same storage."""

    name: str
    elements: tuple[Variable, ...]

    @property
    def vr(self) -> int:
        return self.elements[0].vr

    @property
    def first(self) -> Variable:
        return self.elements[0]


#: Groups of six that hold a pose (x, y, z in m, then Z-Y-X angles in rad): FMI 3.0 arrays have
#: one unit, so each is two arrays, ``<group>_position`` and ``<group>_rpy``.
POSE_GROUPS = ("ee", "eta_d")


def fmi3_name(v: Variable) -> str:
    """The FMI 3.0 variable a scalar belongs to: ``q[3]`` -> ``q``, ``der(q[3])`` -> ``der(q)``;
    a pose splits by unit: ``ee_position`` (m) and ``ee_rpy`` (rad)."""
    if v.group in POSE_GROUPS:
        return f"{v.group}_{'position' if v.unit == 'm' else 'rpy'}"
    return re.sub(r"\[\d+\]", "", v.name)


def fmi3_variables(vs: list[Variable]) -> list[ArrayVariable]:
    """The FMI 3.0 variables of the scalars ``vs``: consecutive scalars of one
    :func:`fmi3_name` become one array."""
    out: list[ArrayVariable] = []
    for v in vs:
        if out and fmi3_name(out[-1].first) == fmi3_name(v):
            out[-1] = ArrayVariable(out[-1].name, out[-1].elements + (v,))
        else:
            out.append(ArrayVariable(fmi3_name(v), (v,)))
    return out


def fmi3_elements_by_vr(vs: list[Variable]) -> list[int]:
    """Per scalar value reference: the element count of the FMI 3.0 variable that starts there,
    0 for an inner element (config.h's FMI3_ELEMENTS_BY_VR)."""
    counts = [0] * len(vs)
    for a in fmi3_variables(vs):
        counts[a.vr] = len(a.elements)
    return counts


def generic_description(v: Variable) -> str:
    """``v``'s description for all elements of its group ("joint 1" -> "joint i")."""
    desc = re.sub(r"\b(joint|link) 1\b", r"\1 i", v.description)
    desc = re.sub(r"\[1\]", "[i]", desc).replace("q1 (DH theta_1)", "q_i (DH theta_i)")
    return desc.replace(" x in frame 7", " in frame 7").replace("acceleration x,", "acceleration,")


def variables_markdown(model: Model | None = None, vs: list[Variable] | None = None) -> str:
    """The table of variables for fmu/README.md (scalar groups collapsed to [1..n]): the
    dynamics FMU's, or those of ``vs`` (e.g. the controller's)."""
    vs = vs if vs is not None else variables(model)
    out = ["| name | value references | causality | variability | unit | description |", "|---|---|---|---|---|---|"]
    seen: dict[str, list[Variable]] = {}
    for v in vs:
        key = re.sub(r"\[\d+\]", "[i]", v.name)
        seen.setdefault(key, []).append(v)
    for key, group in seen.items():
        v = group[0]
        name = key.replace("[i]", f"[1..{len(group)}]") if len(group) > 1 else v.name
        vr = f"{group[0].vr}..{group[-1].vr}" if len(group) > 1 else str(v.vr)
        out.append(f"| `{name}` | {vr} | {v.causality} | {v.variability} | {v.unit} | {generic_description(v)} |")
    return "\n".join(out) + "\n"


def _dynamics_depends(v: Variable, vs: list[Variable]) -> list[str]:
    """The knowns an output or a derivative depends on: q, qd themselves, the pose on q,
    der(q[i]) on qd[i], der(qd) on q, qd, tau. No output depends on an input directly (no
    algebraic loop when the FMU is closed in a feedback loop)."""
    names = {g: [u.name for u in vs if u.state and u.group == g] for g in ("q", "qd")}
    names["tau"] = [u.name for u in vs if u.causality == "input"]
    if v.derivative_of is not None:
        return [v.derivative_of.replace("q[", "qd[")] if v.group == "qd" else names["q"] + names["qd"] + names["tau"]
    return [v.name] if v.group in ("q", "qd") else names["q"]


#: The FMU of the arm's dynamics.
DYNAMICS = FmuSpec(
    identifier=MODEL_IDENTIFIER,
    description="Rigid-body dynamics of the cobot7 7-DOF arm: M(q) qdd + C(q, qd) qd + g(q) + b qd "
    "= tau (RK4 at step_size in Co-Simulation)",
    variables=variables,
    sources=("model.c", "stops.c", "drives.c", "c7dyn.c", "c7deriv.c"),
    headers=("stops.h", "drives.h", "c7dyn.h", "c7deriv.h", "c7geom.h"),
    depends=_dynamics_depends,
    config_lines=lambda model: [],
    stop_time=DEFAULT_STOP_TIME,
    nx=2 * N_JOINTS,
    nz=2 * N_JOINTS,
    model_data_fields=(
        ("double p[N_C7_PARAMS];   /* derived: c7dyn.h parameter vector with gravity, damping and payload applied */"),
        "int derivativesValid;    /* qdd belongs to the current q, qd, tau, p */",
        f"int held[{N_JOINTS}];    /* limit_stops: joint i rests on its stop (1 upper, -1 lower, 0 free) */",
        f"double lambda[{N_JOINTS}];    /* derived with qdd: the stops' torques on the held joints, N.m */",
    ),
)
