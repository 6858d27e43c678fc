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

Outputs in ``out``: ``bench.md`` (the table), ``bench_short.md`` (its main columns, for the
README), ``bench.csv``, ``bench.json`` (rows and the error
series of the first episode), ``error_vs_time_<env>_<control>_<plant>.png`` and
``learning_curves.png`` (engines other than PyBullet add columns: :mod:`cobot7_agents.engines`).
Everything but ``bench_meta.json`` (date, machine, command) is a function
of the runs and the seed only.

Columns: success rate (Reach: ``info["is_success"]`` at the episode's end; Track: no termination
and a position error below ``TRACK_SUCCESS_M`` at every step); position error mean, RMS and max over
all steps, and at the final step (m); orientation error mean (rad, geodesic); the smallest joint-limit
margin seen (fraction of the range); torque RMS (sqrt of the mean over steps of
``info["effort"]`` = mean over ticks and joints of (tau/tau_max)^2, so a fraction of tau_max);
return (mean over episodes); episodes; terminated episodes; training steps and wall time (s).
"""

from __future__ import annotations

import csv
import functools
import io
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np

from cobot7_env.errors import Cobot7ValueError

from . import curves, locking, runs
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
)
COLUMNS = (
    "policy",
    "env",
    "control",
    "plant",
    "success_rate",
    "pos_err_mean_m",
    "pos_err_rms_m",
    "pos_err_max_m",
    "pos_err_final_m",
    "ori_err_mean_rad",
    "min_joint_margin",
    "torque_rms",
    "return_mean",
    "episodes",
    "terminated",
    "train_steps",
    "train_wall_s",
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
    except (Cobot7ValueError, yaml.YAMLError, OSError) as exc:
        return f"bad config.yaml: {' '.join(str(exc).split())}", None
    meta = runs.read_meta(run_dir) if (run_dir / runs.META).exists() else {}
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
        if (run_dir / runs.VECNORMALIZE).exists():
            from .vecenv import make_env

            env = make_env(cfg["env_id"], interface_kwargs(cfg.get("env_kwargs", {})))
        load_agent(run, env)
    except Exception as exc:  # noqa: BLE001  (a truncated or foreign file: any error of the unpickling is possible)
        return f"cannot load its model: {type(exc).__name__}: {' '.join(str(exc).split())[:200]}", None
    finally:
        if env is not None:
            env.close()
    return None, run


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
    stats = run["dir"] / runs.VECNORMALIZE
    vecnorm = None
    if stats.exists():
        if env is None:
            from .vecenv import make_env

            env = make_env(run["cfg"]["env_id"], interface_kwargs(run["cfg"].get("env_kwargs", {})))
        vecnorm = load_vecnormalize(stats, env)

    def predict(obs):
        if vecnorm is not None:
            obs = vecnorm.normalize_obs(obs)
        action, _ = model.predict(obs, deterministic=True)
        return action

    return predict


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
    write_outputs(rows, found, out, episodes, seed, skipped, engines if show else None)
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


def _fmt(key: str, value) -> str:
    if isinstance(value, float):
        if key in ("success_rate",):
            return f"{value:.2f}"
        if key.endswith(("_m", "_rad")):
            return f"{value:.2e}"
        if key in ("min_joint_margin", "torque_rms"):
            return f"{value:.3f}"
        if key == "train_wall_s":
            return f"{value:.0f}"
        return f"{value:.1f}"
    return str(value)


HEADERS = dict(
    zip(
        COLUMNS,
        (
            "policy",
            "env",
            "control",
            "plant",
            "success",
            "pos err mean (m)",
            "pos err RMS (m)",
            "pos err max (m)",
            "final pos err (m)",
            "ori err mean (rad)",
            "min joint margin",
            "torque RMS (/tau_max)",
            "return",
            "episodes",
            "terminated",
            "train steps",
            "train wall (s)",
        ),
    ),
    **engmod.HEADERS,
)
#: The columns of ``bench_short.md``, the README's table.
SHORT_COLUMNS = (
    "policy",
    "env",
    "control",
    "plant",
    "success_rate",
    "pos_err_rms_m",
    "pos_err_final_m",
    "ori_err_mean_rad",
    "torque_rms",
    "train_steps",
    "train_wall_s",
)


def markdown_table(rows: list[dict], columns: tuple = COLUMNS) -> str:
    lines = ["| " + " | ".join(HEADERS[k] for k in columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        cells = [_fmt(k, r[k]).replace("cobot7/", "") if k == "env" else _fmt(k, r[k]) for k in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_outputs(
    rows: list[dict],
    found: list[dict],
    out: Path,
    episodes: int,
    seed: int,
    skipped: Sequence[dict] = (),
    engines: tuple | None = None,
) -> None:
    """The files of :func:`run_bench`; ``engines`` (None: today's files) adds the engine columns."""
    columns = engmod.with_columns(COLUMNS, engines is not None)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: r[k] for k in columns})
    runs.write_text(out / "bench.csv", buf.getvalue())
    runs.write_json(
        out / "bench.json",
        {
            "episodes": episodes,
            "seed": seed,
            "track_success_m": TRACK_SUCCESS_M,
            "plants": PLANTS,
            **engmod.described(engines),
            "rows": rows,
            "skipped": list(skipped),
        },
    )
    note = (
        f"{episodes} episodes per row, reset seeds {seed}..{seed + episodes - 1}; plants: "
        + "; ".join(f"{k} = {v or 'as modelled'}" for k, v in PLANTS.items())
        + ". "
        + (engmod.note(engines) if engines is not None else "")
        + f"Track success: no termination and position error < {TRACK_SUCCESS_M} m throughout.\n\n"
    )
    tail = ("\nSkipped runs:\n\n" + "".join(f"- `{s['path']}`: {s['reason']}\n" for s in skipped)) if skipped else ""
    runs.write_text(out / "bench.md", note + markdown_table(rows, columns) + tail)
    runs.write_text(
        out / "bench_short.md",
        note + markdown_table(rows, engmod.with_columns(SHORT_COLUMNS, engines is not None)) + tail,
    )
    plot_errors(rows, out)
    plot_learning_curves(found, out / "learning_curves.png")


def plot_errors(rows: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []

    def key(r):  # the engine is "" in today's rows (PyBullet alone)
        return r["env"], r["control"], json.dumps(r["interface"], sort_keys=True), r["plant"], r.get("engine", "")

    names: dict[str, int] = {}
    for env, control, iface, plant, engine in sorted({key(r) for r in rows}):
        group = [r for r in rows if key(r) == (env, control, iface, plant, engine)]
        stem = f"error_vs_time_{env.split('/')[-1]}_{control}_{plant}" + (f"_{engine}" if engine else "")
        names[stem] = names.get(stem, 0) + 1
        if names[stem] > 1:
            stem += f"_{names[stem]}"
        fig, ax = plt.subplots(figsize=(7, 3.6))
        for i, r in enumerate(group):
            s = r["series"]
            ax.semilogy(
                s["time_s"],
                np.maximum(s["position_error_m"], 1e-9),
                label=r["policy"],
                color="k" if r["policy"] == "expert" else f"C{i}",
                lw=1.4 if r["policy"] == "expert" else 1.0,
            )
        ax.set_xlabel("time (s)")
        ax.set_ylabel("position error (m)")
        on = f" on {engine}" if engine else ""
        ax.set_title(f"{env} ({control}), {plant} plant{on}, first episode", fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"{stem}.png"
        with runs.atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110, format="png")
        plt.close(fig)
        paths.append(path)
    return paths


def plot_learning_curves(found: list[dict], path: Path) -> Path | None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    loaded = [(r["name"], curves.load_curve(r["dir"])) for r in found]
    loaded = [(n, c) for n, c in loaded if len(c[0])]
    if not loaded:
        return None
    fig, axes = plt.subplots(len(loaded), 1, figsize=(7, 2.4 * len(loaded) + 0.4), squeeze=False)
    for ax, (name, (steps, returns, success)) in zip(axes[:, 0], loaded):
        ax.plot(steps, curves.smooth(returns, 20), color="C0")
        ax.set_ylabel("return", color="C0")
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
        if success is not None:
            ax2 = ax.twinx()
            ax2.plot(steps, curves.smooth(success, 20), color="C2")
            ax2.set_ylabel("success", color="C2")
            ax2.set_ylim(-0.05, 1.05)
    axes[-1, 0].set_xlabel("environment steps")
    fig.tight_layout()
    with runs.atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
