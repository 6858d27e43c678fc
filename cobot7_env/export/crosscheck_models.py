"""The models of ``cobot7 fmu crosscheck`` (:mod:`.crosscheck`): for each FMU, its inputs and
compared outputs, its scenario and the reference result from the numpy reference model of
:mod:`cobot7_env.model.dynamics` (``*_ref``: the paper's eqs. 21-23 written literally, never the
C core ``csrc/c7dyn.c`` that the FMUs are compiled from).

* Cobot7Dynamics (CS and ME): from the Case 2 start at rest, a constant torque, the gravity
  compensation at the start plus an offset per joint; the reference integrates
  qdd = M^-1 (tau - C qd - g - b qd) (eqs. 20-23) with the classic RK4 at ``STEP_SIZE``, as the
  FMU's Co-Simulation does.
* Cobot7Controller (CS): the measured state held at the path's start configuration, at rest, while
  the CLIK reference of Case 2 runs on (eq. 19, as
  :func:`cobot7_env.experiments.reproduce.run_kinematic` computes it); the reference torque is eq. (25),
  u = M(q) (qdd_d + Kd qd_d + Kp (q_d - q)) + g(q) at qd = 0, from the numpy M and g, saturated at
  tau_max. Its inputs are constant, so its error grows with the path and the torque changes at
  every sample.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from ..model import dynamics as dyn
from ..model.params import N_JOINTS, Model

__all__ = ["STEP_SIZE", "OUTPUT_INTERVAL", "REL_TOL", "CrossModel", "MODELS", "fmi3_names", "reference"]

#: The reference's step (the RK4 step of the dynamics, the controller's sample time), s; the
#: output grid, s; the relative tolerance of _ref.opt (an importer's solver setting, as the
#: cross-check rules ask).
STEP_SIZE = 1e-3
OUTPUT_INTERVAL = 1e-2
REL_TOL = 1e-6
#: The dynamics scenario's length, s.
DYNAMICS_STOP_TIME = 1.0
#: The dynamics' torque offset on top of the gravity compensation at the start, a fraction of
#: tau_max per joint, chosen so that each joint moves 0.16 to 0.74 rad within the scenario and
#: stays inside its limits (the distal joints are light: their fractions are small).
OFFSET_FRACTION = np.array([0.01, -0.002, 0.02, -0.002, 0.005, -0.001, 0.00003])


def _names(name: str, n: int = N_JOINTS) -> tuple[str, ...]:
    return tuple(f"{name}[{i + 1}]" for i in range(n))


def fmi3_names(scalars: Iterable[str]) -> dict[str, int]:
    """FMI 2.0's indexed scalars ("tau[1]", ...) -> FMI 3.0's arrays and their sizes, in order."""
    arrays: dict[str, int] = {}
    for s in scalars:
        base = s.split("[")[0]
        arrays[base] = arrays.get(base, 0) + 1
    return arrays


@dataclass(frozen=True)
class CrossModel:
    """One FMU of the cross-check: its name (the FMU's modelIdentifier), its spec in
    :func:`cobot7_env.export.fmu.build_fmu`, its interfaces, its inputs and compared outputs (FMI
    2.0 names), the words of its ReadMe and its scenario: ``scenario(model)`` is (the constant
    inputs, the reference rows: time and the outputs on the output grid)."""

    name: str
    spec: str
    kinds: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    what: str
    inputs_text: str
    outputs_text: str
    reference_text: str
    scenario: Callable[[Model], tuple[np.ndarray, np.ndarray]]


def _grid(stop: float) -> np.ndarray:
    return np.linspace(0.0, stop, round(stop / OUTPUT_INTERVAL) + 1)


def forward_dynamics_ref(model: Model, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qdd = M^-1 (tau - C qd - g - b qd) from the numpy references (eqs. 20-23)."""
    bias = dyn.rnea_ref(model, q, qd, np.zeros(N_JOINTS))  # C qd + g + b qd
    return np.linalg.solve(dyn.mass_matrix_ref(model, q), tau - bias)


def dynamics_scenario(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """The constant torque and the numpy reference's q on the output grid."""
    from ..motion.cases import SPEC_START_Q_DEG

    q0 = np.radians(SPEC_START_Q_DEG["line"])
    tau = dyn.gravity_ref(model, q0) + OFFSET_FRACTION * np.asarray(model.tau_max)
    h, per_output = STEP_SIZE, round(OUTPUT_INTERVAL / STEP_SIZE)
    x, rows = np.concatenate([q0, np.zeros(N_JOINTS)]), [q0.copy()]

    def f(x: np.ndarray) -> np.ndarray:  # the state (q, qd) and its rate (qd, qdd)
        return np.concatenate([x[N_JOINTS:], forward_dynamics_ref(model, x[:N_JOINTS], x[N_JOINTS:], tau)])

    for _ in range(round(DYNAMICS_STOP_TIME / OUTPUT_INTERVAL)):
        for _ in range(per_output):  # the classic RK4, as the FMU's Co-Simulation steps
            k1 = f(x)
            k2 = f(x + h / 2 * k1)
            k3 = f(x + h / 2 * k2)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3))
        rows.append(x[:N_JOINTS])
    return tau, np.column_stack([_grid(DYNAMICS_STOP_TIME), np.array(rows)])


def controller_scenario(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """The measured state held at the start (q0, 0) and eq. (25)'s torque, from the numpy M and g,
    toward the CLIK reference's sample at each output time."""
    from ..model.spec import SPEC
    from ..motion import clik
    from ..motion.cases import paper_case, start_configuration

    # the CLIK reference of Case 2 as run_kinematic computes it (experiments/, a layer above)
    res = clik.clik(model, paper_case("line"), start_configuration(model, "line"), clik.ClikConfig(null_space=True))
    kin = {"t": res.t, "q": res.q, "qd": res.qd, "qdd": res.qdd}
    q0 = kin["q"][0]
    M, g = dyn.mass_matrix_ref(model, q0), dyn.gravity_ref(model, q0)
    times = _grid(float(kin["t"][-1]))
    rows = []
    for t in times:
        k = round(t / STEP_SIZE)
        y = kin["qdd"][k] + SPEC.kd * kin["qd"][k] + SPEC.kp * (kin["q"][k] - q0)  # eq. (25) at qd = 0
        rows.append(np.clip(M @ y + g, -np.asarray(model.tau_max), np.asarray(model.tau_max)))
    return np.concatenate([q0, np.zeros(N_JOINTS)]), np.column_stack([times, np.array(rows)])


_REFERENCES: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _model_key(model: Model) -> tuple:
    """Every field of ``model`` as bytes: equal models, equal keys (Model compares by identity)."""
    return tuple(
        v if isinstance(v, (str, bool)) else np.asarray(v, np.float64).tobytes()
        for v in (getattr(model, f.name) for f in dataclasses.fields(model))
    )


def reference(cm: CrossModel, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """``cm.scenario(model)``, computed once per model's content in a process (the dynamics' numpy
    reference takes tens of seconds); read-only arrays."""
    key = (cm.name, _model_key(model), DYNAMICS_STOP_TIME)
    if key not in _REFERENCES:
        arrays = tuple(np.array(a, np.float64) for a in cm.scenario(model))
        for a in arrays:
            a.setflags(write=False)
        _REFERENCES[key] = (arrays[0], arrays[1])
    return _REFERENCES[key]


MODELS = {
    m.name: m
    for m in (
        CrossModel(
            "Cobot7Dynamics",
            "dynamics",
            ("cs", "me"),
            _names("tau"),
            _names("q"),
            "the rigid-body dynamics of the cobot7 7-DOF arm",
            "tau[1..7] (N.m), the gravity compensation at the Case 2 start plus an offset",
            "q[1..7] (rad)",
            "the project's numpy reference dynamics (cobot7_env.model.dynamics.*_ref, RK4 at StepSize)",
            dynamics_scenario,
        ),
        CrossModel(
            "Cobot7Controller",
            "controller",
            ("cs",),
            _names("q_meas") + _names("qd_meas"),
            _names("tau"),
            "the paper's controller of the cobot7 7-DOF arm (CLIK reference, computed torque; Case 2)",
            "q_meas[1..7] (rad), the path's start configuration; qd_meas[1..7] = 0 (rad/s)",
            "tau[1..7] (N.m)",
            "eq. (25) from the project's numpy reference M and g (cobot7_env.model.dynamics.*_ref) "
            "toward the Python CLIK reference (run_kinematic)",
            controller_scenario,
        ),
    )
}
