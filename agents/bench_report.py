"""The files of ``cobot7 bench`` (:func:`cobot7_agents.bench.run_bench`): its rows as tables and plots.

Outputs in ``out``: ``bench.md`` (the table), ``bench_short.md`` (its main columns, for the
README), ``bench.csv``, ``bench.json`` (rows and the error series of the first episode),
``error_vs_time_<env>_<control>_<plant>.png`` and ``learning_curves.png`` (engines other than
PyBullet add columns: :mod:`cobot7_agents.engines`).
:data:`COLUMNS` are the rows' fields in table order (their meaning: :mod:`cobot7_agents.bench`);
the benchmark's plants and tracking-success threshold come from the caller, which defines them.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import curves, runs
from . import engines as engmod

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
    *,
    plants: dict,
    track_success_m: float,
) -> None:
    """The files of :func:`cobot7_agents.bench.run_bench`; ``engines`` (None: today's files) adds the
    engine columns. ``plants`` and ``track_success_m`` are the bench's own
    (:data:`cobot7_agents.bench.PLANTS`, :data:`cobot7_agents.bench.TRACK_SUCCESS_M`), recorded in
    bench.json and the tables' note."""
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
            "track_success_m": track_success_m,
            "plants": plants,
            **engmod.described(engines),
            "rows": rows,
            "skipped": list(skipped),
        },
    )
    note = (
        f"{episodes} episodes per row, reset seeds {seed}..{seed + episodes - 1}; plants: "
        + "; ".join(f"{k} = {v or 'as modelled'}" for k, v in plants.items())
        + ". "
        + (engmod.note(engines) if engines is not None else "")
        + f"Track success: no termination and position error < {track_success_m} m throughout.\n\n"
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
