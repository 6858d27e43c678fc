"""``cobot7 bench --sweep DIR``: the expert beside a sweep's cells, and the sweep's statistics.

For each distinct (env, control, mismatch) of the finished cells (those :func:`cobot7_agents.
sweep_stats.load_cells` reads), the expert (:class:`cobot7_env.envs.expert.Expert`, through
:func:`cobot7_agents.bench.evaluate`) runs one episode per reset seed with exactly the cells' own
evaluation settings, as their ``result.json`` records them under ``evaluation``: ``episodes``, reset
``seed`` of the first, ``max_episode_steps``, ``env_id`` and ``env_kwargs`` (the interface and the
plant, the mismatch's payload and friction included). Cells of one (env, control, mismatch) that
were evaluated with different settings (another ``eval`` or plant) are refused, naming two of
them, since one expert evaluation could not match both.

Written in ``out`` (the sweep directory by default), each file atomically: ``expert.json``
(:mod:`cobot7_agents.sweep_stats`' expert format; each expert also records the ``evaluation`` it ran
and its wall time), then :func:`cobot7_agents.sweep_report.write_sweep_stats`' ``stats.json``,
``stats.md`` and plots, and, for cells evaluated on every engine (a grid's ``eval.engines``),
:func:`cobot7_agents.sweep_engines.write_engine_stats`' expert per engine and plant and its
``stats_engines.json`` and ``stats_engines.md``. The sweep directory must hold a sweep's ``manifest.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from cobot7_env.atomic import write_text
from cobot7_env.errors import Cobot7ValueError

from . import bench, locking, stats
from .manifest import read_manifest
from .sweep_engines import STATS_ENGINES_MD, evaluate_experts, write_engine_stats
from .sweep_report import STATS_MD, write_sweep_stats
from .sweep_stats import EXPERT, RESULT, load_cells

#: What picks the expert of a cell (the expert.json ``config`` keys).
EXPERT_KEYS = ("env", "control", "mismatch")
#: The evaluation settings a cell's final episodes depend on (``checkpoints`` does not matter).
SETTINGS = ("env_id", "env_kwargs", "episodes", "seed", "max_episode_steps")
#: Env kwargs the expert's episodes do not depend on: its residual is zero, whatever its scale.
EXPERT_FREE_KWARGS = ("residual_fraction",)


def _settings(sweep_dir: Path, cell: dict) -> dict:
    """The evaluation settings recorded in a cell's result.json (checked against its episodes), for
    the expert: without :data:`EXPERT_FREE_KWARGS`."""
    where = f"{sweep_dir / cell['path'] / RESULT}"
    ev = json.loads((sweep_dir / cell["path"] / RESULT).read_text(encoding="utf-8")).get("evaluation")
    lack = [k for k in SETTINGS if k != "max_episode_steps" and k not in ev] if isinstance(ev, dict) else ["evaluation"]
    if lack:
        raise Cobot7ValueError(
            f"{where}: no evaluation settings ({', '.join(lack)} missing): not a result of "
            "this version's cobot7 sweep; rerun the sweep"
        )
    ev = {k: ev.get(k) for k in SETTINGS}
    if isinstance(ev["env_kwargs"], dict):  # so that cells differing only there share one expert
        ev["env_kwargs"] = {k: v for k, v in ev["env_kwargs"].items() if k not in EXPERT_FREE_KWARGS}
    seeds = list(range(int(ev["seed"]), int(ev["seed"]) + int(ev["episodes"])))
    if sorted(cell["final"]) != seeds:
        raise Cobot7ValueError(
            f"{where}: its final episodes' reset seeds {sorted(cell['final'])[:5]} are not the "
            f"{ev['episodes']} from seed {ev['seed']} its evaluation settings say"
        )
    return ev


def expert_groups(sweep_dir: str | Path, cells: list[dict]) -> list[tuple[dict, dict, list[str]]]:
    """``(expert config, evaluation settings, cell paths)`` per distinct (env, control, mismatch)."""
    sweep_dir = Path(sweep_dir)
    groups: dict[str, tuple[dict, dict, list[str]]] = {}
    for c in cells:
        cfg = {k: c["config"][k] for k in EXPERT_KEYS}
        ev = _settings(sweep_dir, c)
        key = json.dumps(cfg, sort_keys=True)
        if key not in groups:
            groups[key] = (cfg, ev, [c["path"]])
            continue
        first, paths = groups[key][1], groups[key][2]
        if ev != first:
            diff = [k for k in SETTINGS if ev[k] != first[k]]
            raise Cobot7ValueError(
                f"--sweep {sweep_dir}: cells {paths[0]} and {c['path']} (env={cfg['env']}, control={cfg['control']}, "
                f"mismatch={cfg['mismatch']}) were evaluated with different settings ({', '.join(diff)}: "
                f"{', '.join(json.dumps(first[k], sort_keys=True) for k in diff)} vs "
                f"{', '.join(json.dumps(ev[k], sort_keys=True) for k in diff)}); one expert evaluation cannot "
                "match both: bench them as separate sweeps"
            )
        paths.append(c["path"])
    return [groups[k] for k in sorted(groups)]


def evaluate_expert(settings: dict) -> list[dict]:
    """The expert's episodes (as a cell's: :func:`cobot7_agents.cell.evaluate_model`) on ``settings``."""
    return bench.episode_records(
        settings["env_id"],
        settings["env_kwargs"],
        bench.expert_predict,
        settings["episodes"],
        settings["seed"],
        settings["max_episode_steps"],
    )


def bench_sweep(
    sweep_dir: str | Path,
    out: str | Path | None = None,
    log=print,
    reps: int = stats.DEFAULT_REPS,
    band_reps: int = stats.PROFILE_REPS,
) -> dict:
    """Evaluate the expert for the sweep in ``sweep_dir``, write ``out/expert.json`` and the
    statistics (:func:`write_sweep_stats`); stats.json's content, plus ``"table"``: stats.md's path."""
    sweep_dir = Path(sweep_dir)
    read_manifest(sweep_dir, "--sweep")
    cells, skipped = load_cells(sweep_dir)
    if not cells:
        why = f"; skipped: {skipped[0]['path']}: {skipped[0]['reason']}" if skipped else ""
        raise Cobot7ValueError(f"--sweep {sweep_dir}: no finished cell (a {RESULT} with final episodes){why}")
    groups = expert_groups(sweep_dir, cells)
    out = locking.check_writable("--out", out if out is not None else sweep_dir)

    def describe(cfg, ev, paths, episodes):
        n = len(episodes)
        return (
            f"expert on {cfg['env']} {cfg['control']} {'mismatch' if cfg['mismatch'] else 'nominal'}: {n} "
            f"episodes (reset seeds {ev['seed']}..{ev['seed'] + n - 1}), success "
            f"{sum(e['success'] for e in episodes) / n:.2f}, pos RMS "
            f"{sum(e['pos_err_rms_m'] for e in episodes) / n:.2e} m ({len(paths)} cells)"
        )

    experts = evaluate_experts(groups, evaluate_expert, log, describe)
    write_text(out / EXPERT, json.dumps({"experts": experts}, indent=1) + "\n")
    doc = write_sweep_stats(sweep_dir, out, expert=out / EXPERT, reps=reps, band_reps=band_reps)
    on_engines = write_engine_stats(
        sweep_dir, out, cells, _settings, evaluate_expert, log, reps=reps, band_reps=band_reps
    )
    return {
        **doc,
        "table": str(out / STATS_MD),
        **({"engines_table": str(out / STATS_ENGINES_MD)} if on_engines is not None else {}),
    }
