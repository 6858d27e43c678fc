"""``cobot7 cosim --fmus``: the whole loop as FMUs, the controller FMU ``Cobot7Controller`` closed
around the dynamics FMU ``Cobot7Dynamics``, both FMI 2.0 Co-Simulation through FMPy, with a
fixed-step master in the order a Simulink model uses: at each 1 ms tick the controller reads the
arm's q, qd and gives tau (direct feedthrough, no delay), then the arm steps with that tau held,
then the controller steps. No Python computes anything of the control law here; ``cobot7 cosim``
(the Python controller around the dynamics FMU) gives the same torques (tests/experiments).
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

import numpy as np

from ..atomic import check_out_dir, write_text
from ..errors import Cobot7ValueError, missing_path, require_one_of
from ..model.params import N_JOINTS, Model
from ..model.spec import SPEC
from ..motion.cases import CASE_DURATION_S, CASES, start_configuration
from ..plants.quiet import same_cwd
from .reproduce import pose_of, record_stage, run_meta


class Slave:
    """One FMI 2.0 Co-Simulation FMU through FMPy, its variables by name."""

    def __init__(self, path: Path, name: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(str(path))
        self.guid = md.guid
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self._dir = extract(str(path))
        with same_cwd():  # FMPy changes the directory to load the library (plants/quiet.py)
            self.fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=self._dir,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=name,
            )
        self.fmu.instantiate()

    def refs(self, *names: str) -> list[int]:
        return [self.vr[n] for n in names]

    def start(self, values: dict[str, float]) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        if values:
            self.fmu.setReal(self.refs(*values), [float(v) for v in values.values()])
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def close(self) -> None:
        import shutil

        from fmpy.fmi1 import FMICallException

        # An FMU that returned an error is terminated already (the FMI rule).
        with contextlib.suppress(FMICallException):
            self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)


def _vector(prefix: str, n: int = N_JOINTS) -> list[str]:
    return [f"{prefix}[{i}]" for i in range(1, n + 1)]


#: The mismatch keys the dynamics FMU has parameters for (the others, noise and delay, are the
#: env's, outside the plant).
FMU_MISMATCH = ("payload_mass", "payload_offset", "joint_friction")


def arm_parameters(mismatch: dict | None, model: Model) -> dict[str, float]:
    """The dynamics FMU's start values of a plant mismatch (the env's ``payload_mass``,
    ``payload_offset``, ``joint_friction``, checked as the env checks them): ``payload_mass``,
    ``payload_offset[1..3]`` and ``damping[1..7]`` = the model's damping plus the friction, the
    values the env's FMU plant sets (``set_payload``, ``set_damping``). None or {}: none (the
    FMU's own, the model's)."""
    from ..envs.mismatch import PlantMismatch

    if not mismatch:
        return {}
    if not isinstance(mismatch, dict):
        raise Cobot7ValueError(f"mismatch: expected None or a dict with keys among {FMU_MISMATCH}, got {mismatch!r}")
    unknown = sorted(set(mismatch) - set(FMU_MISMATCH))
    if unknown:
        raise Cobot7ValueError(
            f"mismatch: {unknown[0]!r} is no parameter of the dynamics FMU; expected keys among {FMU_MISMATCH}"
        )
    plant = PlantMismatch(**mismatch)  # each value checked, named
    plant.check_model(model)
    v = plant.values()
    return {
        "payload_mass": v["payload_mass"],
        **dict(zip(_vector("payload_offset", 3), map(float, v["payload_offset"]))),
        **dict(zip(_vector("damping"), map(float, np.asarray(model.damping) + v["joint_friction"]))),
    }


def run_loop(
    case: str,
    controller_fmu: Path,
    plant_fmu: Path,
    null_space: bool = True,
    model: Model | None = None,
    arm_params: dict[str, float] | None = None,
) -> dict:
    """One run of the two-FMU loop for ``case`` (the paper's path, the arm starting at rest on
    the IK start of the path); the arrays ``record_stage`` reads, and ``loop_wall_s``, the wall
    time of the loop alone (without loading and initialising the FMUs). ``arm_params``: more
    start values of the dynamics FMU (a plant mismatch: :func:`arm_parameters`)."""
    from ..export.fmu_controller import case_parameters

    model = model if model is not None else Model.default()
    dt = SPEC.dt
    n = int(round(CASE_DURATION_S[case] / dt)) + 1
    ctl, arm = Slave(controller_fmu, "controller"), Slave(plant_fmu, "arm")
    try:
        ctl.start({**case_parameters(case), "null_space": 1.0 if null_space else 0.0, "step_size": dt})
        q0 = start_configuration(model, case)
        arm.start({**dict(zip(_vector("q0"), q0)), "step_size": dt, **(arm_params or {})})
        y = arm.refs(*_vector("q"), *_vector("qd"))
        u = ctl.refs(*_vector("q_meas"), *_vector("qd_meas"))
        out = ctl.refs(*_vector("tau"), *_vector("eta_d", 6), "saturated")
        tau_in = arm.refs(*_vector("tau"))
        X, TAU, ETA_D, SAT = (np.empty((n, 2 * N_JOINTS)), np.empty((n, N_JOINTS)), np.empty((n, 6)), np.empty(n))
        t0 = time.perf_counter()
        for k in range(n):
            X[k] = arm.fmu.getReal(y)
            ctl.fmu.setReal(u, list(X[k]))
            o = ctl.fmu.getReal(out)
            TAU[k], ETA_D[k], SAT[k] = o[:N_JOINTS], o[N_JOINTS : N_JOINTS + 6], o[-1]
            if k < n - 1:
                arm.fmu.setReal(tau_in, list(TAU[k]))
                arm.fmu.doStep(k * dt, dt)
                ctl.fmu.doStep(k * dt, dt)
        loop_wall = time.perf_counter() - t0
    finally:
        ctl.close()
        arm.close()
    Q, QD = X[:, :N_JOINTS], X[:, N_JOINTS:]
    return {
        "t": np.arange(n) * dt,
        "q": Q,
        "qd": QD,
        "tau": TAU,
        "eta_d": ETA_D,
        "eta": pose_of(model, Q),
        "saturated_ticks": int(SAT.sum()),
        "guids": {"controller": ctl.guid, "arm": arm.guid},
        "loop_wall_s": loop_wall,
    }


def run_cosim_fmus(
    case: str,
    out_dir: str | os.PathLike | None = None,
    controller_fmu: str | os.PathLike | None = None,
    fmu_path: str | os.PathLike | None = None,
    log=print,
    mismatch: dict | None = None,
) -> dict:
    """``cobot7 cosim --fmus``: :func:`run_loop` with and without the null-space term; writes
    ``summary.json`` (``<case>.dynamic`` with the keys of ``cobot7 cosim``) into ``out_dir``
    (default ``results/cosim_fmus_<case>``). Both FMUs default to the model file's, built into
    the user's cache when missing. ``mismatch``: the plant the controller does not know, as the
    dynamics FMU's parameters (:func:`arm_parameters`)."""
    from ..export.fmu import check_fmu_file, ensure_fmu

    require_one_of("case", case, CASES, wording=": must be")
    for flag, path in (("--controller-fmu", controller_fmu), ("--fmu", fmu_path)):
        if path is not None and not Path(path).is_file():
            raise missing_path(flag, path, "no such FMU file")
        if path is not None:  # the other FMU, or an FMI 3.0 one: say which one is needed
            check_fmu_file(flag, path, "controller" if flag == "--controller-fmu" else "dynamics")
    out = Path(out_dir) if out_dir is not None else Path("results") / f"cosim_fmus_{case}"
    check_out_dir(out)  # an unwritable folder fails now, not after the work
    model = Model.default()
    arm = arm_parameters(mismatch, model)
    controller_fmu = Path(controller_fmu) if controller_fmu else ensure_fmu(spec="controller")
    fmu_path = Path(fmu_path) if fmu_path else ensure_fmu()
    summary: dict = {
        "meta": {
            **run_meta(),
            "plant": "fmu",
            "controller": "fmu",
            "controller_fmu": str(controller_fmu),
            "fmu": str(fmu_path),
            "mismatch": mismatch or None,
        },
        case: {},
    }
    for ns in (True, False):
        t0 = time.perf_counter()
        run = run_loop(case, controller_fmu, fmu_path, ns, model, arm)
        wall = time.perf_counter() - t0
        record_stage(summary[case], model, "dynamic", run, ns)
        if ns:
            summary["meta"].update(
                guids=run["guids"],
                loop_wall_time_s=round(wall, 3),
                realtime_factor=round(float(run["t"][-1]) / wall, 2),
            )
        key = "max_position_error_m" + ("" if ns else "_without_null_space")
        log(f"{case:6s} {'with' if ns else 'without'} null space: two FMUs {summary[case]['dynamic'][key]:.1e} m")
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    log(f"wrote {out / 'summary.json'}")
    return {
        "max_position_error_m": summary[case]["dynamic"]["max_position_error_m"],
        "realtime_factor": summary["meta"]["realtime_factor"],
        "out": str(out),
    }
