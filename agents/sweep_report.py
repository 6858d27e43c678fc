"""The files of a sweep's statistics (:mod:`cobot7_agents.sweep_stats`): :func:`write_sweep_stats`
reads the sweep, computes its rows and writes them as JSON, a markdown table and plots.

What it writes (in ``out``, the sweep directory by default, each file atomically)
---------------------------------------------------------------------------------
``stats.json``: ``{"format": 1, "alpha", "reps", "band_reps", "seed", "row_keys", "metrics": {name:
{"field", "higher_is_better"}}, "rows": [ROW, ...], "skipped": [{"path", "reason"}], "plots": [names]}`` with
ROW as :mod:`cobot7_agents.sweep_stats` gives it;
``stats.md`` (the table); ``sample_efficiency_<group>.png`` and ``performance_profile_<group>.png``
per group of rows (a group: equal row keys but the algorithm), e.g. ``..._Reach-v0_task_nominal.png``.
Everything is a function of the result files and the arguments only.
"""

from __future__ import annotations

import json
from pathlib import Path

from cobot7_env.atomic import atomic_path, write_text
from cobot7_env.errors import Cobot7ValueError

from . import sweep_speed
from .sweep_stats import (
    METRICS,
    RESULT,
    StatsOptions,
    compute,
    load_cells,
    load_experts,
    residual_text,
    row_groups,
    row_keys_of,
    slug,
)

STATS_JSON, STATS_MD = "stats.json", "stats.md"
#: metric name -> its short name in the headers of stats.md's P(... expert) columns.
SHORT = {"success_rate": "success", "pos_err_rms_m": "RMS", "pos_err_final_m": "final"}


#: A row key's column header in the tables.
HEADERS = {
    "mismatch": "plant",
    "randomize": "plant per reset",
    "engines": "trained on",
    "residual_fraction": "residual (of tau_max)",
    "nominal_probability": "nominal episodes",
    "eval_plant": "evaluated plant",
    "eval_engine": "evaluated on",
}


def key_text(key: str, value) -> str:
    """A row key's value as the tables show it."""
    if key in ("mismatch", "env"):
        return slug(key, value)
    if key == "engines":
        return "+".join(value)
    if key == "randomize":
        return "randomised" if value else "fixed"
    if key == "residual_fraction":  # one number, or per joint: "0.25, 0 on joint 7"
        return residual_text(value)
    if key == "nominal_probability":  # the share of episodes on the nominal plant
        return "-" if value is None else f"{value:g}"
    return str(value)


def _fmt(name: str, v: float | None, ci=None) -> str:
    if v is None:
        return "-"
    f = (lambda x: f"{x:.2f}") if name in ("success_rate", "poi") else (lambda x: f"{x:.2e}")
    return f(v) + (f" [{f(ci[0])}, {f(ci[1])}]" if ci else "")


def markdown_table(doc: dict) -> str:
    """stats.md: a note, the table (each group's expert first) and the skipped cells."""
    keys = [k for k in doc["row_keys"] if k != "algo"]
    head = [HEADERS.get(k, k) for k in keys] + ["policy", "seeds"]
    for name in METRICS:
        better = ">" if METRICS[name][1] else "<"
        head += [f"{METRICS[name][2]} IQM [95% CI]", f"P({SHORT[name]} {better} expert)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for group in row_groups(doc["rows"], doc["row_keys"]).values():
        lead = [key_text(k, group[0]["key"][k]) for k in keys]
        ex = next((r for r in group if r["expert"] is not None), None)
        if ex:
            cells = [_fmt(n, ex["metrics"][n]["expert"]) for n in METRICS]
            lines.append("| " + " | ".join(lead + ["expert", "-"] + [x for c in cells for x in (c, "-")]) + " |")
        for r in group:
            groups_of_cells = [lead[:], [str(r["key"].get("algo")), str(len(r["seeds"]))]]
            for n, m in r["metrics"].items():
                groups_of_cells.append([_fmt(n, m["iqm"], m["ci"]), _fmt("poi", m["poi"], m["poi_ci"])])
            lines.append("| " + " | ".join(x for c in groups_of_cells for x in c) + " |")
    pct = round(100 * (1 - doc["alpha"]))
    note = (
        f"IQM across training seeds of each seed's mean over its final-evaluation episodes, [{pct}% CI]: "
        f"stratified bootstrap, percentile, {doc['reps']} resamples, seed {doc['seed']}. P(... expert): "
        "probability of improvement over the expert: per reset seed, the fraction of runs better than the "
        "expert (ties 1/2), averaged over the reset seeds; the CI resamples the runs. Lower errors are "
        "better. The expert's row: its mean on the same reset seeds.\n\n"
    )
    tail = "".join(f"- `{s['path']}`: {s['reason']}\n" for s in doc["skipped"])
    speed = sweep_speed.markdown(doc["rows"], keys, key_text, HEADERS)
    return note + "\n".join(lines) + "\n" + speed + ("\nSkipped cells:\n\n" + tail if tail else "")


def plot(doc: dict, out: Path) -> list[str]:
    """sample_efficiency_<group>.png and performance_profile_<group>.png; their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    names = []
    for stem, group in row_groups(doc["rows"], doc["row_keys"]).items():
        for kind in ("sample_efficiency", "performance_profile"):
            fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 3.4), squeeze=False)
            for ax, (name, (_, higher, label)) in zip(axes[0], METRICS.items()):
                log = not higher and (
                    all(v > 0 for r in group for v in r["curve"][name]["iqm"])
                    if kind == "sample_efficiency"
                    else group[0]["profile"][name]["taus"][0] > 0
                )
                for i, r in enumerate(group):
                    if kind == "sample_efficiency":
                        x, c = r["curve"]["steps"], r["curve"][name]
                        y, lo, hi = c["iqm"], c["low"], c["high"]
                    else:
                        p = r["profile"][name]
                        x, y, lo, hi = p["taus"], p["fraction"], p["low"], p["high"]
                    if x:
                        ax.plot(x, y, color=f"C{i}", label=str(r["key"].get("algo")), lw=1.3)
                        ax.fill_between(x, lo, hi, color=f"C{i}", alpha=0.2, lw=0)
                ex = next(
                    (r["metrics"][name]["expert"] for r in group if r["metrics"][name]["expert"] is not None), None
                )
                if kind == "sample_efficiency":
                    if ex is not None:
                        ax.axhline(ex, color="k", ls="--", lw=1.0, label="expert")
                    ax.set_xlabel("training steps")
                    ax.set_ylabel(f"{label}, IQM")
                    ax.set_yscale("log" if log else "linear")
                else:
                    if ex is not None:
                        ax.axvline(ex, color="k", ls="--", lw=1.0, label="expert")
                    ax.set_xlabel(f"{label} τ")
                    ax.set_ylabel(f"fraction of runs {'>' if higher else '<'} τ")
                    ax.set_xscale("log" if log else "linear")
                    ax.set_ylim(-0.03, 1.03)
                ax.grid(alpha=0.3, which="both")
                for axis in (ax.xaxis, ax.yaxis):  # minor labels of a log axis overlap
                    axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
                if ax.get_legend_handles_labels()[0]:
                    ax.legend(fontsize=7)
            what = "IQM over seeds" if kind == "sample_efficiency" else "performance profile"
            fig.suptitle(f"{stem.replace('_', ', ')}: {what}, {round(100 * (1 - doc['alpha']))}% CI", fontsize=10)
            fig.tight_layout()
            names.append(f"{kind}_{stem}.png")
            with atomic_path(out / names[-1]) as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            plt.close(fig)
    return names


def write_sweep_stats(
    sweep_dir: str | Path, out: str | Path | None = None, expert: str | Path | None = None, **options
) -> dict:
    """Read the sweep, write stats.json, stats.md and the plots in ``out`` (default: the sweep
    directory) and return stats.json's content; ``options`` are :class:`StatsOptions`' fields.
    No finished cell: an error, nothing written."""
    opts = StatsOptions(**options)
    cells, skipped = load_cells(sweep_dir)
    if not cells:
        raise Cobot7ValueError(
            f"--sweep {sweep_dir}: no finished cell (a {RESULT} with final episodes)"
            + (f"; skipped: {skipped[0]['path']}: {skipped[0]['reason']}" if skipped else "")
        )
    experts = load_experts(expert, sweep_dir)
    rows = compute(cells, experts, opts)
    out = Path(out) if out is not None else Path(sweep_dir)
    doc = {
        "format": 1,
        "alpha": opts.alpha,
        "reps": opts.reps,
        "band_reps": opts.band_reps,
        "seed": opts.seed,
        "row_keys": list(opts.row_keys if opts.row_keys is not None else row_keys_of(cells)),
        "metrics": {n: {"field": f, "higher_is_better": h} for n, (f, h, _) in METRICS.items()},
        "rows": rows,
        "skipped": skipped,
    }
    doc["plots"] = plot(doc, out)
    write_text(out / STATS_JSON, json.dumps(doc, indent=1) + "\n")
    write_text(out / STATS_MD, markdown_table(doc))
    return doc
