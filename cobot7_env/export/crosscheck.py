"""``cobot7 fmu crosscheck --out DIR``: the dynamics FMU in the layout of the FMI cross-check
repository (https://github.com/modelica/fmi-cross-check), as an exporting tool publishes it, with
the importer-side results of FMPy (issue 29 item 3, in part: the dynamics FMU on this machine's
platform; docs/fmu.md#cross-check)::

    DIR/fmus/<2.0|3.0>/<cs|me>/<platform>/cobot7_env/<version>/Cobot7Dynamics/
        Cobot7Dynamics.fmu, _in.csv, _ref.csv, _ref.opt, ReadMe.txt
    DIR/results/<2.0|3.0>/<cs|me>/<platform>/FMPy/<version>/cobot7_env/<version>/Cobot7Dynamics/
        Cobot7Dynamics_out.csv, ReadMe.txt, passed (only when the result is within the reference's
        band: FMPy's ``validate_result``)

The reference results do not come from the FMU: they are the numpy reference dynamics
(:func:`cobot7_env.model.dynamics.rk4_step`, the model file's Python path) under the torques of
``_in.csv``, the Case 2 start's gravity compensation plus a constant offset per joint (constant, so
that a Co-Simulation's held input and a Model Exchange importer's interpolated one are the same
signal).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from .._version import __version__
from ..errors import Cobot7ValueError
from ..model import dynamics as dyn
from ..model.params import N_JOINTS, Model

TOOL = "cobot7_env"
MODEL_NAME = "Cobot7Dynamics"
#: The scenario: its length, the reference's RK4 step and the output grid, s.
STOP_TIME = 1.0
STEP_SIZE = 1e-3
OUTPUT_INTERVAL = 1e-2
#: The relative tolerance of _ref.opt (an importer's solver setting, as the cross-check rules ask).
REL_TOL = 1e-6
#: The torque offset on top of the gravity compensation at the start, a fraction of tau_max per
#: joint, chosen so that each joint moves 0.16 to 0.74 rad within STOP_TIME and stays inside its
#: limits (the distal joints are light: their fractions are small).
OFFSET_FRACTION = np.array([0.01, -0.002, 0.02, -0.002, 0.005, -0.001, 0.00003])
Q = [f"q[{i + 1}]" for i in range(N_JOINTS)]
TAU = [f"tau[{i + 1}]" for i in range(N_JOINTS)]


def scenario(model: Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q0, tau, reference): the Case 2 start, the constant torque, and the numpy reference's
    q on the output grid (rows: time 0, OUTPUT_INTERVAL, ..., STOP_TIME)."""
    from ..motion.cases import SPEC_START_Q_DEG

    q0 = np.radians(SPEC_START_Q_DEG["line"])
    tau = dyn.compute_gravity(model, q0) + OFFSET_FRACTION * np.asarray(model.tau_max)
    per_output = round(OUTPUT_INTERVAL / STEP_SIZE)
    q, qd, rows = q0.copy(), np.zeros(N_JOINTS), [q0.copy()]
    for _ in range(round(STOP_TIME / OUTPUT_INTERVAL)):
        for _ in range(per_output):
            q, qd = dyn.rk4_step(model, q, qd, tau, STEP_SIZE)
        rows.append(np.array(q))
    return q0, tau, np.array(rows)


def _csv(path: Path, names: list[str], rows: np.ndarray) -> None:
    """A cross-check CSV: a header of quoted names, time first, one row per sample."""
    header = ",".join(f'"{n}"' for n in ["time", *names])
    lines = [",".join(repr(float(x)) for x in row) for row in rows]
    path.write_text("\n".join([header, *lines]) + "\n", encoding="utf-8")


def _times() -> np.ndarray:
    return np.linspace(0.0, STOP_TIME, round(STOP_TIME / OUTPUT_INTERVAL) + 1)


def _readme(kind: str, version: str) -> str:
    return (
        f"{MODEL_NAME} (FMI {version}, {'Co-Simulation' if kind == 'cs' else 'Model Exchange'}): the "
        "rigid-body dynamics of the cobot7 7-DOF arm, exported by cobot7_env "
        f"{__version__} (`cobot7 fmu crosscheck`).\n"
        "Inputs: tau[1..7] (N.m), constant: gravity compensation at the Case 2 start plus an "
        "offset. Outputs compared: q[1..7] (rad).\n"
        "The reference is the project's numpy dynamics (cobot7_env.model.dynamics.rk4_step, "
        f"RK4 at {STEP_SIZE:g} s), not the FMU.\n"
    )


def write_fmus(out: Path, fmus: dict[str, Path], platform: str, model: Model | None = None) -> list[Path]:
    """Write the fmus/ tree for ``fmus`` ({"2.0": path, "3.0": path}, each a CS + ME FMU of the
    model); returns the model folders written."""
    model = model if model is not None else Model.default()
    _, tau, reference = scenario(model)
    written = []
    for version, fmu in fmus.items():
        for kind in ("cs", "me"):
            folder = out / "fmus" / version / kind / platform / TOOL / __version__ / MODEL_NAME
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copy(fmu, folder / f"{MODEL_NAME}.fmu")
            times = np.array([0.0, STOP_TIME])
            _csv(folder / f"{MODEL_NAME}_in.csv", TAU, np.column_stack([times, np.tile(tau, (2, 1))]))
            _csv(folder / f"{MODEL_NAME}_ref.csv", Q, np.column_stack([_times(), reference]))
            (folder / f"{MODEL_NAME}_ref.opt").write_text(
                f"StartTime,0.0\nStopTime,{STOP_TIME!r}\nStepSize,{STEP_SIZE!r}\nRelTol,{REL_TOL!r}\n",
                encoding="utf-8",
            )
            (folder / "ReadMe.txt").write_text(_readme(kind, version), encoding="utf-8")
            written.append(folder)
    return written


def simulate(folder: Path) -> np.ndarray:
    """FMPy's result of the FMU in a fmus/ model folder under its _in.csv and _ref.opt: time and
    q[1..7] on the output grid (FMI 3.0: its arrays as those scalars)."""
    from fmpy import read_model_description, simulate_fmu
    from fmpy.util import read_csv, read_ref_opt_file

    version, kind = folder.parts[-6], folder.parts[-5]
    if version not in ("2.0", "3.0") or kind not in ("cs", "me"):
        raise Cobot7ValueError(f"folder: {folder} is not a cross-check model folder (fmus/<2.0|3.0>/<cs|me>/...)")
    fmu = folder / f"{MODEL_NAME}.fmu"
    opt = read_ref_opt_file(str(folder / f"{MODEL_NAME}_ref.opt"))
    signals = read_csv(str(folder / f"{MODEL_NAME}_in.csv"))
    if read_model_description(str(fmu)).fmiVersion == "3.0":  # FMI 3.0: tau is one array
        array = np.zeros(signals.size, dtype=[("time", np.float64), ("tau", np.float64, (N_JOINTS,))])
        array["time"] = signals["time"]
        array["tau"] = np.column_stack([signals[n] for n in TAU])
        signals, outputs = array, ["q"]
    else:
        outputs = Q
    extra = dict(solver="CVode", relative_tolerance=opt["RelTol"]) if kind == "me" else {}
    result = simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation" if kind == "cs" else "ModelExchange",
        start_time=opt["StartTime"],
        stop_time=opt["StopTime"],
        step_size=opt["StepSize"],
        output_interval=OUTPUT_INTERVAL,
        record_events=False,
        input=signals,
        output=outputs,
        **extra,
    )
    q = result["q"] if "q" in (result.dtype.names or ()) else np.column_stack([result[n] for n in Q])
    return np.column_stack([result["time"], q])


def write_results(out: Path, folders: list[Path]) -> dict[Path, str | None]:
    """The results/ tree: FMPy's result of each fmus/ folder, and ``passed`` where FMPy's
    ``validate_result`` finds no problem; returns each result folder's problem (None: passed)."""
    import fmpy
    from fmpy.cross_check import validate_result
    from fmpy.util import read_csv

    problems: dict[Path, str | None] = {}
    for folder in folders:
        version, kind, platform = folder.parts[-6], folder.parts[-5], folder.parts[-4]
        target = out / "results" / version / kind / platform / "FMPy" / fmpy.__version__ / TOOL / __version__
        target = target / MODEL_NAME
        target.mkdir(parents=True, exist_ok=True)
        res = target / f"{MODEL_NAME}_out.csv"
        _csv(res, Q, simulate(folder))
        problem = validate_result(
            result=read_csv(str(res)),
            reference=read_csv(str(folder / f"{MODEL_NAME}_ref.csv")),
            t_start=0.0,
            t_stop=STOP_TIME,
        )
        (target / "ReadMe.txt").write_text(
            f"Simulated with FMPy {fmpy.__version__} ({'CVode' if kind == 'me' else 'the FMU'}'s solver) "
            "by `cobot7 fmu crosscheck`.\n",
            encoding="utf-8",
        )
        if problem is None:
            (target / "passed").write_text("", encoding="utf-8")
        problems[target] = problem
    return problems


def crosscheck(out: str | Path, model: Model | None = None) -> dict[Path, str | None]:
    """Build the dynamics FMU (FMI 2.0 and 3.0, this platform's binary) and write ``out`` in the
    cross-check layout with FMPy's results; returns each result's problem (None: passed)."""
    import tempfile

    from . import fmu as fmu_tools
    from .fmu_binaries import native_platform

    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="cobot7_crosscheck_") as tmp:
        fmus = {
            f"{v}.0": fmu_tools.build_fmu(Path(tmp) / f"fmi{v}" / f"{MODEL_NAME}.fmu", model=model, fmi_version=v)
            for v in (2, 3)
        }
        folders = write_fmus(out, fmus, native_platform().name, model)
    return write_results(out, folders)
