"""``cobot7 bench``: the paper's controller and every trained agent on the same seeded episodes.

Every run directory under ``runs_dir`` with a ``model.zip`` (``cobot7 train`` or ``cobot7 bc``) is
evaluated deterministically on its env ID and control mode, on each plant of ``PLANTS`` (the nominal
one and :data:`cobot7_agents.config.MISMATCH`) and each physics engine of ``engines`` (PyBullet
unless asked: :mod:`cobot7_agents.engines`), with reset seeds ``seed, seed + 1, ...``; the expert
(:class:`cobot7_env.envs.expert.Expert`) runs on exactly the same env configurations and seeds. The
benchmark env keeps only the agent's *interface* kwargs (control mode, action rate, residual and
task-mode scales, success radius): reward weights are each run's own training choice, so every
policy's return is measured with the env's default reward, and the plant comes from the benchmark.

A missing runs directory, or one where no run can be benched (without ``expert_envs``), is an
error and nothing is written; a run that cannot be (a bad config.yaml, a model.zip that does not
load, an unfinished run) is reported by path and skipped, and listed under the tables.

Outputs in ``out``: the tables, ``bench.json`` and the plots of :mod:`cobot7_agents.bench_report`,
and ``bench_meta.json``. Everything but ``bench_meta.json`` (date, machine, command) is a function
of the runs and the seed only.

Columns (:data:`cobot7_agents.bench_report.COLUMNS`): success rate (Reach: ``info["is_success"]``
at the episode's end; Track: no termination and a position error below ``TRACK_SUCCESS_M`` at every
step); position error mean, RMS and max over all steps, and at the final step (m); orientation error
mean (rad, geodesic); the smallest joint-limit margin seen (fraction of the range); torque RMS (sqrt
of the mean over steps of ``info["effort"]`` = mean over ticks and joints of (tau/tau_max)^2, so a
fraction of tau_max); return (mean over episodes); episodes; terminated episodes; training steps and
wall time (s).
"""

from __future__ import annotations

import functools
import json
import sys
import time
from pathlib import Path
from typing import cast

import numpy as np

from cobot7_env.errors import Cobot7ValueError

from . import bench_report, locking, runs, wrappers
from . import engines as engmod
from .config import MISMATCH, check_algo
from .envids import check_env

PLANTS = {"nominal": {}, "mismatch": dict(MISMATCH)}
#: A tracking episode succeeds when its position error stays below this at every step, m.
TRACK_SUCCESS_M = 0.01
#: Env kwargs that define the interface a policy acts through (kept from a run's config).
INTERFACE_KEYS = (
    "control",
    "action_rate_hz",
    "residual_fraction",
    "max_linear_speed",
    "max_angular_speed",
    "distance_threshold",
    # what the policy observes (camera observations: its network takes their Dict keys)
    "obs_mode",
    "cameras",
    "image_size",
)


def scan_runs(runs_dir: str | Path) -> tuple[list[dict], list[dict]]:
    """(finished run directories, skipped ones) under ``runs_dir`` (any depth), sorted by path.

    A run is a directory with a config.yaml (``checkpoints/`` folders excluded). It is benched if
    its config is a cobot7 run's, it has a model.zip, meta.json says it finished, and its model
    (and VecNormalize statistics) load; otherwise it is skipped, as ``{"path", "reason"}``. A
    missing ``runs_dir`` is an error.
    """
    if not Path(runs_dir).is_dir():
        raise runs.missing_path("--runs", runs_dir, "no such directory (where cobot7 train and bc put their runs)")
    found: list[dict] = []
    skipped: list[dict] = []
    for cfg_path in sorted(Path(runs_dir).rglob(runs.CONFIG)):
        run_dir = cfg_path.parent
        if runs.CHECKPOINTS in run_dir.relative_to(runs_dir).parts:
            continue
        reason, run = _check_run(run_dir)
        if reason:
            skipped.append({"path": str(run_dir), "reason": reason})
        else:
            found.append(cast(dict, run))  # no reason: the run loaded
    return found, skipped


def _check_run(run_dir: Path) -> tuple[str | None, dict | None]:
    """(why ``run_dir`` cannot be benched, or None; its record)."""
    import yaml

    try:
        cfg = runs.read_run_config(run_dir)
        check_env(cfg["env_id"])
        check_algo(cfg["algo"])
        wrappers.check_env_wrapper(cfg.get("env_wrapper"))
    except (Cobot7ValueError, yaml.YAMLError, OSError) as exc:
        return f"bad config.yaml: {' '.join(str(exc).split())}", None
    try:
        meta = runs.read_meta(run_dir)
    except (Cobot7ValueError, OSError) as exc:
        return f"bad meta.json: {' '.join(str(exc).split())}", None
    if not (run_dir / runs.MODEL).exists():
        return f"unfinished: no {runs.MODEL} (steps {meta.get('steps', '?')} of {meta.get('target_steps', '?')})", None
    if meta and not meta.get("finished", True):
        return (
            f"unfinished: meta.json says finished: false (steps {meta.get('steps', '?')} of "
            f"{meta.get('target_steps', '?')}); its model.zip is an older one"
        ), None
    run = {"dir": run_dir, "name": run_dir.name, "cfg": cfg, "meta": meta}
    env = None
    try:
        from .vecenv import make_env

        env = make_env(cfg["env_id"], interface_kwargs(cfg.get("env_kwargs", {})))
        model = load_agent(run, env).model  # load_agent's predict carries its model
        why = _mismatch(cfg, model, wrappers.wrap(env, cfg.get("env_wrapper")))
    except Exception as exc:  # noqa: BLE001  (a truncated or foreign file: any error of the unpickling is possible)
        return f"cannot load its model: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}", None
    finally:
        if env is not None:
            env.close()
    return why, None if why else run


def _shapes(space):
    """A space's kind and shape, per key of a Dict space: what a policy's input and output need."""
    subspaces = getattr(space, "spaces", None)
    if isinstance(subspaces, dict):
        return {k: _shapes(v) for k, v in subspaces.items()}
    return f"{type(space).__name__}{tuple(space.shape or ())}"


def _mismatch(cfg: dict, model, env) -> str | None:
    """Why ``model`` cannot act in ``env`` (its config's env), or None: the model's spaces are not
    the env's (a model.zip of another run, e.g. task mode where config.yaml says torque)."""
    for what in ("observation_space", "action_space"):
        mine, theirs = _shapes(getattr(model, what)), _shapes(getattr(env, what))
        if mine != theirs:
            control = cfg.get("env_kwargs", {}).get("control", "torque")
            return (
                f"its model.zip does not fit its config.yaml ({cfg['env_id']}, control {control}): "
                f"{what} {mine} in the model, {theirs} in the env"
            )
    return None


def find_runs(runs_dir: str | Path) -> list[dict]:
    """The finished, loadable run directories of :func:`scan_runs`."""
    return scan_runs(runs_dir)[0]


def interface_kwargs(env_kwargs: dict) -> dict:
    return {k: env_kwargs[k] for k in INTERFACE_KEYS if k in env_kwargs}


def load_agent(run: dict, env=None):
    """A predict(obs) -> action function for a run directory (deterministic actions); ``env`` (default:
    one made with the run's interface kwargs) is what its VecNormalize statistics wrap."""
    from .loading import load_model, load_vecnormalize

    # no replay buffer (HER's would need an env) for evaluation
    model = load_model(run["dir"] / runs.MODEL, run["cfg"]["algo"], inference=True)
    stats, wrapper = run["dir"] / runs.VECNORMALIZE, run["cfg"].get("env_wrapper")
    vecnorm, made = None, None
    if env is None and (stats.exists() or wrapper):
        from .vecenv import make_env

        env = made = make_env(run["cfg"]["env_id"], interface_kwargs(run["cfg"].get("env_kwargs", {})))
    try:
        space = None if env is None else env.observation_space
        if stats.exists():
            vecnorm = load_vecnormalize(stats, wrappers.wrap(env, wrapper))
    finally:
        if made is not None:
            made.close()  # only its spaces were needed

    def predict(obs):
        if vecnorm is not None:
            obs = vecnorm.normalize_obs(obs)
        action, _ = model.predict(obs, deterministic=True)
        return action

    predict.model = model  # type: ignore[attr-defined]  # what scan_runs checks against the env
    return wrappers.adapt(predict, wrapper, space)


def evaluate(
    env_id: str, env_kwargs: dict, make_predict, episodes: int, seed: int, max_episode_steps: int | None = None
) -> dict:
    """Run ``episodes`` episodes (reset seeds seed, seed + 1, ...); ``make_predict(env)`` returns
    the policy's ``predict(obs) -> action``. Returns the metrics and the first episode's series."""
    import gymnasium as gym

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    kwargs = dict(env_kwargs)
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = int(max_episode_steps)
    env = gym.make(env_id, **kwargs)
    is_reach = "is_success" in (env.reset(seed=seed)[1])
    predict = make_predict(env)
    pos, ori, margin, effort, final, returns, success, terminated = [], [], [], [], [], [], [], []
    series = None
    try:
        for ep in range(episodes):
            obs, info = env.reset(seed=seed + ep)
            done, ret = False, 0.0
            ep_pos, ep_t = [], []
            while not done:
                obs, reward, term, trunc, info = env.step(predict(obs))
                ret += float(reward)
                done = term or trunc
                ep_pos.append(info["position_error_m"])
                ep_t.append(info["time_s"])
                ori.append(info["orientation_error_rad"])
                margin.append(info["joint_limit_margin"])
                effort.append(info["effort"])
            pos.extend(ep_pos)
            final.append(ep_pos[-1])
            returns.append(ret)
            terminated.append(bool(term))
            if is_reach:
                success.append(bool(info["is_success"]) and not term)
            else:
                success.append(not term and max(ep_pos) < TRACK_SUCCESS_M)
            if ep == 0:
                series = {"time_s": ep_t, "position_error_m": ep_pos}
    finally:
        env.close()
    pos_m = np.asarray(pos)
    return {
        "success_rate": float(np.mean(success)),
        "pos_err_mean_m": float(pos_m.mean()),
        "pos_err_rms_m": float(np.sqrt(np.mean(pos_m**2))),
        "pos_err_max_m": float(pos_m.max()),
        "pos_err_final_m": float(np.mean(final)),
        "ori_err_mean_rad": float(np.mean(ori)),
        "min_joint_margin": float(np.min(margin)),
        "torque_rms": float(np.sqrt(np.mean(effort))),
        "return_mean": float(np.mean(returns)),
        "episodes": int(episodes),
        "terminated": int(np.sum(terminated)),
        "series": series,
    }


def episode_records(
    env_id: str, env_kwargs: dict, make_predict, episodes: int, seed: int, max_episode_steps: int | None = None
) -> list[dict]:
    """One record per episode (reset seeds seed, seed + 1, ...), each its own :func:`evaluate`:
    the per-episode scores a sweep cell's evaluation and the expert's share."""
    records = []
    for i in range(int(episodes)):
        m = evaluate(env_id, env_kwargs, make_predict, 1, int(seed) + i, max_episode_steps)
        records.append(
            {
                "seed": int(seed) + i,
                "success": bool(m["success_rate"]),
                "return": m["return_mean"],
                "pos_err_rms_m": m["pos_err_rms_m"],
                "pos_err_final_m": m["pos_err_final_m"],
                "pos_err_max_m": m["pos_err_max_m"],
                "terminated": bool(m["terminated"]),
            }
        )
    return records


def expert_predict(env):
    from cobot7_env.envs.expert import Expert

    expert = Expert(env)
    return lambda obs: expert.predict(obs)[0]


def run_bench(
    runs_dir: str | Path = "runs",
    out: str | Path = "results/bench_agents",
    episodes: int = 20,
    seed: int = 1000,
    plants: tuple = ("nominal", "mismatch"),
    expert_envs: list | None = None,
    max_episode_steps: int | None = None,
    log=print,
    engines: tuple = engmod.DEFAULT_ENGINES,
) -> list[dict]:
    """Evaluate the expert and every run per plant and engine; write the tables, JSON, plots; the rows."""
    import torch

    torch.set_num_threads(1)
    bad = [p for p in plants if p not in PLANTS]
    if bad:
        raise Cobot7ValueError(f"--plants: expected some of {', '.join(PLANTS)}, got {', '.join(map(repr, bad))}")
    if not (isinstance(episodes, int) and episodes > 0):
        raise Cobot7ValueError(f"--episodes: expected a number of episodes > 0, got {episodes!r}")
    if not (isinstance(seed, int) and seed >= 0):
        raise Cobot7ValueError(f"--seed: expected a reset seed >= 0, got {seed!r}")
    engines = engmod.check_engines(engines)
    found, skipped = scan_runs(runs_dir)
    groups = _groups(found, expert_envs)
    if not found and not expert_envs:
        what = (
            (
                f"no run could be benched ({len(skipped)} skipped: "
                + "; ".join(f"{s['path']}: {s['reason']}" for s in skipped)
                + ")"
            )
            if skipped
            else "no run directory in it (none holds a config.yaml)"
        )
        raise Cobot7ValueError(f"--runs {runs_dir}: {what}; nothing written to {out}")
    out = locking.check_writable("--out", out)
    for s in skipped:
        log(f"skipped {s['path']}: {s['reason']}")
    rows, show = [], engmod.shows_engines(engines, found)
    t0 = time.time()
    for (env_id, iface_json), group in sorted(groups.items()):
        iface = json.loads(iface_json)
        for plant in plants:
            entries = [("expert", expert_predict, None)] + [(r["name"], None, r) for r in group]
            for (name, make_predict, run), engine in ((e, g) for e in entries for g in engines):
                predict = make_predict if run is None else functools.partial(load_agent, run)
                kwargs = {**iface, **PLANTS[plant], "plant": engine}
                metrics = evaluate(env_id, kwargs, predict, episodes, seed, max_episode_steps)
                meta = run["meta"] if run else {}
                where = {"engine": engine, "train_engine": engmod.train_engine(run)} if show else {}
                row = {
                    "policy": name,
                    "env": env_id,
                    "control": iface.get("control", "torque"),
                    "plant": plant,
                    **where,
                    **metrics,
                    "train_steps": int(meta.get("steps", 0)) if run else 0,
                    "train_wall_s": round(float(meta.get("wall_time_s", 0.0)), 1) if run else 0.0,
                    "interface": iface,
                    "run": str(run["dir"]) if run else None,
                }
                rows.append(row)
                log(
                    f"{env_id} {iface} {plant:8s} {f'{engine:8s} ' if show else ''}{name:40s} success "
                    f"{metrics['success_rate']:.2f} pos rms {metrics['pos_err_rms_m']:.2e} m, max "
                    f"{metrics['pos_err_max_m']:.2e} m"
                )
    bench_report.write_outputs(
        rows,
        found,
        out,
        episodes,
        seed,
        skipped,
        engines if show else None,
        plants=PLANTS,
        track_success_m=TRACK_SUCCESS_M,
    )
    runs.write_json(
        out / "bench_meta.json",
        {
            "command": " ".join(sys.argv),
            "runs_dir": str(runs_dir),
            "episodes": episodes,
            "seed": seed,
            "plants": {p: PLANTS[p] for p in plants},
            **engmod.described(engines if show else None),
            "wall_time_s": time.time() - t0,
            "date": runs.now(),
            "machine": runs.machine(),
            **runs.provenance(),
        },
    )
    log(f"wrote {out}/bench.md, bench.csv, bench.json and plots ({time.time() - t0:.0f} s)")
    return rows


def _groups(found: list[dict], expert_envs: list | None) -> dict:
    """(env ID, interface kwargs as JSON) -> the runs benched there; ``expert_envs`` (``ID[:CONTROL]``)
    adds groups of the expert alone."""
    groups: dict = {}
    for run in found:
        key = (run["cfg"]["env_id"], json.dumps(interface_kwargs(run["cfg"].get("env_kwargs", {})), sort_keys=True))
        groups.setdefault(key, []).append(run)
    for spec in expert_envs or []:
        env_id, _, control = spec.partition(":")
        check_env(env_id)
        groups.setdefault((env_id, json.dumps({"control": control or "torque"}, sort_keys=True)), [])
    return groups
