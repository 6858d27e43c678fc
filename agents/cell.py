"""One cell of a sweep, in its own worker process: train (or resume) the cell's run directory
with ``cobot7 train``'s machinery, evaluate each checkpoint as it lands and the final model, and
write ``result.json`` (atomically, last).

The cell directory is a ``cobot7 train`` run directory (:mod:`cobot7_agents.runs`) plus::

    cell.json              the cell's grid values, its hash and what was hashed (the sweep writes it)
    checkpoint_evals.json  the evaluation of each checkpoint so far (checkpoints are pruned to two)
    result.json            the final evaluation's per-episode scores and every checkpoint's (done);
                           its config's ``config_file`` is relative to the sweep directory
    train.log              the worker's output (training lines, warnings, a failure's traceback)

A checkpoint is evaluated right after it is written, inside training, with the random states put
back afterwards (:func:`cobot7_agents.checkpoints.rng_state`), so the evaluation never changes the
run: a SAC or TD3 cell interrupted and resumed ends exactly as an uninterrupted one. A checkpoint
whose evaluation a kill lost is evaluated when the cell resumes. The evaluation is
:func:`cobot7_agents.bench.evaluate`, one call per episode (reset seeds ``seed, seed + 1, ...``),
deterministic actions, on the cell's interface and plant with the env's default reward.

The worker runs in its own process group (a terminal's Ctrl-C reaches the sweep, which passes
one SIGINT on), and stops itself as on Ctrl-C (a checkpoint at the next episode boundary) when
the sweep process is gone (``kill -9``).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path

from cobot7_env.errors import Cobot7Error, Cobot7ValueError

from . import bench, locking, runs, wrappers
from .config import MISMATCH

RESULT, CELL, CHECKPOINT_EVALS, LOG = "result.json", "cell.json", "checkpoint_evals.json", "train.log"
#: The env kwargs that make the plant (besides the interface kwargs of :data:`bench.INTERFACE_KEYS`).
PLANT_KEYS = ("plant",) + tuple(MISMATCH)
#: What a worker's progress report may set in its manifest entry (:func:`take_progress`).
PROGRESS_KEYS = ("steps", "target", "rate", "phase")
#: Seconds between the progress messages of a worker.
REPORT_EVERY_S = 0.5
#: How long a worker waits for a cell's lock (a killed sweep's worker still saving its checkpoint).
LOCK_WAIT_S = 600.0


def take_progress(entry: dict, data: dict) -> None:
    """Set a cell's manifest ``entry`` from a worker's progress report (its :data:`PROGRESS_KEYS`)."""
    entry.update({k: v for k, v in data.items() if k in PROGRESS_KEYS})


def read_result(cell_dir: str | Path, digest: str | None = None) -> dict | None:
    """The cell's result.json, or None (none, unreadable, or another hash than ``digest``)."""
    try:
        result = json.loads((Path(cell_dir) / RESULT).read_text())
    except (OSError, ValueError):
        return None
    return result if digest is None or result.get("hash") == digest else None


def prepare(cell, cell_dir: str | Path, argv: list[str]) -> dict:
    """Write ``cell.json`` of a :class:`cobot7_agents.grid.Cell` (once) and return the spec a worker
    runs (:func:`run_cell`); ``argv`` is the command line the run's config.yaml records."""
    from .grid import cell_hash

    cell_dir = Path(cell_dir)
    if not (cell_dir / CELL).exists():
        runs.write_json(
            cell_dir / CELL,
            {
                "name": cell.name,
                "hash": cell.hash,
                "params": runs.portable_params(cell.params, cell_dir.parent.parent),
                "hashed": cell_hash(cell.cfg, cell.evaluation)[1],
            },
        )
    return {
        "dir": os.path.abspath(cell_dir),
        "hash": cell.hash,
        "params": cell.params,
        "options": cell.options,
        "evaluation": cell.evaluation,
        "argv": list(argv),
    }


def eval_env_kwargs(cfg: dict) -> dict:
    """The env kwargs a cell is evaluated with: its interface and its plant (not its reward); a
    cell trained across engines is evaluated on the first."""
    out = {k: v for k, v in cfg.get("env_kwargs", {}).items() if k in bench.INTERFACE_KEYS + PLANT_KEYS}
    if cfg.get("engines"):
        out["plant"] = cfg["engines"][0]
    return out


def _predictor(cfg: dict, model_path: Path, vecnorm_path: Path | None):
    from .loading import load_model, load_vecnormalize
    from .vecenv import make_env

    model = load_model(model_path, cfg["algo"], inference=True)
    vecnorm = None
    if vecnorm_path is not None and Path(vecnorm_path).exists():
        env = make_env(cfg["env_id"], eval_env_kwargs(cfg), wrapper=cfg.get("env_wrapper"))
        vecnorm = load_vecnormalize(vecnorm_path, env)
        env.close()  # only its spaces were needed

    def predict(obs):
        return model.predict(vecnorm.normalize_obs(obs) if vecnorm is not None else obs, deterministic=True)[0]

    return predict


def engine_env_kwargs(cfg: dict, engine: str, plant: str) -> dict:
    """The env kwargs of a cell's evaluation on ``engine`` and ``plant`` ("nominal": no mismatch;
    "mismatch": :data:`~cobot7_agents.config.MISMATCH`), its interface kept."""
    out = {k: v for k, v in eval_env_kwargs(cfg).items() if k not in PLANT_KEYS}
    return {**out, "plant": engine, **(MISMATCH if plant == "mismatch" else {})}


def evaluate_engines(cfg: dict, evaluation: dict, model_path: Path, vecnorm_path: Path | None = None) -> list:
    """The final model on each engine of ``evaluation["engines"]`` and each of its ``plants`` (the
    cell's own by default): ``[{"engine", "plant", "episodes", "mean", "eval_s"}, ...]``."""
    own = "mismatch" if cfg.get("mismatch") else "nominal"
    out = []
    for engine in evaluation.get("engines") or []:
        for plant in evaluation.get("plants") or [own]:
            rec = evaluate_model(cfg, evaluation, model_path, vecnorm_path, engine_env_kwargs(cfg, engine, plant))
            out.append({"engine": engine, "plant": plant, **rec})
    return out


def evaluate_model(
    cfg: dict, evaluation: dict, model_path: Path, vecnorm_path: Path | None = None, env_kwargs: dict | None = None
) -> dict:
    """``{"episodes": [per-episode scores], "mean": {...}, "eval_s"}`` of one saved model (on the
    cell's own plant, or with ``env_kwargs``)."""
    t0 = time.time()
    predict = _predictor(cfg, Path(model_path), vecnorm_path)
    episodes = bench.episode_records(
        cfg["env_id"],
        eval_env_kwargs(cfg) if env_kwargs is None else env_kwargs,
        lambda env: wrappers.adapt(predict, cfg.get("env_wrapper"), env.observation_space),
        evaluation["episodes"],
        evaluation["seed"],
        evaluation.get("max_episode_steps"),
    )
    keys = [k for k in episodes[0] if k != "seed"]
    mean = {k: float(sum(float(e[k]) for e in episodes) / len(episodes)) for k in keys}
    return {"episodes": episodes, "mean": mean, "eval_s": time.time() - t0}


class CheckpointEvals:
    """The evaluations of a cell's checkpoints (``checkpoint_evals.json``, rewritten atomically)."""

    def __init__(self, cell_dir: Path, cfg: dict, evaluation: dict):
        self.dir, self.cfg, self.evaluation = Path(cell_dir), cfg, evaluation
        self.path = self.dir / CHECKPOINT_EVALS
        try:
            self.records = json.loads(self.path.read_text())["checkpoints"]
        except (OSError, ValueError, KeyError):
            self.records = []

    def evaluate_pending(self, below: int | None = None, during_training: bool = False) -> int:
        """Evaluate every complete checkpoint not evaluated yet (under ``below`` steps); how many."""
        if not self.evaluation.get("checkpoints", True):
            return 0
        latest = runs.latest_checkpoint(self.dir)
        done = {r["steps"] for r in self.records}
        todo = [
            s
            for s in runs.checkpoint_steps(self.dir)
            if latest and s <= latest["steps"] and s not in done and (below is None or s < below)
        ]
        for steps in todo:
            files = runs.checkpoint_files(self.dir, steps)
            rec = evaluate_model(self.cfg, self.evaluation, files["model"], files["vecnormalize"])
            self.records.append({"steps": steps, **rec, "during_training": during_training})
            self.records.sort(key=lambda r: r["steps"])
            runs.write_json(self.path, {"checkpoints": self.records})
        return len(todo)


def _callback(report, evals: CheckpointEvals | None, target: int, stop):
    """The worker's SB3 callback: progress to the sweep, ``stop.set()`` when the sweep is gone or
    asks for a stop (the run then stops as on Ctrl-C), and the evaluation of each new checkpoint
    (after :class:`RunCheckpointCallback` wrote it)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from .checkpoints import rng_state, set_rng_state

    class CellCallback(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0, self.start, self.last = time.time(), self.model.num_timesteps, 0.0
            self._evaluate()

        def _on_rollout_start(self) -> None:
            self._evaluate()

        def _evaluate(self) -> None:
            if evals is None:
                return
            state, t0 = rng_state(self.model, False), time.time()  # loading a model reseeds the generators
            try:
                if evals.evaluate_pending(during_training=True):
                    self.t0 += time.time() - t0  # steps/s of training, not of evaluation
            finally:
                set_rng_state(self.model, state)

        def _on_step(self) -> bool:
            now = time.time()
            if now - self.last >= REPORT_EVERY_S:
                self.last = now
                rate = (self.num_timesteps - self.start) / max(1e-9, now - self.t0)
                report.send(
                    "progress", {"steps": int(self.num_timesteps), "target": target, "rate": rate, "phase": "training"}
                )
                if report.parent_gone():
                    stop.set()  # as Ctrl-C: a checkpoint at the next boundary, then stop
            return True

    return CellCallback()


class Reporter:
    """The worker's end of the pipe to the sweep; it notices when the sweep process is gone."""

    def __init__(self, conn):
        self.conn, self.ppid, self.broken = conn, os.getppid(), False
        self.terminate = threading.Event()  # set by the worker's SIGTERM (run_cell)

    def send(self, kind: str, data=None) -> None:
        if self.conn is None or self.broken:
            return
        try:
            self.conn.send((kind, data))
        except (OSError, EOFError, ValueError):  # the sweep is gone (a broken pipe)
            self.broken = True

    def parent_gone(self) -> bool:
        """True once the sweep is gone, or this worker got a SIGTERM: the cell then stops."""
        return self.terminate.is_set() or (self.conn is not None and (self.broken or os.getppid() != self.ppid))


def _wait_for_lock(cell_dir: Path, report: Reporter) -> None:
    t0 = time.time()
    while locking.is_locked(cell_dir) and time.time() - t0 < LOCK_WAIT_S:
        holder = (cell_dir / locking.LOCK).read_text().strip() or "?"
        report.send("progress", {"phase": f"waiting for pid {holder} to release the run"})
        time.sleep(0.25)


def train_and_evaluate(spec: dict, report: Reporter, log) -> dict:
    """Train (or resume) the cell of ``spec`` (what the sweep sends), evaluate it, write result.json."""
    from .grid import cell_hash
    from .rundir import TrainOptions, new_config
    from .train import run_training

    t0 = time.time()
    cell_dir, evaluation = Path(spec["dir"]), spec["evaluation"]
    done = read_result(cell_dir, spec["hash"])
    if done is not None:
        return done
    cfg = new_config(TrainOptions(**spec["options"]))
    if cell_hash(cfg, evaluation)[0] != spec["hash"]:
        raise Cobot7ValueError(
            f"{cell_dir}: the cell's config changed since the sweep resolved it (an edited "
            "hyperparameter file?); run the sweep again"
        )
    _wait_for_lock(cell_dir, report)
    evals = CheckpointEvals(cell_dir, cfg, evaluation)
    target = int(cfg["n_timesteps"])
    argv, sys.argv = sys.argv, list(spec["argv"])  # what the run's config.yaml records as its command
    stop = threading.Event()
    try:
        run_training(
            TrainOptions(
                **spec["options"],
                out=cell_dir,
                resume=True,
                progress_bar=False,
                log=log,
                callbacks=[_callback(report, evals, target, stop)],
                stop=stop,
                signals=(signal.SIGINT,),  # the sweep's stops; a SIGTERM only sets stop (run_cell)
            )
        )
    finally:
        sys.argv = argv
    meta = runs.read_meta(cell_dir)
    steps = int(meta["steps"])
    report.send("progress", {"steps": steps, "target": target, "rate": 0.0, "phase": "evaluating"})
    evals.evaluate_pending(below=steps)
    final = evaluate_model(cfg, evaluation, cell_dir / runs.MODEL, cell_dir / runs.VECNORMALIZE)
    report.send("progress", {"phase": "evaluating on every engine"})
    engines = evaluate_engines(cfg, evaluation, cell_dir / runs.MODEL, cell_dir / runs.VECNORMALIZE)
    in_training = sum(r["eval_s"] for r in evals.records if r.get("during_training"))
    wall = float(meta.get("wall_time_s", 0.0))
    config = runs._plain({k: v for k, v in cfg.items() if k != "command"})  # the resolved config
    if config.get("config_file"):  # relative to the sweep directory, SWEEP/cells/NAME/../..
        config["config_file"] = runs.relative_path(config["config_file"], cell_dir.parent.parent)
    result = {
        "hash": spec["hash"],
        "name": cell_dir.name,
        "params": runs.portable_params(spec["params"], cell_dir.parent.parent),
        "config": config,
        "evaluation": {**evaluation, "env_id": cfg["env_id"], "env_kwargs": eval_env_kwargs(cfg)},
        "final": {"steps": steps, "episodes": final["episodes"], "mean": final["mean"]},
        "checkpoints": [{"steps": r["steps"], "episodes": r["episodes"], "mean": r["mean"]} for r in evals.records],
        **(
            {"engines": [{k: r[k] for k in ("engine", "plant", "episodes", "mean")} for r in engines]}
            if engines
            else {}
        ),
        "train": {
            "steps": steps,
            "wall_time_s": wall,
            "segments": [{k: s.get(k) for k in ("start_step", "end_step", "status")} for s in meta.get("segments", [])],
        },
        "time": {
            "train_s": wall - in_training,
            "eval_s": final["eval_s"] + sum(r["eval_s"] for r in evals.records + engines),
            "worker_s": time.time() - t0,
        },
        "finished": runs.now(),
    }
    runs.write_json(cell_dir / RESULT, result)
    return result


def summary(result: dict) -> dict:
    """The few numbers of a result the manifest shows."""
    mean = result["final"]["mean"]
    return {
        "success": mean["success"],
        "pos_err_rms_m": mean["pos_err_rms_m"],
        "pos_err_final_m": mean["pos_err_final_m"],
        "train_s": result["time"]["train_s"],
        "eval_s": result["time"]["eval_s"],
    }


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if isinstance(exc, Cobot7Error) else f"{type(exc).__name__}: {text} (traceback in {LOG})"


def run_logged(spec: dict, report, logfile) -> tuple[int, tuple]:
    """Train and evaluate the cell of ``spec``, its output in ``logfile``: (exit code, outcome),
    the outcome ``("done", summary)``, ``("interrupted", None)`` or ``("failed", one line)``."""
    try:
        print(f"--- {runs.now()} worker pid {os.getpid()}: cell {Path(spec['dir']).name}", file=logfile)
        result = train_and_evaluate(spec, report, lambda *a: print(*a, file=logfile))
        return 0, ("done", summary(result))
    except KeyboardInterrupt as stop:  # the sweep's stop (TrainingInterrupted: a checkpoint was taken)
        print(f"interrupted: {stop}", file=logfile)
        return 0, ("interrupted", None)
    except BaseException as exc:  # noqa: BLE001  (whatever ends the cell is reported to the sweep)
        traceback.print_exc(file=logfile)
        return 1, ("failed", _one_line(exc))
    finally:
        logfile.flush()


def open_log(spec: dict):
    """The cell's train.log, appended to, line-buffered."""
    return open(Path(spec["dir"]) / LOG, "a", buffering=1)


def run_cell(spec: dict, conn) -> None:
    """The local worker process's target: one cell (:func:`run_logged`), its outcome sent to the
    sweep, then exit (0 done or interrupted, 1 failed)."""
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)  # out of the terminal's process group: the sweep passes Ctrl-C on, once
    report = Reporter(conn)
    # a SIGTERM to this worker itself (systemctl stop's, to every process of the service): a
    # checkpoint at the next boundary, as the sweep's first SIGINT asks; never a stop at once
    signal.signal(signal.SIGTERM, lambda signum, frame: report.terminate.set())
    import torch

    torch.set_num_threads(1)
    logfile = open_log(spec)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(logfile.fileno(), 1)
    os.dup2(logfile.fileno(), 2)
    code, outcome = run_logged(spec, report, logfile)
    report.send(*outcome)
    sys.exit(code)
