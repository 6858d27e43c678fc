"""A run's learning curve: the monitor files (SB3's ``Monitor``), cut back on resume, read, smoothed
and plotted (``learning_curve.png``)."""

from __future__ import annotations

import csv
import os
from pathlib import Path

from cobot7_env.atomic import atomic_path

from .runs import LEARNING_CURVE, MONITOR_DIR


def monitor_files(run_dir: str | os.PathLike) -> list[Path]:
    """The run's Monitor files (SB3's ``get_monitor_files``), sorted."""
    from stable_baselines3.common.monitor import get_monitor_files

    return sorted(Path(p) for p in get_monitor_files(str(Path(run_dir) / MONITOR_DIR)))


def truncate_monitor(path: Path, max_steps: int) -> None:
    """Drop the episodes of ``path`` that ended after env step ``max_steps`` of this monitor (what
    a resume from a checkpoint at ``max_steps`` replays), keeping the header lines."""
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    head = lines[:2]
    kept, total = [], 0
    reader = csv.DictReader(lines[1:])
    for row, line in zip(reader, lines[2:]):
        total += int(float(row["l"]))
        if total > max_steps:
            break
        kept.append(line)
    with atomic_path(path) as tmp:
        tmp.write_text("".join(head + kept))


def load_curve(run_dir: str | os.PathLike):
    """(steps, returns, successes or None) over all monitor files; steps is the number of env steps
    (over all training envs) at each episode's end.

    Rows are taken in file order, not by their ``t`` column: a resumed run appends to the monitor
    file with a new Monitor whose clock restarts at 0. The training envs step in lock-step
    (DummyVecEnv), so env i's own step count times the number of envs places its episodes on the
    common axis. (SB3's ``load_results`` sorts by ``t`` and needs pandas, which neither SB3 nor
    the ``rl`` extra installs, so it does not fit here.)"""
    import numpy as np

    files = monitor_files(run_dir)
    rows = []
    for path in files:
        own = 0
        for row in csv.DictReader(path.read_text().splitlines()[1:]):
            own += int(float(row["l"]))
            rows.append((own * len(files), float(row["r"]), _flag(row.get("is_success"))))
    rows.sort(key=lambda r: r[0])
    if not rows:
        return np.zeros(0), np.zeros(0), None
    arr = np.array(rows, dtype=float)
    steps, returns, success = arr[:, 0], arr[:, 1], arr[:, 2]
    return steps, returns, (None if np.isnan(success).all() else success)


def _flag(text: str | None) -> float:
    """A Monitor CSV boolean ("True", "False", "1.0", "") as 1.0, 0.0 or NaN."""
    if text in (None, ""):
        return float("nan")
    word = text.strip().lower()
    return {"true": 1.0, "false": 0.0}[word] if word in ("true", "false") else float(word)


def summary_line(run_dir: str | os.PathLike, window: int = 20) -> str:
    """``episodes N, return(last 20) R[, success(last 20) S]`` of the learning curve so far."""
    import numpy as np

    _, returns, success = load_curve(run_dir)
    if len(returns) == 0:
        return "(no finished episode yet)"
    text = f"episodes {len(returns)}, return(last {window}) {np.mean(returns[-window:]):.2f}"
    if success is not None:
        text += f", success(last {window}) {np.mean(success[-window:]):.2f}"
    return text


def smooth(x, window: int):
    import numpy as np

    x = np.asarray(x, float)
    if len(x) == 0:
        return x
    w = max(1, min(window, len(x)))
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty_like(x)
    for i in range(len(x)):  # trailing mean over up to w episodes
        lo = max(0, i + 1 - w)
        out[i] = (c[i + 1] - c[lo]) / (i + 1 - lo)
    return out


def plot_learning_curve(
    run_dir: str | os.PathLike, path: str | os.PathLike | None = None, title: str | None = None
) -> Path | None:
    """Write ``learning_curve.png`` (return, and success rate where recorded, vs env steps)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps, returns, success = load_curve(run_dir)
    if len(steps) == 0:
        return None
    path = Path(path) if path else Path(run_dir) / LEARNING_CURVE
    n_ax = 2 if success is not None else 1
    fig, axes = plt.subplots(n_ax, 1, figsize=(6.4, 2.6 * n_ax + 0.6), sharex=True, squeeze=False)
    ax = axes[0, 0]
    ax.plot(steps, returns, ".", ms=2, alpha=0.3, color="C0")
    ax.plot(steps, smooth(returns, 20), color="C0", label="return (20-episode mean)")
    ax.set_ylabel("episode return")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    if success is not None:
        ax = axes[1, 0]
        ax.plot(steps, smooth(success, 20), color="C2")
        ax.set_ylabel("success (20-ep mean)")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("environment steps")
    fig.suptitle(title or Path(run_dir).name, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path
