"""The run directory: atomic artifacts, metadata, checkpoints and the learning curve.

A run directory holds::

    config.yaml           the resolved config (algo, env, hyperparameters, seed, budget)
    meta.json             cobot7_env version, git commit, steps done, wall time, finished flag
    model.zip             the final model (written last, atomically)
    vecnormalize.pkl      VecNormalize statistics, when the config normalises
    monitor/*.monitor.csv one Monitor file per training env (the learning curve's data)
    learning_curve.png    episode return (and success rate) against environment steps
    checkpoints/          step_<n>.zip (+ .replay.pkl, .vecnormalize.pkl, .rng.pkl) and latest.json
    tb/                   TensorBoard logs, with --tensorboard
    .lock                 the flock a training process holds (:class:`RunLock`)

Every file that a later step reads is written to a temporary name in the same directory and then
renamed (``os.replace`` is atomic on POSIX), so an interrupted run never leaves a half-written
model, checkpoint or config behind. ``checkpoints/latest.json`` is written after all files of a
checkpoint, so it only ever names a complete one. What a killed process leaves (temporary files,
a checkpoint newer than ``latest.json``) is removed by the next one (:func:`remove_stale_files`).
``meta.json`` lists every training segment (``start_step``, ``end_step``, ``status``: running,
finished, interrupted, failed, or killed for one whose process died without a word), written when
the segment starts and updated at each checkpoint.
"""
from __future__ import annotations

import csv
import errno
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import yaml

from cobot7_env.atomic import atomic_path, write_text  # noqa: F401  (write_text: the agents' text writer)
from cobot7_env.errors import Cobot7Error, missing_path, occupied_path  # noqa: F401  (the agents raise them from here)

CHECKPOINTS = "checkpoints"
LATEST = "latest.json"
CHECKPOINT_PREFIX = "step_"
MONITOR_DIR = "monitor"
META = "meta.json"
CONFIG = "config.yaml"
MODEL = "model.zip"
VECNORMALIZE = "vecnormalize.pkl"
LEARNING_CURVE = "learning_curve.png"


def write_json(path: str | os.PathLike, obj) -> None:
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_jsonable) + "\n")


def write_yaml(path: str | os.PathLike, obj) -> None:
    write_text(path, yaml.safe_dump(_plain(obj), sort_keys=False))


def read_yaml(path: str | os.PathLike) -> dict:
    with open(path) as fh:
        return yaml.safe_load(fh) or {}


def _jsonable(x):
    try:
        import numpy as np

        if isinstance(x, np.generic):
            return x.item()
        if isinstance(x, np.ndarray):
            return x.tolist()
    except ImportError:  # pragma: no cover
        pass
    return repr(x)


def _plain(obj):
    """Tuples to lists and numpy scalars to Python ones, so that yaml.safe_dump accepts them."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if hasattr(obj, "item") and hasattr(obj, "dtype"):
        return obj.item() if getattr(obj, "ndim", 0) == 0 else obj.tolist()
    return obj


def git_commit() -> str:
    """``git rev-parse HEAD`` of the checkout this package lives in, or "unknown"."""
    root = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def git_dirty() -> bool | None:
    """True if the checkout has uncommitted changes to tracked files (None: not a checkout)."""
    root = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                             capture_output=True, text=True, timeout=10, check=True)
        return bool(out.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return None


def provenance() -> dict:
    import cobot7_env

    return {"cobot7_env_version": cobot7_env.__version__, "git_commit": git_commit(), "git_dirty": git_dirty()}


def machine() -> dict:
    """Node, CPU model, core count and the Python, torch and SB3 versions (``meta.json``)."""
    info = {"node": platform.node(), "cpu": platform.processor() or platform.machine(),
            "cores": os.cpu_count(), "python": platform.python_version()}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        import stable_baselines3
        import torch

        info["torch"], info["sb3"] = torch.__version__, stable_baselines3.__version__
    except ImportError:  # pragma: no cover
        pass
    return info


def now() -> str:
    """The timestamp format of ``meta.json``."""
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def default_run_dir(algo: str, env_id: str, control: str, seed: int, mismatch: bool,
                    root: str | Path = "runs") -> Path:
    """``runs/<algo>_<task>_<control>[_mismatch]_s<seed>``."""
    name = env_id.split("/")[-1].split("-v")[0].lower()
    return Path(root) / f"{algo}_{name}_{control}{'_mismatch' if mismatch else ''}_s{seed}"


def read_meta(run_dir: str | os.PathLike) -> dict:
    path = Path(run_dir) / META
    return json.loads(path.read_text()) if path.exists() else {}


def update_meta(run_dir: str | os.PathLike, **fields) -> dict:
    """Merge ``fields`` into ``meta.json`` (atomically); returns the new record."""
    meta = read_meta(run_dir)
    meta.update(fields)
    write_json(Path(run_dir) / META, meta)
    return meta


def read_run_config(run_dir: str | os.PathLike, arg: str = "--out") -> dict:
    """A run directory's ``config.yaml``, checked to be a run's (``algo`` and ``env_id``)."""
    path = Path(run_dir) / CONFIG
    cfg = read_yaml(path)
    if not isinstance(cfg, dict) or not {"algo", "env_id"} <= set(cfg):
        from cobot7_env.errors import Cobot7ValueError

        raise Cobot7ValueError(f"{arg} {run_dir}: expected a run's config.yaml (with algo and env_id), "
                               f"got keys {sorted(cfg) if isinstance(cfg, dict) else type(cfg).__name__}")
    return cfg


# --- checkpoints ---------------------------------------------------------------------------------
def checkpoint_files(run_dir: Path, steps: int) -> dict:
    """The files of the checkpoint at ``steps``: ``{"model", "replay_buffer", "vecnormalize", "rng"}``
    (``rng``: the random states, :mod:`cobot7_agents.checkpoints`)."""
    base = Path(run_dir) / CHECKPOINTS / f"{CHECKPOINT_PREFIX}{steps}"
    return {"model": base.with_suffix(".zip"), "replay_buffer": base.with_suffix(".replay.pkl"),
            "vecnormalize": base.with_suffix(".vecnormalize.pkl"), "rng": base.with_suffix(".rng.pkl")}


def checkpoint_steps(run_dir: str | os.PathLike) -> list[int]:
    """The steps of the checkpoints in ``run_dir`` (by their model files), ascending."""
    models = (Path(run_dir) / CHECKPOINTS).glob(f"{CHECKPOINT_PREFIX}*.zip")
    return sorted({int(p.name[len(CHECKPOINT_PREFIX):].split(".")[0]) for p in models})


def prune_checkpoints(run_dir: str | os.PathLike, keep: int) -> None:
    """Delete every checkpoint but the newest ``keep`` (all their files)."""
    for steps in checkpoint_steps(run_dir)[:-keep]:
        for p in (Path(run_dir) / CHECKPOINTS).glob(f"{CHECKPOINT_PREFIX}{steps}.*"):
            p.unlink(missing_ok=True)


def latest_checkpoint(run_dir: str | os.PathLike) -> dict | None:
    """The record of the newest complete checkpoint ({"steps", "model", ...} as paths), or None."""
    path = Path(run_dir) / CHECKPOINTS / LATEST
    if not path.exists():
        return None
    rec = json.loads(path.read_text())
    out = {"steps": int(rec["steps"]), "wall_time_s": float(rec.get("wall_time_s", 0.0)),
           "exact": bool(rec.get("exact", False))}
    for key in ("model", "replay_buffer", "vecnormalize", "rng"):
        if rec.get(key):
            out[key] = Path(run_dir) / CHECKPOINTS / rec[key]
    return out


# --- learning curve ------------------------------------------------------------------------------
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
    head = [ln for ln in lines[:2]]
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

    steps, returns, success = load_curve(run_dir)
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


def plot_learning_curve(run_dir: str | os.PathLike, path: str | os.PathLike | None = None,
                        title: str | None = None) -> Path | None:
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


# --- the run's lock, stale files, segments, writability ------------------------------------------
LOCK = ".lock"


class UnwritablePathError(Cobot7Error, PermissionError):
    """A path given by the user cannot be written (read-only file system, permissions); the
    message names the option and the reason, ``errno`` and ``filename`` are the OS's."""

    def __str__(self) -> str:
        return str(self.strerror)


def check_writable(arg: str, path: str | os.PathLike) -> Path:
    """Make the directory ``path`` (and its parents) and write and remove a file in it, so that an
    unwritable ``--out`` fails at once as one error naming ``arg``, not after the work."""
    import tempfile

    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".write-test.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UnwritablePathError(exc.errno or errno.EACCES,
                                  f"{arg} {path}: cannot write there ({exc.strerror or exc})", str(path)) from exc
    return path


class RunLock:
    """An exclusive ``fcntl.flock`` on ``<run_dir>/.lock``, held while a process trains the run.

    The OS releases it when the process ends, however it ends (``kill -9`` included), so a stale
    lock cannot exist; the file itself stays (its presence means nothing). A second process on the
    same run directory gets an :class:`~cobot7_env.errors.OccupiedPathError` naming the holder's pid.
    """

    def __init__(self, run_dir: str | os.PathLike, arg: str = "--out"):
        import fcntl

        self.path = Path(run_dir) / LOCK
        self.fh = open(self.path, "a+")
        try:
            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self.fh.seek(0)
            holder = self.fh.read().strip() or "?"
            self.fh.close()
            raise occupied_path(arg, run_dir, f"is being trained by another process (pid {holder}); "
                                "wait for it to end or stop it (Ctrl-C) first") from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"{os.getpid()}\n")
        self.fh.flush()

    def release(self) -> None:
        if not self.fh.closed:
            self.fh.close()  # closing the descriptor releases the flock

    def __enter__(self) -> "RunLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def is_locked(run_dir: str | os.PathLike) -> bool:
    """True if a process holds the run's lock now."""
    import fcntl

    path = Path(run_dir) / LOCK
    if not path.exists():
        return False
    with open(path) as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
    return False


def _is_temporary(p: Path) -> bool:
    """A file of :func:`cobot7_env.atomic.atomic_path` (``.<name>.<random>.tmp<suffix>``)."""
    return p.is_file() and p.name.startswith(".") and ".tmp" in p.name


def remove_stale_files(run_dir: str | os.PathLike) -> list[Path]:
    """What a killed process left (call with the run's lock held): temporary files of interrupted
    atomic writes, and checkpoint files newer than ``latest.json`` (a checkpoint not completed).
    Returns the removed paths."""
    run_dir = Path(run_dir)
    removed = []
    for folder in (run_dir, run_dir / CHECKPOINTS, run_dir / MONITOR_DIR):
        if folder.is_dir():
            removed += [p for p in folder.iterdir() if _is_temporary(p)]
    latest = latest_checkpoint(run_dir)
    newest = latest["steps"] if latest else -1
    for steps in checkpoint_steps(run_dir):
        if steps > newest:
            removed += list((run_dir / CHECKPOINTS).glob(f"{CHECKPOINT_PREFIX}{steps}.*"))
    for p in removed:
        p.unlink(missing_ok=True)
    return removed


def start_segment(run_dir: str | os.PathLike, start_step: int) -> int:
    """Append a training segment (status ``running``) to ``meta.json``; segments left ``running``
    by a killed process become ``killed``. Returns the new segment's index."""
    segments = read_meta(run_dir).get("segments", [])
    for seg in segments:
        if seg.get("status", "running") == "running":
            seg["status"] = "killed"
    segments.append({"start_step": int(start_step), "end_step": int(start_step), "wall_s": 0.0,
                     "started": now(), "pid": os.getpid(), "status": "running"})
    update_meta(run_dir, segments=segments)
    return len(segments) - 1


def update_segment(run_dir: str | os.PathLike, index: int, meta_fields: dict | None = None, **fields) -> dict:
    """Merge ``fields`` into segment ``index`` of ``meta.json`` and ``meta_fields`` into the record
    itself, in one atomic write; returns the new record."""
    meta = read_meta(run_dir)
    meta.update(meta_fields or {})
    segments = meta.get("segments", [])
    if 0 <= index < len(segments):
        segments[index].update(fields)
    write_json(Path(run_dir) / META, meta)
    return meta
