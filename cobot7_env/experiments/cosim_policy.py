"""``cobot7 cosim --fmus --policy RUN``: a trained policy as an FMU (``Cobot7Policy``, built from
the run by :mod:`cobot7_agents.policy_fmu`) closed around the dynamics FMU ``Cobot7Dynamics``, both
FMI 2.0 Co-Simulation through FMPy, in the master order of ``cobot7 cosim --fmus``: at each tick
the policy reads the arm's q, qd and gives tau (direct feedthrough), the arm steps with it held,
then the policy steps. The episode is the env's: the case's start configuration at rest, the
env's episode length (``t_f`` times the action rate, in ticks), no noise.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ..atomic import check_out_dir, write_text
from ..errors import Cobot7ValueError, missing_path, require_one_of
from ..model.params import N_JOINTS, Model
from ..motion.cases import CASE_DURATION_S, CASES, start_configuration
from .cosim_fmus import Slave, _vector, arm_parameters
from .reproduce import pose_of, run_meta


def run_policy_loop(
    case: str | None,
    policy_fmu: Path,
    plant_fmu: Path,
    model: Model | None = None,
    goal=None,
    arm_params: dict[str, float] | None = None,
    path: dict[str, float] | None = None,
) -> dict:
    """One episode of the policy FMU around the dynamics FMU on ``case`` (a Track policy; the
    case's start configuration and duration), to ``goal`` (a Reach policy, case None: the
    env's start and episode, the FMU's start values and stop time) or along ``path`` (a
    TrackRandom policy, case None: the FMU's path parameters, e.g.
    :func:`cobot7_env.export.fmu_policy_path.path_parameters` of one of the env's references; its
    start configuration ``q0``, the FMU's stop time): per tick k = 0..n the
    arm's ``q``, ``qd``, the policy's ``tau`` and ``position_error`` (the torques of tick n are
    what the policy would apply next), the held ``action`` and the ``observation`` per tick, and
    ``loop_wall_s``; ``stopped``: None, or why the loop ended before the episode's end (the arm
    ran away: the env's episode ends earlier, at a joint limit). ``arm_params``: more start
    values of the dynamics FMU (a plant mismatch: :func:`.cosim_fmus.arm_parameters`)."""
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException

    from ..export.fmu_policy import POLICY_CASES

    model = model if model is not None else Model.default()
    md = read_model_description(str(policy_fmu))
    starts = {v.name: v.start for v in md.modelVariables}
    dt = float(starts["step_size"])  # the env's tick
    kind = "Reach" if "goal[1]" in starts else "TrackRandom" if "path_kind" in starts else "Track"
    given = [name for name, v in (("case", case), ("goal", goal), ("path", path)) if v is not None]
    if given != [{"Track": "case", "Reach": "goal", "TrackRandom": "path"}[kind]]:
        raise Cobot7ValueError(
            f"case = {case!r}, goal = {goal!r}, path = {path!r}: a Track policy FMU takes a case, a Reach one a "
            f"goal, a TrackRandom one a path (one of the three); {policy_fmu} is a {kind} policy's"
        )
    if path is not None:
        n = int(round(float(md.defaultExperiment.stopTime) / dt))  # the env's episode
        q0 = np.array([float(path[v]) for v in _vector("q0")])
        params = dict(path)
    elif case is not None:
        n, q0 = int(round(CASE_DURATION_S[case] / dt)), start_configuration(model, case)
        params = {"case": float(POLICY_CASES.index(case))}
    else:
        n = int(round(float(md.defaultExperiment.stopTime) / dt))  # the env's episode
        q0 = np.array([float(starts[v]) for v in _vector("q_meas")])  # the env's start
        params = dict(zip(_vector("goal", 3), (float(x) for x in goal)))
    actions, observation = (
        sorted((v for v in starts if v.startswith(f"{key}[")), key=lambda s: int(s[len(key) + 1 : -1]))
        for key in ("action", "observation")
    )
    pol, arm = Slave(policy_fmu, "policy"), Slave(plant_fmu, "arm")
    try:
        pol.start(params)
        arm.start({**dict(zip(_vector("q0"), q0)), "step_size": dt, **(arm_params or {})})
        y = arm.refs(*_vector("q"), *_vector("qd"))
        u = pol.refs(*_vector("q_meas"), *_vector("qd_meas"))
        out = pol.refs(*_vector("tau"), "position_error", *actions, *observation)
        tau_in = arm.refs(*_vector("tau"))
        X, Y = np.empty((n + 1, 2 * N_JOINTS)), np.empty((n + 1, N_JOINTS + 1 + len(actions) + len(observation)))
        t0, stopped = time.perf_counter(), None
        for k in range(n + 1):
            X[k] = arm.fmu.getReal(y)
            pol.fmu.setReal(u, list(X[k]))
            Y[k] = pol.fmu.getReal(out)
            if k < n:
                arm.fmu.setReal(tau_in, list(Y[k, :N_JOINTS]))
                try:
                    arm.fmu.doStep(k * dt, dt)
                except FMICallException as exc:  # the arm ran away (its runaway bounds): the episode ends
                    stopped = f"tick {k}: the dynamics FMU's doStep failed ({exc})"
                    X, Y, n = X[: k + 1], Y[: k + 1], k
                    break
                pol.fmu.doStep(k * dt, dt)
        loop_wall = time.perf_counter() - t0
    finally:
        pol.close()
        arm.close()
    Q = X[:, :N_JOINTS]
    return {
        "t": np.arange(n + 1) * dt,
        "q": Q,
        "qd": X[:, N_JOINTS:],
        "tau": Y[:, :N_JOINTS],
        "position_error": Y[:, N_JOINTS],
        "action": Y[:, N_JOINTS + 1 : N_JOINTS + 1 + len(actions)],
        "observation": Y[:, N_JOINTS + 1 + len(actions) :],
        "eta": pose_of(model, Q),
        "guids": {"policy": pol.guid, "arm": arm.guid},
        "stopped": stopped,
        "loop_wall_s": loop_wall,
    }


def summarize(run: dict) -> dict:
    """The loop's summary: the position error's maximum, RMS and final value, m."""
    e = run["position_error"]
    return {
        "max_position_error_m": float(e.max()),
        "rms_position_error_m": float(np.sqrt(np.mean(e * e))),
        "final_position_error_m": float(e[-1]),
        "ticks": int(len(e) - 1),
        "stopped": run["stopped"],
    }


def run_cosim_policy(
    case: str,
    policy_fmu: str | os.PathLike,
    out_dir: str | os.PathLike | None = None,
    fmu_path: str | os.PathLike | None = None,
    run: str | None = None,
    log=print,
    mismatch: dict | None = None,
) -> dict:
    """``cobot7 cosim --fmus --policy RUN``: :func:`run_policy_loop`; writes ``summary.json`` into
    ``out_dir`` (default ``results/cosim_policy_<case>``). ``mismatch``: the plant, as the
    dynamics FMU's parameters (:func:`.cosim_fmus.arm_parameters`)."""
    from ..export.fmu import check_fmu_file, ensure_fmu

    require_one_of("case", case, CASES, wording=": must be")
    if fmu_path is not None:
        if not Path(fmu_path).is_file():
            raise missing_path("--fmu", fmu_path, "no such FMU file")
        check_fmu_file("--fmu", fmu_path, "dynamics")
    out = Path(out_dir) if out_dir is not None else Path("results") / f"cosim_policy_{case}"
    check_out_dir(out)
    model = Model.default()
    arm = arm_parameters(mismatch, model)
    fmu_path = Path(fmu_path) if fmu_path else ensure_fmu()
    t0 = time.perf_counter()
    loop = run_policy_loop(case, Path(policy_fmu), fmu_path, model, arm_params=arm)
    wall = time.perf_counter() - t0
    summary = {
        "meta": {
            **run_meta(),
            "plant": "fmu",
            "controller": "policy_fmu",
            "run": run,
            "fmu": str(fmu_path),
            "mismatch": mismatch or None,
            "guids": loop["guids"],
            "loop_wall_time_s": round(wall, 3),
        },
        case: summarize(loop),
    }
    log(f"{case:6s} policy FMU around the dynamics FMU: max position error {loop['position_error'].max():.3e} m")
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    log(f"wrote {out / 'summary.json'}")
    return {**summary[case], "out": str(out)}
