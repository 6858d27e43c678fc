"""The statistics of a sweep (issue 17 item 3): per row, the IQM across training seeds with its 95 %
stratified bootstrap interval, the probability of improvement over the expert, sample-efficiency
curves and performance profiles (estimators: :mod:`cobot7_agents.stats`).

What it reads
-------------
``SWEEP/**/result.json``, one per cell (at any depth; found by name), UTF-8 JSON::

    {"config": {"algo": "sac", "env": "cobot7/Reach-v0", "control": "task", "mismatch": false,
                "seed": 0, ...any other resolved option...},
     "final": {"episodes": [EPISODE, ...]},
     "checkpoints": [{"steps": 5000, "episodes": [EPISODE, ...]}, ...]}

    EPISODE = {"seed": 1000, "success": true, "pos_err_rms_m": 0.0012, "pos_err_final_m": 0.0008}

``config`` may also be the run's resolved config (its config.yaml, ``cobot7_agents.rundir.new_config``):
where ``env`` is missing, ``env_id`` is read as ``env``, and ``env_kwargs["control"]`` as ``control``.
The episode fields are ``cobot7 bench``'s column names; ``seed`` is the episode's reset seed; other
keys are ignored (also elsewhere in the file); ``checkpoints`` may be absent or ``[]`` (no curve).
A cell whose result.json does not parse, lacks a row key, has no ``final.episodes``, or has an
episode without these four fields (numbers finite, ``success`` a bool or 0/1) is skipped and listed.

``SWEEP/expert.json`` (or the path given), the expert on the same reset seeds::

    {"experts": [{"config": {"env": "cobot7/Reach-v0", "control": "task", "mismatch": false},
                  "episodes": [EPISODE, ...]}, ...]}

An expert applies to a row when each item of its ``config`` equals the row's (so it may name
``env_kwargs`` too); two applying to a row is an error, none leaves the row without a probability
of improvement (null). No expert file at the default path: no expert. A given path that is missing,
or a malformed expert, is an error.

Rows: the cells with equal :data:`ROW_KEYS` values (env, control, mismatch, algo). They must agree
on every other config key except :data:`IGNORE_KEYS` (``seed``, ``command``), else it is an error
naming the key (add it to ``row_keys`` to split rows by it); each seed appears once, and every cell
of a row has the same final-episode reset seeds, all of which the row's expert has.

Scores: a cell's score on a metric (:data:`METRICS`) is the mean over its final episodes (success
as 0/1); a row's value is the IQM of its cells' scores with a ``1 - alpha`` interval resampling the
cells. The probability of improvement over the expert takes each reset seed as a task: on episode
seed e, the fraction of the row's runs that beat the expert (ties 1/2; lower error is better),
averaged over episode seeds; its interval resamples the runs. Curves: at each multiple of the
cells' ``checkpoint_freq``, the IQM and interval over the cells that have a checkpoint there (a
checkpoint is taken at the first episode boundary after the multiple, so a seed whose episodes
ended early takes it a few steps later than the others: :func:`checkpoint_step` files it under
its multiple). Profiles: the fraction of cells whose score beats
tau (success above, errors below), on taus shared by the rows of a plot.

What it returns
---------------
:func:`compute` returns the rows of ``stats.json``, each
``ROW = {"key": {row key: value}, "config", "seeds", "cells" (paths relative to the sweep),
"episode_seeds", "expert" (its config or null), "metrics": {name: {"per_seed", "iqm", "ci": [lo, hi],
"expert" (its mean or null), "poi" (or null), "poi_ci" (or null)}}, "curve": {"steps", "runs",
name: {"iqm", "low", "high"}}, "to_success" (steps and wall seconds to 95 % success:
:mod:`cobot7_agents.sweep_speed`, or null), "profile": {name: {"taus", "fraction", "low", "high"}}}``;
:func:`row_groups` sorts rows into the groups of a plot. :mod:`cobot7_agents.sweep_report` writes
them (``stats.json``, ``stats.md``, the plots). Everything is a function of the result files and
the arguments only.
"""

from __future__ import annotations

import json
import math
import os
import re
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from cobot7_env.errors import Cobot7ValueError, missing_path

from . import runs, stats
from .engines import DEFAULT_ENGINE
from .sweep_speed import time_to_success

RESULT, EXPERT = "result.json", "expert.json"
ROW_KEYS = ("env", "control", "mismatch", "algo")
#: Keys that split rows too where the cells differ in them (a grid's ``randomize`` or ``engines``
#: axis, or a residual cell's ``env_kwargs["residual_fraction"]``, read into the config as that key,
#: and ``env_kwargs["randomize"]["nominal_probability"]`` likewise: None where a cell has none).
OPTIONAL_ROW_KEYS = ("randomize", "engines", "residual_fraction", "nominal_probability")
#: metric name -> (episode field, higher is better, label).
METRICS = {
    "success_rate": ("success", True, "success rate"),
    "pos_err_rms_m": ("pos_err_rms_m", False, "RMS position error (m)"),
    "pos_err_final_m": ("pos_err_final_m", False, "final position error (m)"),
}
IGNORE_KEYS = ("seed", "command")
N_TAUS = 101


def _episodes(eps, where: str) -> dict[int, dict]:
    """reset seed -> {field: value} of a list of EPISODEs; a Cobot7ValueError names what is wrong."""
    if not isinstance(eps, list) or not eps:
        raise Cobot7ValueError(f"{where}: no episodes")
    out = {}
    for i, ep in enumerate(eps):
        try:
            seed = ep["seed"]
            vals = {f: float(ep[f]) for f, _, _ in METRICS.values()}
        except (KeyError, TypeError, ValueError) as exc:
            raise Cobot7ValueError(f"{where}: episode {i} lacks or has a bad {exc}") from None
        if not isinstance(seed, int) or isinstance(seed, bool) or seed in out:
            raise Cobot7ValueError(f"{where}: episode {i}: seed {seed!r} is not an int or repeats")
        if not all(map(math.isfinite, vals.values())) or vals["success"] not in (0.0, 1.0):
            raise Cobot7ValueError(f"{where}: episode {i} (seed {seed}): {vals} is not finite or success not 0/1")
        out[seed] = vals
    return out


def load_cells(sweep_dir: str | Path) -> tuple[list[dict], list[dict]]:
    """(cells, skipped) under ``sweep_dir``: a cell is ``{"path", "config", "final": {seed: values},
    "checkpoints": {step: {seed: values}}, "engines": [{"engine", "plant", "final"}]}`` (``engines``:
    the final model on each engine and plant of a grid's ``eval.engines``, else ``[]``); skipped are
    ``{"path", "reason"}``. Sorted by path."""
    root = Path(sweep_dir)
    if not root.is_dir():
        raise missing_path("--sweep", root, "no such directory (where cobot7 sweep put its cells)")
    cells, skipped = [], []
    for path in sorted(root.rglob(RESULT)):
        rel = path.parent.relative_to(root).as_posix()
        try:
            res = json.loads(path.read_text(encoding="utf-8"))
            if not isinstance(res, dict) or not isinstance(res.get("config"), dict):
                raise Cobot7ValueError("no config")
            cfg = _normalized(res["config"], root)
            if missing := [k for k in (*ROW_KEYS, "seed") if k not in cfg]:
                raise Cobot7ValueError(f"config lacks {', '.join(missing)}")
            final = _episodes((res.get("final") or {}).get("episodes"), "final")
            on_engines = [
                {"engine": str(r["engine"]), "plant": str(r["plant"]), "final": _episodes(r.get("episodes"), where)}
                for r, where in ((r, f"engines[{i}]") for i, r in enumerate(res.get("engines") or []))
            ]
            cks = {}
            for ck in sorted(res.get("checkpoints") or [], key=lambda ck: int(ck["steps"])):
                at = checkpoint_step(int(ck["steps"]), cfg.get("checkpoint_freq"))
                if at and at not in cks:  # the earliest of a window: the periodic one, not a Ctrl-C's
                    cks[at] = _episodes(ck.get("episodes"), f"checkpoint at {ck['steps']} steps")
        except (OSError, ValueError, KeyError, TypeError) as exc:
            skipped.append(
                {
                    "path": rel,
                    "reason": f"{type(exc).__name__}: {exc}" if not isinstance(exc, Cobot7ValueError) else str(exc),
                }
            )
            continue
        cells.append(
            {
                "path": rel,
                "config": cfg,
                "final": final,
                "checkpoints": cks,
                "engines": on_engines,
                "seconds_per_step": _seconds_per_step(res),
            }
        )
    return cells, skipped


def _seconds_per_step(res: dict) -> float | None:
    """A cell's training seconds per step (``time.train_s`` over ``train.steps``), or None."""
    try:
        secs, steps = float(res["time"]["train_s"]), int(res["train"]["steps"])
    except (KeyError, TypeError, ValueError):
        return None
    return secs / steps if steps > 0 and math.isfinite(secs) and secs >= 0 else None


def checkpoint_step(steps: int, freq) -> int:
    """The multiple of ``freq`` that a checkpoint at ``steps`` was taken for (its curve's x): the
    periodic checkpoint is the first episode boundary at or after ``k * freq`` and before the next
    multiple; 0 (no point) for one a Ctrl-C took before the first multiple."""
    return steps if not freq else steps // int(freq) * int(freq)


def _normalized(config: dict, sweep_dir: Path) -> dict:
    """A cell's config with ``env`` and ``control`` where a resolved run config has them elsewhere,
    and ``config_file`` relative to the sweep (as written since 0.2; absolute before)."""
    cfg = dict(config)
    if isinstance(cfg.get("config_file"), str) and os.path.isabs(cfg["config_file"]):
        cfg["config_file"] = runs.relative_path(cfg["config_file"], sweep_dir)
    if "env" not in cfg and "env_id" in cfg:
        cfg["env"] = cfg.pop("env_id")
    if "control" not in cfg and isinstance(cfg.get("env_kwargs"), dict) and "control" in cfg["env_kwargs"]:
        cfg["control"] = cfg["env_kwargs"]["control"]
    # the options added since (issue 25), as a cell without them trained: a fixed plant, one engine
    cfg.setdefault("randomize", False)
    kwargs = cfg.get("env_kwargs")
    if "residual_fraction" not in cfg:  # the residual mode's scale, one or per joint (None: another mode)
        from cobot7_env.envs.arm import ArmConfig  # the env's default where the cell gave none

        residual = cfg.get("control") == "residual" and isinstance(kwargs, dict)
        frac = cast(dict, kwargs).get("residual_fraction", ArmConfig.residual_fraction) if residual else None
        cfg["residual_fraction"] = frac
    if "engines" not in cfg:
        cfg["engines"] = [kwargs.get("plant", DEFAULT_ENGINE) if isinstance(kwargs, dict) else DEFAULT_ENGINE]
    if "nominal_probability" not in cfg:  # the share of nominal-plant episodes (None: no such key)
        randomize = kwargs.get("randomize") if isinstance(kwargs, dict) else None
        cfg["nominal_probability"] = randomize.get("nominal_probability") if isinstance(randomize, dict) else None
    return cfg


def row_keys_of(cells: list[dict], base: tuple = ROW_KEYS) -> tuple:
    """``base`` and each of :data:`OPTIONAL_ROW_KEYS` in which the cells differ (an axis of the grid;
    ``residual_fraction``: among the residual cells, the others' None being ``control``'s)."""
    seen = {k: {json.dumps(c["config"].get(k)) for c in cells} for k in OPTIONAL_ROW_KEYS}
    seen["residual_fraction"].discard("null")
    varying = [k for k in OPTIONAL_ROW_KEYS if len(seen[k]) > 1]
    return tuple(base[:-1]) + tuple(varying) + tuple(base[-1:])  # the algorithm last, as ROW_KEYS


def load_experts(path: str | Path | None, sweep_dir: str | Path) -> list[dict]:
    """The experts of ``path`` (default ``sweep_dir/expert.json``, none if that is missing)."""
    if path is None:
        path = Path(sweep_dir) / EXPERT
        if not path.exists():
            return []
    elif not Path(path).is_file():
        raise missing_path("--expert", path, "no such file (the expert's evaluation, expert.json)")
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not isinstance(data.get("experts"), list):
        raise Cobot7ValueError(f'{path}: expected {{"experts": [{{"config": ..., "episodes": ...}}]}}')
    out = []
    for i, e in enumerate(data["experts"]):
        if not isinstance(e, dict) or not isinstance(e.get("config"), dict):
            raise Cobot7ValueError(f"{path}: experts[{i}] has no config")
        out.append({"config": e["config"], "episodes": _episodes(e.get("episodes"), f"{path}: experts[{i}]")})
    return out


def _rows(cells: list[dict], row_keys: tuple, ignore_keys: tuple) -> list[list[dict]]:
    groups: dict[str, list[dict]] = {}
    for c in cells:
        groups.setdefault(json.dumps([c["config"][k] for k in row_keys], sort_keys=True), []).append(c)
    rows = []
    for key in sorted(groups):
        row = sorted(groups[key], key=lambda c: c["config"]["seed"])
        label = ", ".join(f"{k}={c}" for k, c in zip(row_keys, json.loads(key)))
        free = set(row_keys) | set(ignore_keys)
        keys = {k for c in row for k in c["config"]} - free
        for k in sorted(keys):
            values = {json.dumps(c["config"].get(k), sort_keys=True) for c in row}
            if len(values) > 1:
                raise Cobot7ValueError(
                    f"row {label}: cells differ in config key {k!r} ({', '.join(sorted(values))}): "
                    f"pass it in row_keys to split the row, or in ignore_keys"
                )
        seeds = [c["config"]["seed"] for c in row]
        if len(set(map(str, seeds))) < len(seeds):
            raise Cobot7ValueError(f"row {label}: a seed appears twice ({seeds})")
        if len({tuple(sorted(c["final"])) for c in row}) > 1:
            raise Cobot7ValueError(f"row {label}: the cells' final evaluations use different reset seeds")
        rows.append(row)
    return rows


def _rng(seed: int, *label) -> np.random.RandomState:
    """The stream of one estimate: the user's seed and the estimate's name, not the row order."""
    return np.random.RandomState([seed, zlib.crc32(json.dumps(label, sort_keys=True).encode())])


def _taus(values: list[float], higher: bool) -> np.ndarray:
    if higher:
        return np.linspace(0.0, 1.0, N_TAUS)
    lo, hi = min(values), max(values)
    if lo > 0:
        return np.geomspace(lo / 1.5, hi * 1.5, N_TAUS)
    return np.linspace(0.0, (hi or 1.0) * 1.05, N_TAUS)


@dataclass(frozen=True)
class StatsOptions:
    """How :func:`compute` estimates: bootstrap resamples of the intervals and of the curves'
    bands, the seed of every resample, the level ``1 - alpha``, and the row keys."""

    reps: int = stats.DEFAULT_REPS
    band_reps: int = stats.PROFILE_REPS
    seed: int = 0
    alpha: float = 0.05
    row_keys: tuple | None = None  # None: ROW_KEYS and the optional keys the cells differ in
    ignore_keys: tuple = IGNORE_KEYS


def compute(cells: list[dict], experts: list[dict], options: StatsOptions = StatsOptions()) -> list[dict]:
    """The ROWs of stats.json (without plots) of :func:`load_cells`' cells."""
    reps, band_reps, seed, alpha = options.reps, options.band_reps, options.seed, options.alpha
    row_keys = tuple(options.row_keys) if options.row_keys is not None else row_keys_of(cells)
    ignore_keys = tuple(options.ignore_keys)
    out = []
    for row in _rows(cells, row_keys, ignore_keys):
        cfg = {k: v for k, v in row[0]["config"].items() if k not in ignore_keys}
        key = {k: cfg[k] for k in row_keys}
        ep_seeds = sorted(row[0]["final"])
        matching = [e for e in experts if all(k in cfg and cfg[k] == v for k, v in e["config"].items())]
        if len(matching) > 1:
            raise Cobot7ValueError(f"row {key}: {len(matching)} experts apply ({[e['config'] for e in matching]})")
        expert = matching[0] if matching else None
        if expert and (lack := [s for s in ep_seeds if s not in expert["episodes"]]):
            raise Cobot7ValueError(f"row {key}: the expert has no episode with reset seed {lack[:5]}")
        metrics = {}
        for name, (field, higher, _) in METRICS.items():
            per_ep = np.array([[c["final"][s][field] for s in ep_seeds] for c in row])
            per_seed = per_ep.mean(axis=1)
            est = stats.stratified_bootstrap_ci(per_seed, stats.iqm, reps, _rng(seed, key, name, "iqm"), alpha)
            m = {
                "per_seed": per_seed.tolist(),
                "iqm": est.point,
                "ci": [est.low, est.high],
                "expert": None,
                "poi": None,
                "poi_ci": None,
            }
            if expert:
                y = np.array([[expert["episodes"][s][field] for s in ep_seeds]])
                poi = stats.probability_of_improvement(per_ep, y, reps, _rng(seed, key, name, "poi"), alpha, higher)
                m.update(expert=float(y.mean()), poi=poi.point, poi_ci=[poi.low, poi.high])
            metrics[name] = m
        steps = sorted({s for c in row for s in c["checkpoints"]})
        curve: dict[str, Any] = {"steps": steps, "runs": [sum(s in c["checkpoints"] for c in row) for s in steps]}
        for name, (field, _, _) in METRICS.items():
            pts = [
                stats.stratified_bootstrap_ci(
                    [np.mean([e[field] for e in c["checkpoints"][s].values()]) for c in row if s in c["checkpoints"]],
                    stats.iqm,
                    band_reps,
                    _rng(seed, key, name, "curve", s),
                    alpha,
                )
                for s in steps
            ]
            curve[name] = {"iqm": [p.point for p in pts], "low": [p.low for p in pts], "high": [p.high for p in pts]}
        out.append(
            {
                "key": key,
                "config": cfg,
                "seeds": [c["config"]["seed"] for c in row],
                "cells": [c["path"] for c in row],
                "episode_seeds": ep_seeds,
                "expert": expert["config"] if expert else None,
                "metrics": metrics,
                "curve": curve,
                "to_success": time_to_success(curve, row),
            }
        )
    for group in row_groups(out, row_keys).values():
        for name, (_, higher, _) in METRICS.items():
            values = [v for r in group for v in r["metrics"][name]["per_seed"]]
            values += [r["metrics"][name]["expert"] for r in group if r["metrics"][name]["expert"] is not None]
            taus = _taus(values, higher)
            for r in group:
                p = stats.performance_profile(
                    r["metrics"][name]["per_seed"],
                    taus,
                    band_reps,
                    _rng(seed, r["key"], name, "profile"),
                    alpha,
                    higher,
                )
                r.setdefault("profile", {})[name] = {
                    "taus": taus.tolist(),
                    "fraction": np.asarray(p.point).tolist(),
                    "low": np.asarray(p.low).tolist(),
                    "high": np.asarray(p.high).tolist(),
                }
    return out


def row_groups(rows: list[dict], row_keys: tuple) -> dict[str, list[dict]]:
    """Rows by their key less the algorithm (one plot each), keyed by the plot's name suffix."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        groups.setdefault(json.dumps([r["key"][k] for k in row_keys if k != "algo"], sort_keys=True), []).append(r)
    named: dict[str, list[dict]] = {}
    seen: dict[str, int] = {}
    for g, members in groups.items():
        keyed = zip([k for k in row_keys if k != "algo"], json.loads(g))  # no residual part for another mode
        parts = [slug(k, v) for k, v in keyed if not (k in ("residual_fraction", "nominal_probability") and v is None)]
        stem = "_".join(parts) or "all"
        seen[stem] = seen.get(stem, 0) + 1
        named[stem + (f"_{seen[stem]}" if seen[stem] > 1 else "")] = members
    return named


def residual_text(value) -> str:
    """A residual fraction as the tables show it: ``-`` (not a residual cell), ``0.25``, or per joint
    ``0.25, 0 on joint 7`` (the most common value, then the joints that differ)."""
    if value is None:
        return "-"
    if not isinstance(value, list):
        return f"{value:g}"
    common = max(set(value), key=value.count)
    other = [f"{x:g} on joint {j + 1}" for j, x in enumerate(value) if x != common]
    return ", ".join([f"{common:g}"] + other)


def slug(key: str, value) -> str:
    """A row key's value as a plot-name part (and as stats.md shows env and plant)."""
    if key == "residual_fraction":
        value = residual_text(value)
    if key == "nominal_probability":
        value = f"nominal-episodes-{value:g}"
    if key == "mismatch":
        return "mismatch" if value else "nominal"
    if key == "env" and isinstance(value, str):
        value = value.split("/")[-1]
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    return re.sub(r"[^A-Za-z0-9.-]+", "-", text).strip("-") or "x"
