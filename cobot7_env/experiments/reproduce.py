"""`cobot7 reproduce`: the paper's two cases, kinematic and dynamic stage, figures and summary.

Kinematic stage: CLIK (eq. 19, RK4 at 1 ms) along the docs/model.md#cases path from the IK start.
Dynamic stage: the CLIK joint path (q_d, qd_d, qdd_d) -> computed torque (eq. 25) at 1 kHz -> a
plant: ``dynamic`` on the one ``reproduce(plant=...)`` names (``cobot7 reproduce --plant P``:
"pybullet" by default, or any name of ``plants.base.plant_names()``), ``dynamic_ideal`` always on
the model's own dynamics by RK4 (the FMU co-simulation proper is `cobot7 cosim`).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from ..atomic import check_out_dir, write_text
from ..errors import Cobot7ValueError
from ..model import dynamics as dyn
from ..model import kinematics as kin
from ..model.params import N_JOINTS, Model
from ..model.spec import SPEC
from ..motion import clik as ik
from ..motion.cases import CASE_POINTS, CASES, paper_case, start_configuration
from ..motion.control import KD_DEFAULT, KP_DEFAULT, ComputedTorqueController
from ..motion.trajectory import Line, Trajectory
from ..plants.base import make_plant, plant_info
from ..plants.ideal import IdealPlant
from . import figures as figs

__all__ = [
    "DEFAULT_PLANT",
    "reproduce",
    "run_kinematic",
    "run_dynamic",
    "null_space_experiment",
    "obstacle_experiment",
    "poorly_centred_start",
    "metrics",
    "orientation_error",
    "pose_of",
    "run_meta",
    "record_stage",
]

DEFAULT_PLANT = "pybullet"
# The documented poorly centred start of the null-space experiment: Case 2's start moved along its
# self-motion (the pose at A held) until joint 3 reaches -155 deg; see poorly_centred_start().
POOR_START_Q3_DEG = -155.0
# The obstacle experiment: a sphere beside the elbow's path of Case 2 (see obstacle_experiment()).
OBSTACLE_RADIUS_M = 0.05
OBSTACLE_SAMPLE_STRIDE = 10  # the clearance is evaluated at every 10th sample (10 ms)
# obstacle_experiment()'s entries that are arrays for the figure, not summary.json values.
OBSTACLE_SERIES = (
    "q_with",
    "q_without",
    "series_index",
    "series_t_s",
    "series_clearance_without_m",
    "series_clearance_with_m",
)


def orientation_error(eta_d: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Per-sample rotation angle (rad) between desired and achieved orientation (geodesic)."""
    return kin.rotation_angle(kin.rotation_from_rpy(eta_d[..., 3:]), kin.rotation_from_rpy(eta[..., 3:]))


def pose_of(model: Model, Q: np.ndarray) -> np.ndarray:
    """eta (N, 6) along a joint path (N, 7); a plant may pass through pitch 90 deg, so not strict."""
    return kin.pose_vector(kin.fk(model, Q), strict=False)


def metrics(model: Model, t, Q, QD, eta_d, tau) -> dict:
    """The summary.json figures of one run."""
    eta = pose_of(model, Q)
    pos_err = np.linalg.norm(eta[:, :3] - eta_d[:, :3], axis=1)
    margin = kin.limit_margin(model, Q)
    phi_final = ik.JointMidrange().value_and_gradient(model, Q[-1])[0]
    return {
        "max_position_error_m": float(pos_err.max()),
        "rms_position_error_m": float(np.sqrt(np.mean(pos_err**2))),
        "max_orientation_error_rad": float(orientation_error(eta_d, eta).max()),
        "min_limit_margin": float(margin.min()),
        "max_joint_speed_rad_s": float(np.abs(QD).max()),
        "max_abs_torque_nm": [float(x) for x in np.abs(tau).max(axis=0)],
        "objective_phi_final": float(phi_final),
        "within_limits": bool(np.all((Q >= model.q_min) & (Q <= model.q_max))),  # noqa: SIM300  (Q: the joint trajectory, not a constant)
    }


def run_meta() -> dict:
    """The controller settings every summary.json records (from their defaults, not retyped)."""
    clik = ik.ClikConfig()
    return {
        "dt_s": SPEC.dt,
        "clik_K": float(clik.K),
        "clik_alpha": float(clik.alpha),
        "kp": KP_DEFAULT,
        "kd": KD_DEFAULT,
    }


def record_stage(case_summary: dict, model: Model, stage: str, run: dict, null_space: bool) -> None:
    """Put one run's metrics into ``case_summary[stage]`` (suffix ``_without_null_space`` when off)."""
    m = metrics(model, run["t"], run["q"], run["qd"], run["eta_d"], run["tau"])
    if "saturated_ticks" in run:  # a dynamic stage
        m["saturated_ticks"] = run["saturated_ticks"]
    else:
        m["dls_active"] = bool(run["dls_active"])  # damped least squares ever switched on
    suffix = "" if null_space else "_without_null_space"
    stage_summary = case_summary.setdefault(stage, {})
    for key, value in m.items():
        stage_summary[key + suffix] = value


def run_kinematic(model: Model, case: str, null_space: bool = True, q0=None, config=None) -> dict:
    traj = paper_case(case)
    q0 = start_configuration(model, case) if q0 is None else q0
    config = config or ik.ClikConfig(null_space=null_space)
    res = ik.clik(model, traj, q0, config)
    # The torque this joint motion needs (inverse dynamics), for Fig. 5 and the summary.
    tau = np.array([dyn.rnea(model, q, qd, qdd) for q, qd, qdd in zip(res.q, res.qd, res.qdd)])
    return {
        "t": res.t,
        "q": res.q,
        "qd": res.qd,
        "qdd": res.qdd,
        "eta_d": res.eta_d,
        "eta": res.eta,
        "tau": tau,
        "dls_active": res.dls_active,
    }


def run_dynamic(
    case: str,
    plant,
    null_space: bool = True,
    model: Model | None = None,
    kinematic: dict | None = None,
    start_error_rad: float = 0.0,
) -> dict:
    """Computed torque at 1 kHz on ``plant`` (any object with dt, reset, step, state).

    The controller uses the nominal ``model`` (default: docs/model.md#robot's); the plant may differ.
    """
    model = model or Model.default()
    kinematic = kinematic or run_kinematic(model, case, null_space)
    if abs(plant.dt - SPEC.dt) > 1e-12:
        raise Cobot7ValueError(f"plant.dt = {plant.dt} s: the reference is sampled at {SPEC.dt} s")
    t, q_d, qd_d, qdd_d = kinematic["t"], kinematic["q"], kinematic["qd"], kinematic["qdd"]
    n = len(t)
    ctl = ComputedTorqueController(model)
    plant.reset(q_d[0] + start_error_rad)
    Q, QD, TAU = np.empty((n, N_JOINTS)), np.empty((n, N_JOINTS)), np.empty((n, N_JOINTS))
    saturated = 0
    for k in range(n):
        q, qd = plant.state()
        Q[k], QD[k] = q, qd
        ctl.set_goal(q_d[k], qd_d[k], qdd_d[k])
        TAU[k] = ctl.run_controller(q, qd)
        saturated += ctl.saturated
        if k < n - 1:
            plant.step(TAU[k])
    return {
        "t": t,
        "q": Q,
        "qd": QD,
        "tau": TAU,
        "q_d": q_d,
        "qd_d": qd_d,
        "qdd_d": qdd_d,
        "eta_d": kinematic["eta_d"],
        "eta": pose_of(model, Q),
        "saturated_ticks": int(saturated),
    }


def poorly_centred_start(model: Model) -> np.ndarray:
    """Case 2's start moved along its self-motion until q3 = POOR_START_Q3_DEG (pose at A held).

    The self-motion is CLIK on a stationary target with a null-space term that pushes joint 3
    away from mid-range (eq. 16 with c = e_3 and a negative alpha), stopped at the threshold.
    """
    A = CASE_POINTS["line"][0]
    hold = Trajectory(Line(A, A), 3.0)
    cfg = ik.ClikConfig(alpha=-150.0, objectives=((1.0, ik.JointMidrange(weights=[0, 0, 1, 0, 0, 0, 0])),))
    res = ik.clik(model, hold, start_configuration(model, "line"), cfg, check_limits=False)
    k = int(np.argmax(res.q[:, 2] < math.radians(POOR_START_Q3_DEG)))
    if k == 0:
        raise RuntimeError("the self-motion did not reach the poorly centred start")
    return res.q[k]


def null_space_experiment(model: Model) -> dict:
    q0 = poorly_centred_start(model)
    out = {"start_q_deg": np.degrees(q0).round(3).tolist(), "case": "line"}
    for label, ns in (("with", True), ("without", False)):
        r = run_kinematic(model, "line", q0=q0, config=ik.ClikConfig(null_space=ns))
        m = metrics(model, r["t"], r["q"], r["qd"], r["eta_d"], r["tau"])
        out[f"min_limit_margin_{label}"] = m["min_limit_margin"]
        out[f"max_position_error_m_{label}"] = m["max_position_error_m"]
    out["start_limit_margin"] = float(np.min(kin.limit_margin(model, q0)))
    out["ratio"] = out["min_limit_margin_with"] / out["min_limit_margin_without"]
    return out


def obstacle_experiment(model: Model) -> dict:
    """A sphere beside the elbow (O_4) path of Case 2; midrange + obstacle objective vs midrange alone."""
    free = run_kinematic(model, "line")
    T = kin.frames(model, free["q"][len(free["t"]) // 2])
    elbow = T[4, :3, 3]
    # Place it 8 cm from the elbow, sideways (perpendicular to the upper arm and to z).
    side = np.cross(T[4, :3, 3] - T[2, :3, 3], [0.0, 0.0, 1.0])
    center = elbow + 0.08 * side / np.linalg.norm(side)
    obstacle = ik.ObstacleDistance(center[None, :], np.array([OBSTACLE_RADIUS_M]))
    cfg = ik.ClikConfig(objectives=((1.0, ik.JointMidrange()), (1.0, obstacle)))
    avoid = run_kinematic(model, "line", config=cfg)
    # The clearance along time (every OBSTACLE_SAMPLE_STRIDE-th sample), for the summary and the figure.
    index = np.arange(0, len(free["t"]), OBSTACLE_SAMPLE_STRIDE)
    d_free = np.array([obstacle.min_distance(model, free["q"][k]) for k in index])
    d_avoid = np.array([obstacle.min_distance(model, avoid["q"][k]) for k in index])
    pos_err = float(np.linalg.norm(avoid["eta"][:, :3] - avoid["eta_d"][:, :3], axis=1).max())
    return {
        "center_m": center.round(5).tolist(),
        "radius_m": OBSTACLE_RADIUS_M,
        "min_clearance_without_m": float(d_free.min()),
        "min_clearance_with_m": float(d_avoid.min()),
        "max_position_error_m_with": pos_err,
        # Not in summary.json (OBSTACLE_SERIES): the paths and the clearance along time.
        "q_with": avoid["q"],
        "q_without": free["q"],
        "series_index": index,
        "series_t_s": free["t"][index],
        "series_clearance_without_m": d_free,
        "series_clearance_with_m": d_avoid,
    }


def reproduce(
    out_dir: str | os.PathLike = "results", figures: bool = True, log=print, plant: str = DEFAULT_PLANT
) -> dict:
    """Run everything and write figures, summary.json and report.md into ``out_dir``; the
    ``dynamic`` stage runs on the registered plant ``plant`` (built once, reset for each run),
    ``dynamic_ideal`` on the ideal plant. summary.json's fields are the same for every plant
    (``meta.plant`` names it)."""
    # The log, Fig. 5 and report.md name the plant by its label; an unknown name is a
    # Cobot7ValueError naming the registered ones.
    label = plant_info(plant).label
    out = Path(out_dir)
    check_out_dir(out)  # an unwritable folder fails now, not after the work
    model = Model.default()
    # Built first: a missing extra (mujoco) or compiler (fmu) fails before any work.
    dynamic_plant = make_plant(plant, model, dt=SPEC.dt)
    try:
        return _reproduce(out, figures, log, model, plant, label, dynamic_plant)
    finally:
        dynamic_plant.close()


def _case_figures(model: Model, case: str, runs: dict, out: Path, plant: str, label: str) -> None:
    if plant == DEFAULT_PLANT:
        figs.case_figures(model, case, runs[("kinematic", True)], runs[("dynamic", True)], out)
        return
    # The same files, Fig. 5 titled with the plant's name (case_figures names it by its prefix).
    figs._save(figs.kinematic_figure(model, case, runs[("kinematic", True)]), out / f"fig4_{case}_kinematic.png")
    figs._save(figs.dynamic_figure(case, runs[("dynamic", True)], label), out / f"fig5_{case}_dynamic.png")


def _reproduce(out: Path, figures: bool, log, model: Model, plant: str, label: str, dynamic_plant) -> dict:
    summary: dict = {"meta": {**run_meta(), "plant": plant}}
    t_start = time.perf_counter()
    for case in CASES:
        summary[case] = {}
        runs = {}
        for ns in (True, False):
            suffix = "" if ns else "_without_null_space"
            t0 = time.perf_counter()
            kinr = run_kinematic(model, case, ns)
            runs[("kinematic", ns)] = kinr
            runs[("dynamic", ns)] = run_dynamic(case, dynamic_plant, ns, model, kinr)
            with IdealPlant(model) as ideal:
                runs[("dynamic_ideal", ns)] = run_dynamic(case, ideal, ns, model, kinr)
            for stage in ("kinematic", "dynamic", "dynamic_ideal"):
                record_stage(summary[case], model, stage, runs[(stage, ns)], ns)
            log(
                f"[{time.perf_counter() - t_start:5.1f} s] {case:6s} {'with' if ns else 'without'} null space: "
                f"kinematic {summary[case]['kinematic']['max_position_error_m' + suffix]:.1e} m, "
                f"{label} {summary[case]['dynamic']['max_position_error_m' + suffix]:.1e} m, "
                f"ideal {summary[case]['dynamic_ideal']['max_position_error_m' + suffix]:.1e} m "
                f"({time.perf_counter() - t0:.1f} s)"
            )
        if figures:
            _case_figures(model, case, runs, out, plant, label)
            figs.arm_pictures(model, case, runs[("kinematic", True)], out)
            log(f"[{time.perf_counter() - t_start:5.1f} s] {case:6s} figures written")
    ns_exp = null_space_experiment(model)
    summary["null_space_experiment"] = ns_exp
    log(
        f"[{time.perf_counter() - t_start:5.1f} s] null space from a poorly centred start: margin "
        f"{ns_exp['min_limit_margin_without']:.3f} without, {ns_exp['min_limit_margin_with']:.3f} with"
    )
    obs = obstacle_experiment(model)
    if figures:
        figs.obstacle_figure(model, obs, out)
    summary["obstacle_experiment"] = {k: v for k, v in obs.items() if k not in OBSTACLE_SERIES}
    log(
        f"[{time.perf_counter() - t_start:5.1f} s] obstacle: clearance {obs['min_clearance_without_m']:.3f} m "
        f"without, {obs['min_clearance_with_m']:.3f} m with the obstacle objective"
    )
    summary["meta"]["wall_time_s"] = round(time.perf_counter() - t_start, 2)
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    report = figs.report_markdown(summary, figures)  # it names PyBullet as the dynamic stage's plant
    write_text(out / "report.md", report.replace("`dynamic` is the PyBullet plant", f"`dynamic` is the {label} plant"))
    log(f"wrote {out / 'summary.json'} and {out / 'report.md'} in {summary['meta']['wall_time_s']:.1f} s")
    return summary
