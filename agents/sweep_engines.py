"""Sim-to-sim in a sweep's statistics (issue 25 item 2): every cell's final model on every engine.

A grid's ``eval: {engines: [...], plants: [...]}`` makes each cell evaluate its final model on each
engine and plant (:func:`cobot7_agents.cell.evaluate_engines`, ``result.json``'s ``engines``). Here
each such evaluation becomes a row's cell of its own, its config the cell's plus ``eval_engine`` and
``eval_plant`` (:func:`expand`), so :func:`cobot7_agents.sweep_stats.compute` gives per row, engine
and plant the IQM over training seeds with its 95 % interval and the probability of improvement
over the expert, the expert being evaluated on the same engine, plant and reset seeds
(:func:`expert_groups`: one per env, control mode, engine and plant).

What it writes (:func:`write_engine_stats`, in the sweep's ``out``): ``expert_engines.json`` (the
experts, :mod:`cobot7_agents.sweep_stats`' expert format), ``stats_engines.json`` (the rows, as
``stats.json``'s) and ``stats_engines.md`` (one table: per row of the sweep, one line per engine and
plant). Everything is a function of the result files and the expert's deterministic episodes.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from cobot7_env.atomic import write_text

from .sweep_report import METRICS, SHORT, _fmt, key_text
from .sweep_stats import ROW_KEYS, StatsOptions, compute, row_keys_of

ENGINE_KEYS = ("eval_plant", "eval_engine")
EXPERT_KEYS = ("env", "control") + ENGINE_KEYS
EXPERT_ENGINES, STATS_ENGINES_JSON, STATS_ENGINES_MD = "expert_engines.json", "stats_engines.json", "stats_engines.md"


def expand(cells: list[dict]) -> list[dict]:
    """One cell per (cell, engine, plant) of the cells' ``engines`` evaluations (no checkpoints)."""
    out = []
    for c in cells:
        for r in c.get("engines") or []:
            out.append(
                {
                    "path": f"{c['path']}#{r['engine']}/{r['plant']}",
                    "cell": c["path"],
                    "config": {**c["config"], "eval_engine": r["engine"], "eval_plant": r["plant"]},
                    "final": r["final"],
                    "checkpoints": {},
                }
            )
    return out


def expert_groups(sweep_dir: Path, expanded: list[dict], settings) -> list[tuple[dict, dict, list[str]]]:
    """``(expert config, evaluation settings, cell paths)`` per distinct env, control, engine and
    plant; ``settings(sweep_dir, cell)`` reads a cell's own (``sweep_bench._settings``), whose env
    kwargs then take the engine and plant (:func:`cobot7_agents.cell.engine_env_kwargs`)."""
    from .cell import engine_env_kwargs

    groups: dict[str, tuple[dict, dict, list[str]]] = {}
    for c in expanded:
        cfg = {k: c["config"][k] for k in EXPERT_KEYS}
        key = json.dumps(cfg, sort_keys=True)
        if key in groups:
            groups[key][2].append(c["path"])
            continue
        own = settings(sweep_dir, {"path": c["cell"], "final": c["final"]})
        kwargs = engine_env_kwargs({"env_kwargs": own["env_kwargs"]}, cfg["eval_engine"], cfg["eval_plant"])
        groups[key] = (cfg, {**own, "env_kwargs": kwargs}, [c["path"]])
    return [groups[k] for k in sorted(groups)]


def markdown(doc: dict) -> str:
    """stats_engines.md: per row (its keys but the engine and plant evaluated), a line per engine and plant."""
    keys = [k for k in doc["row_keys"] if k not in ENGINE_KEYS]
    head = [HEAD.get(k, k) for k in keys] + ["seeds", "evaluated on", "plant"]
    for name in METRICS:
        better = ">" if METRICS[name][1] else "<"
        head += [f"{METRICS[name][2]} IQM [95% CI]", "expert", f"P({SHORT[name]} {better} expert)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(doc["rows"], key=lambda r: json.dumps([r["key"][k] for k in keys + ["eval_plant"]])):
        cols = [key_text(k, r["key"][k]) for k in keys]
        cols += [str(len(r["seeds"])), r["key"]["eval_engine"], r["key"]["eval_plant"]]
        for n, m in r["metrics"].items():
            cols += [_fmt(n, m["iqm"], m["ci"]), _fmt(n, m["expert"]), _fmt("poi", m["poi"], m["poi_ci"])]
        lines.append("| " + " | ".join(cols) + " |")
    pct = round(100 * (1 - doc["alpha"]))
    note = (
        "Every cell's final model on each engine and plant, on the same reset seeds as the expert there: "
        f"IQM across training seeds of each seed's mean over the episodes, [{pct}% CI] (stratified "
        f"bootstrap, {doc['reps']} resamples, seed {doc['seed']}); P(... expert): the probability of "
        "improvement over the expert on that engine and plant. 'trained on': the engines of training.\n\n"
    )
    return note + "\n".join(lines) + "\n"


HEAD = {
    "mismatch": "trained plant",
    "randomize": "plant per reset",
    "engines": "trained on",
    "residual_fraction": "residual (of tau_max)",
    "nominal_probability": "nominal episodes",
    "algo": "policy",
}


def evaluate_experts(groups, evaluate, log, describe) -> list[dict]:
    """``evaluate(settings)`` per (config, settings, cell paths) of ``groups``: expert.json's entries,
    one ``log(describe(config, settings, paths, episodes))`` line each."""
    experts = []
    for cfg, ev, paths in groups:
        t0 = time.time()
        episodes = evaluate(ev)
        experts.append(
            {
                "config": cfg,
                "evaluation": ev,
                "episodes": episodes,
                "cells": paths,
                "eval_s": round(time.time() - t0, 3),
            }
        )
        log(describe(cfg, ev, paths, episodes))
    return experts


def write_engine_stats(
    sweep_dir: Path, out: Path, cells: list[dict], settings, evaluate, log, **options
) -> dict | None:
    """Evaluate the experts per engine and plant, write :data:`EXPERT_ENGINES`, the rows and the
    table; None (nothing written) when no cell has ``engines`` evaluations. ``evaluate(settings)``
    runs the expert's episodes (``sweep_bench.evaluate_expert``)."""
    expanded = expand(cells)
    if not expanded:
        return None
    experts = evaluate_experts(
        expert_groups(sweep_dir, expanded, settings),
        evaluate,
        log,
        lambda cfg, ev, paths, eps: (
            f"expert on {cfg['env']} {cfg['control']} {cfg['eval_engine']} {cfg['eval_plant']}: {len(eps)} "
            f"episodes, pos RMS {sum(e['pos_err_rms_m'] for e in eps) / len(eps):.2e} m"
        ),
    )
    write_text(out / EXPERT_ENGINES, json.dumps({"experts": experts}, indent=1) + "\n")
    from .sweep_stats import _episodes

    loaded = [{"config": e["config"], "episodes": _episodes(e["episodes"], EXPERT_ENGINES)} for e in experts]
    opts = StatsOptions(**options)
    row_keys = row_keys_of(expanded, ROW_KEYS) + ENGINE_KEYS
    rows = compute(expanded, loaded, StatsOptions(opts.reps, opts.band_reps, opts.seed, opts.alpha, row_keys))
    for r in rows:
        r.pop("profile", None)  # the profiles belong to the per-row plots, not drawn per engine
    doc = {
        "format": 1,
        "alpha": opts.alpha,
        "reps": opts.reps,
        "seed": opts.seed,
        "row_keys": list(row_keys),
        "rows": rows,
    }
    write_text(out / STATS_ENGINES_JSON, json.dumps(doc, indent=1) + "\n")
    write_text(out / STATS_ENGINES_MD, markdown(doc))
    return doc
