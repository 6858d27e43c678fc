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
    .lock                 the OS lock a training process holds (:class:`RunLock`)

Every file that a later step reads is written to a temporary name in the same directory and then
renamed (``os.replace`` is atomic on POSIX), so an interrupted run never leaves a half-written
model, checkpoint or config behind. ``checkpoints/latest.json`` is written after all files of a
checkpoint (the sha256 of each: in it and in the checkpoint's ``.rng.pkl``); a resume starts from
the newest checkpoint that verifies (:mod:`cobot7_agents.integrity`). What a killed process leaves
(temporary files, a checkpoint cut short) is removed by the next one
(:func:`cobot7_agents.locking.remove_stale_files`).
``meta.json`` lists every training segment (``start_step``, ``end_step``, ``status``: running,
finished, interrupted (Ctrl-C), terminated (SIGTERM), failed, or killed for one whose process died
without a word), written when the segment starts and updated at each checkpoint.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import yaml

from cobot7_env.atomic import atomic_path, write_text  # noqa: F401  (write_text: the agents' text writer)
from cobot7_env.errors import missing_path, occupied_path  # noqa: F401  (the agents raise them from here)

from . import yamlfile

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
    return yamlfile.load(path)  # strict: no duplicate keys, NaN, recursive aliases or non-UTF-8 bytes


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


def relative_path(path: str | os.PathLike, base: str | os.PathLike) -> str:
    """``path`` relative to the directory ``base``, with ``/``: what a sweep's JSON files store, so
    that the folder moves (or is committed) without the machine's absolute paths. Absolute only
    where no relative path exists (another drive on Windows)."""
    path, base = os.path.abspath(path), os.path.abspath(base)
    try:
        return Path(os.path.relpath(path, base)).as_posix()
    except ValueError:
        return path


def portable_params(params: dict, base: str | os.PathLike) -> dict:
    """A sweep cell's grid values as its JSON files store them: a ``config`` file relative to the
    sweep directory ``base`` (:func:`relative_path`; the grid resolved it to an absolute path)."""
    if isinstance(params.get("config"), str):
        return {**params, "config": relative_path(params["config"], base)}
    return params


def resolve_path(stored: str, base: str | os.PathLike) -> Path:
    """The file a stored path names: a relative one (:func:`relative_path`) from ``base``, an
    absolute one (what sweeps wrote before 0.2) as it is."""
    return Path(os.path.normpath(Path(base) / stored))  # an absolute ``stored`` replaces ``base``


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
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def git_dirty() -> bool | None:
    """True if the checkout has uncommitted changes to tracked files (None: not a checkout)."""
    root = Path(__file__).resolve().parents[1]
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        return bool(out.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        return None


def provenance() -> dict:
    import cobot7_env

    return {"cobot7_env_version": cobot7_env.__version__, "git_commit": git_commit(), "git_dirty": git_dirty()}


def machine() -> dict:
    """Node, CPU model, core count and the Python, torch and SB3 versions (``meta.json``)."""
    info = {
        "node": platform.node(),
        "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }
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


def default_run_dir(
    algo: str,
    env_id: str,
    control: str,
    seed: int,
    mismatch: bool,
    root: str | Path = "runs",
    engines=None,
    randomize: bool = False,
) -> Path:
    """``runs/<algo>_<task>_<control>[_mismatch][_rand][_<engine>-<engine>...]_s<seed>`` (``_rand``: the
    plant randomised per reset; the engines of a run trained on several)."""
    name = env_id.rpartition(":")[2].split("/")[-1].split("-v")[0].lower()  # module:ID names the ID
    across = "_" + "-".join(engines) if engines else ""
    plant = ("_mismatch" if mismatch else "") + ("_rand" if randomize else "")
    return Path(root) / f"{algo}_{name}_{control}{plant}{across}_s{seed}"


def read_meta(run_dir: str | os.PathLike) -> dict:
    """``meta.json`` ({} where there is none); a truncated or garbled one is a Cobot7ValueError
    naming the file (the CLI's one error line), never a JSON traceback."""
    path = Path(run_dir) / META
    if not path.exists():
        return {}
    from cobot7_env.errors import Cobot7ValueError

    try:
        meta = json.loads(path.read_bytes())
        why = "" if isinstance(meta, dict) else f"a JSON {type(meta).__name__}"
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        why = f"{type(exc).__name__}: {' '.join(str(exc).split())[:120]}: truncated or garbled"
    if why:
        raise Cobot7ValueError(
            f"{path}: expected a run's meta.json (a JSON object), got {why}; restore it, or move it "
            "away to resume without the run's history"
        )
    return meta


def _read_json(path: Path):
    """The JSON in ``path``, or None where it cannot be read or parsed."""
    try:
        return json.loads(path.read_bytes())
    except (OSError, ValueError):
        return None


def update_meta(run_dir: str | os.PathLike, **fields) -> dict:
    """Merge ``fields`` into ``meta.json`` (atomically); returns the new record."""
    meta = read_meta(run_dir)
    meta.update(fields)
    write_json(Path(run_dir) / META, meta)
    return meta


def read_run_config(run_dir: str | os.PathLike, arg: str = "--out") -> dict:
    """A run directory's ``config.yaml``, checked to be a run's (``algo`` and ``env_id``)."""
    path = Path(run_dir) / CONFIG
    try:
        cfg = read_yaml(path)
    except yaml.YAMLError as exc:  # truncated, garbled: one line naming the file, not a traceback
        from cobot7_env.errors import Cobot7ValueError

        raise Cobot7ValueError(f"{arg} {run_dir}: {CONFIG}: expected YAML, got {' '.join(str(exc).split())}") from None
    if not isinstance(cfg, dict) or not {"algo", "env_id"} <= set(cfg):
        from cobot7_env.errors import Cobot7ValueError

        raise Cobot7ValueError(
            f"{arg} {run_dir}: expected a run's config.yaml (with algo and env_id), "
            f"got keys {sorted(cfg) if isinstance(cfg, dict) else type(cfg).__name__}"
        )
    return cfg


# --- checkpoints ---------------------------------------------------------------------------------
#: The files of a checkpoint, in the order they are written (the random states, which also hold
#: the sha256 of the others, last: :mod:`cobot7_agents.integrity`).
CHECKPOINT_KINDS = ("model", "replay_buffer", "vecnormalize", "rng")


def checkpoint_files(run_dir: Path, steps: int) -> dict:
    """The files of the checkpoint at ``steps``: ``{"model", "replay_buffer", "vecnormalize", "rng"}``
    (``rng``: the random states, :mod:`cobot7_agents.checkpoints`)."""
    base = Path(run_dir) / CHECKPOINTS / f"{CHECKPOINT_PREFIX}{steps}"
    return {
        "model": base.with_suffix(".zip"),
        "replay_buffer": base.with_suffix(".replay.pkl"),
        "vecnormalize": base.with_suffix(".vecnormalize.pkl"),
        "rng": base.with_suffix(".rng.pkl"),
    }


def checkpoint_steps(run_dir: str | os.PathLike, suffix: str = ".zip") -> list[int]:
    """The steps of the checkpoints in ``run_dir`` (by their model files; ``suffix=".rng.pkl"``: by
    their random states), ascending."""
    steps = set()
    for p in (Path(run_dir) / CHECKPOINTS).glob(f"{CHECKPOINT_PREFIX}*{suffix}"):
        head, _, rest = p.name[len(CHECKPOINT_PREFIX) :].partition(".")
        if head.isdigit() and "." + rest == suffix:
            steps.add(int(head))
    return sorted(steps)


def prune_checkpoints(run_dir: str | os.PathLike, keep: int) -> None:
    """Delete every checkpoint but the newest ``keep`` (all their files)."""
    for steps in checkpoint_steps(run_dir)[:-keep]:
        for p in (Path(run_dir) / CHECKPOINTS).glob(f"{CHECKPOINT_PREFIX}{steps}.*"):
            p.unlink(missing_ok=True)


def latest_checkpoint(run_dir: str | os.PathLike) -> dict | None:
    """What ``latest.json`` names ({"steps", "model", ...} as paths; ``sha256`` where it has one),
    or None: none, or unreadable (resuming picks the newest checkpoint that verifies instead:
    :mod:`cobot7_agents.ckscan`)."""
    path = Path(run_dir) / CHECKPOINTS / LATEST
    return checkpoint_record(run_dir, _read_json(path)) if path.exists() else None


def checkpoint_record(run_dir: str | os.PathLike, rec) -> dict | None:
    """A stored checkpoint record (``latest.json``'s, a checkpoint's own) with its files as paths,
    or None where it is not one (garbled, a key missing, a file name outside ``checkpoints/``)."""
    folder = Path(run_dir) / CHECKPOINTS
    try:
        out: dict[str, Any] = {
            "steps": int(rec["steps"]),
            "wall_time_s": float(rec.get("wall_time_s", 0.0)),
            "exact": bool(rec.get("exact", False)),
        }
        for key in CHECKPOINT_KINDS:
            if rec.get(key):
                if Path(rec[key]).name != rec[key]:
                    return None
                out[key] = folder / rec[key]
        if "sha256" in rec:
            out["sha256"] = {str(k): str(v) for k, v in dict(rec["sha256"]).items()}
    except (TypeError, KeyError, ValueError, AttributeError):
        return None
    return out if "model" in out else None


# --- segments of a run's meta.json ----------------------------------------------------------------
def start_segment(run_dir: str | os.PathLike, start_step: int) -> int:
    """Append a training segment (status ``running``) to ``meta.json``; segments left ``running``
    by a killed process become ``killed``. Returns the new segment's index."""
    segments = read_meta(run_dir).get("segments", [])
    for seg in segments:
        if seg.get("status", "running") == "running":
            seg["status"] = "killed"
    segments.append(
        {
            "start_step": int(start_step),
            "end_step": int(start_step),
            "wall_s": 0.0,
            "started": now(),
            "pid": os.getpid(),
            "status": "running",
        }
    )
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
