"""``cobot7 cosim --fmus --policy RUN --compare``: the paper's controller FMU (``Cobot7Controller``,
with the null-space term, as ``cobot7 cosim --fmus`` runs it) and a trained policy's FMU
(``Cobot7Policy``) each closed around the same dynamics FMU (``Cobot7Dynamics``) with the same
plant parameters (a payload and joint friction the controllers do not know: ``--mismatch``), on
the same case, from the same start: the baseline-vs-RL comparison of ``cobot7 bench`` and the
README, in a co-simulation. Each loop is the one its single command runs
(:func:`.cosim_fmus.run_loop`, :func:`.cosim_policy.run_policy_loop`); this module only puts
their figures side by side: ``comparison.json``, ``comparison.md`` and ``comparison.png``
(the position error over time, both controllers).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..atomic import check_out_dir, write_text
from ..errors import missing_path, require_one_of
from ..model.params import Model
from ..motion.cases import CASES
from .cosim_fmus import arm_parameters, run_loop
from .cosim_policy import run_policy_loop
from .reproduce import run_meta

#: The table's controllers, in its order: key, label.
CONTROLLERS = (("controller", "paper's controller (Cobot7Controller.fmu)"), ("policy", "policy (Cobot7Policy.fmu)"))
#: The table's columns: key of a row, header.
COLUMNS = (
    ("rms_position_error_m", "RMS position error (m)"),
    ("final_position_error_m", "final position error (m)"),
    ("max_position_error_m", "max position error (m)"),
    ("max_abs_torque_nm", "max torque (N m)"),
)


def row(t, position_error, tau) -> dict:
    """One controller's figures: the tool's position error to the path's (RMS over the ticks,
    at the last tick, largest) and the largest torque magnitude of any joint, N m (per joint
    too)."""
    e = np.asarray(position_error, dtype=np.float64)
    tau = np.abs(np.asarray(tau, dtype=np.float64))
    return {
        "rms_position_error_m": float(np.sqrt(np.mean(e * e))),
        "final_position_error_m": float(e[-1]),
        "max_position_error_m": float(e.max()),
        "max_abs_torque_nm": float(tau.max()),
        "max_abs_torque_per_joint_nm": [float(x) for x in tau.max(axis=0)],
        "ticks": int(len(e) - 1),
        "t_end_s": float(t[-1]),
    }


def controller_error(run: dict) -> np.ndarray:
    """The controller loop's position error per tick, as ``summary.json`` computes it
    (:func:`.reproduce.metrics`): the tool's position to the path's desired one, m."""
    return np.linalg.norm(run["eta"][:, :3] - run["eta_d"][:, :3], axis=1)


def markdown(case: str, rows: dict, meta: dict) -> str:
    """The comparison table, with what was run."""
    mismatch = meta["mismatch"]
    plant = ", ".join(f"{k} = {v}" for k, v in mismatch.items()) if mismatch else "nominal (the model's)"
    lines = [
        f"# Co-simulation, case {case}: the paper's controller and the policy on one dynamics FMU",
        "",
        (
            f"Plant (dynamics FMU parameters): {plant}. Policy: run {meta['run']}. "
            f"{rows['controller']['ticks']} ticks of {meta['dt_s']:g} s each, FMPy as the master."
        ),
        "",
        "| controller | " + " | ".join(h for _, h in COLUMNS) + " |",
        "|---|" + "---:|" * len(COLUMNS),
    ]
    for key, label in CONTROLLERS:
        lines.append(f"| {label} | " + " | ".join(f"{rows[key][c]:.3e}" for c, _ in COLUMNS) + " |")
    if rows["policy"]["stopped"]:
        lines += ["", f"The policy's loop ended early: {rows['policy']['stopped']}."]
    return "\n".join(lines) + "\n"


def figure(case: str, series: dict, path: Path) -> None:
    """The position error over time of both controllers (log scale), at ``path``."""
    from . import figures as figs

    plt = figs._plt()
    fig, ax = plt.subplots(figsize=(8, 4))
    for key, label in CONTROLLERS:
        t, e = series[key]
        ax.semilogy(t, np.where(e > 0, e, np.nan), label=label, lw=1.2)  # the start, on the path: no 0 on a log axis
    ax.set_title(f"position error of E, case {case}", fontsize=10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    figs._save(fig, path)


def run_cosim_compare(
    case: str,
    policy_fmu: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    controller_fmu: str | os.PathLike | None = None,
    fmu_path: str | os.PathLike | None = None,
    mismatch: dict | None = None,
    run: str | None = None,
    figures: bool = True,
    log=print,
) -> dict:
    """Both loops on ``case`` with the dynamics FMU's parameters of ``mismatch``
    (:func:`.cosim_fmus.arm_parameters`); writes ``comparison.json`` (``meta`` and the rows),
    ``comparison.md`` and, with ``figures``, ``comparison.png`` into ``out_dir`` (default
    ``results/cosim_compare_<case>``); returns the rows and ``out``."""
    from ..export.fmu import check_fmu_file, ensure_fmu

    require_one_of("case", case, CASES, wording=": must be")
    for flag, path, role in (("--controller-fmu", controller_fmu, "controller"), ("--fmu", fmu_path, "dynamics")):
        if path is not None and not Path(path).is_file():
            raise missing_path(flag, path, "no such FMU file")
        if path is not None:
            check_fmu_file(flag, path, role)
    model = Model.default()
    arm = arm_parameters(mismatch, model)  # a bad mismatch fails before any work
    if not Path(policy_fmu).is_file():  # before the controller's loop: not after its seconds of work
        raise missing_path("policy_fmu", policy_fmu, "no such FMU file (Cobot7Policy.fmu, built from a run)")
    out = Path(out_dir) if out_dir is not None else Path("results") / f"cosim_compare_{case}"
    check_out_dir(out)
    controller_fmu = Path(controller_fmu) if controller_fmu else ensure_fmu(spec="controller")
    fmu_path = Path(fmu_path) if fmu_path else ensure_fmu()
    ctl = run_loop(case, controller_fmu, fmu_path, True, model, arm)
    pol = run_policy_loop(case, Path(policy_fmu), fmu_path, model, arm_params=arm)
    e_ctl = controller_error(ctl)
    rows = {
        "controller": {**row(ctl["t"], e_ctl, ctl["tau"]), "saturated_ticks": ctl["saturated_ticks"]},
        "policy": {**row(pol["t"], pol["position_error"], pol["tau"]), "stopped": pol["stopped"]},
    }
    meta = {
        **run_meta(),
        "plant": "fmu",
        "mismatch": mismatch or None,
        "dynamics_parameters": arm,
        "run": run,
        "controller_fmu": str(controller_fmu),
        "policy_fmu": str(policy_fmu),
        "fmu": str(fmu_path),
        "guids": {**ctl["guids"], "policy": pol["guids"]["policy"]},
    }
    write_text(out / "comparison.json", json.dumps({"meta": meta, case: rows}, indent=2) + "\n")
    write_text(out / "comparison.md", markdown(case, rows, meta))
    written = ["comparison.json", "comparison.md"]
    if figures:
        figure(
            case, {"controller": (ctl["t"], e_ctl), "policy": (pol["t"], pol["position_error"])}, out / "comparison.png"
        )
        written.append("comparison.png")
    for key, label in CONTROLLERS:
        r = rows[key]
        log(f"{case:6s} {label}: RMS {r['rms_position_error_m']:.3e} m, final {r['final_position_error_m']:.3e} m")
    log(f"wrote {', '.join(str(out / name) for name in written)}")
    return {**rows, "out": str(out)}
