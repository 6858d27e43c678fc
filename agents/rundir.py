"""The request side of ``cobot7 train``: its options (:class:`TrainOptions`, checked before anything
is written), the resolved config of a new run (:func:`new_config`, what its config.yaml holds), and
the run directory it trains into (:func:`prepare_run_dir`: a new run's config.yaml and meta.json, or
a resumed run's own config, with the directory locked; :func:`discard_unstarted`, which removes
what a new run that failed before its first checkpoint wrote; :func:`resume_command`).

The model side (building or resuming the model, learning, checkpoints, Ctrl-C) is
:mod:`cobot7_agents.train`; the run directory's files are :mod:`cobot7_agents.runs`.
"""

from __future__ import annotations

import dataclasses
import shutil
import signal
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NamedTuple

from cobot7_env.errors import Cobot7ValueError

from . import ALGOS, bounds, locking, runs
from . import config as cfgmod
from . import engines as engmod
from .envids import check_env, env_traits
from .loading import check_model_zip
from .vecenv import apply_vec, check_vec, check_vec_threads

#: The off-policy algorithms: those whose actor --init-actor can start.
OFF_POLICY = ("sac", "td3", "tqc", "crossq")


@dataclasses.dataclass
class TrainOptions:
    """One training request (the options of ``cobot7 train``).

    Attributes:
        algo: one of cobot7_agents.ALGOS.  env_id: a cobot7 ID.  control: overrides the config's mode.
        steps: total env steps (default: the config's ``n_timesteps``); on resume, the new total.
        seed: the run's seed.  out: run directory (default :func:`cobot7_agents.runs.default_run_dir`).
        resume: continue from the newest checkpoint in ``out`` (its config.yaml wins).
        tensorboard: log to ``<out>/tb``.  config: a hyperparameter YAML (default: the shipped one).
        hyperparams, env_kwargs: merged over the config entry.  mismatch: train on config.MISMATCH.
        randomize: draw the plant per reset from config.RANDOMIZE's ranges (env_kwargs' own keys win).
        progress_bar: SB3's progress bar.  checkpoint_freq: env steps between checkpoints
        (default: the config's).  init_actor: a model.zip (e.g. ``cobot7 bc``'s) whose actor
        weights start this run's actor.  callbacks: extra SB3 callbacks (the tests use one to
        interrupt a run).  log: where the progress lines go.  stop: an object with ``is_set()``
        (a ``threading.Event``); once set, the run stops as on Ctrl-C (a checkpoint first).
        signals: the signals that stop the run as Ctrl-C does, in the main thread (a sweep's worker
        takes only SIGINT, the sweep's: :mod:`cobot7_agents.cell`).
        engines: train on these engines at once, one env each (:mod:`cobot7_agents.engines`).
        vec: the vector env, "dummy" (SB3's DummyVecEnv) or "native"
        (:class:`cobot7_agents.nativevec.NativeVecEnv`, the same bits: a run may resume on either);
        None: a resumed run's own (its config.yaml's), a new run's dummy.  vec_threads: the native
        env's threads (None: the config's, else ``vecenv.DEFAULT_VEC_THREADS``); both recorded in
        config.yaml (:func:`cobot7_agents.vecenv.apply_vec`).
    """

    algo: str
    env_id: str
    control: str | None = None
    steps: int | None = None
    seed: int = 0
    out: str | Path | None = None
    resume: bool = False
    tensorboard: bool = False
    config: str | Path | None = None
    hyperparams: dict | None = None
    env_kwargs: dict | None = None
    mismatch: bool = False
    randomize: bool = False
    progress_bar: bool = True
    checkpoint_freq: int | None = None
    init_actor: str | Path | None = None
    callbacks: list | None = None
    log: Callable = print
    stop: Any = None
    signals: tuple = (signal.SIGINT, signal.SIGTERM)
    engines: tuple | None = None
    vec: str | None = None
    vec_threads: int | None = None

    def check(self) -> None:
        """Raise the user error of a bad option before anything is built or written."""
        cfgmod.check_algo(self.algo, ALGOS)
        check_env(self.env_id)
        if self.engines is not None:
            self.engines = engmod.check_train_engines(self.engines)
        if self.vec is not None:
            check_vec(self.vec, self.engines)
        self.vec_threads = check_vec_threads(self.vec_threads)
        bounds.check_seed("--seed", self.seed)
        for name in ("steps", "checkpoint_freq"):
            value = getattr(self, name)
            if value is not None and not int(value) > 0:
                raise Cobot7ValueError(f"--{name.replace('_', '-')}: expected a number of env steps > 0, got {value!r}")
        if self.init_actor and self.algo not in OFF_POLICY:
            raise Cobot7ValueError(
                f"--init-actor: expected --algo {' or '.join(OFF_POLICY)} (an actor to start), got {self.algo!r}"
            )
        if self.init_actor and not Path(self.init_actor).is_file():
            raise runs.missing_path("--init-actor", self.init_actor, "no such model file (a run's model.zip)")
        if self.init_actor:
            check_model_zip("--init-actor", self.init_actor)  # a truncated or garbled zip: now, not after setup


class PreparedRun(NamedTuple):
    """What :func:`prepare_run_dir` returns: the resolved config, the run directory, the topmost
    directory this call made (or None), the run's lock (held), and whether this call wrote the
    run's config.yaml and meta.json (a new run, which a failure before its first checkpoint removes)."""

    cfg: dict
    run_dir: Path
    fresh_dir: Path | None
    lock: locking.RunLock
    created: bool


def prepare_run_dir(opts: TrainOptions) -> PreparedRun:
    """The resolved config and the locked run directory (:class:`PreparedRun`): a resumed run's own
    config.yaml, or a new run's, checked and written with a fresh meta.json."""
    cfg: dict | None = None
    if opts.out:
        run_dir = Path(opts.out)
    else:
        cfg = new_config(opts)
        run_dir = runs.default_run_dir(
            opts.algo,
            opts.env_id,
            cfg["env_kwargs"]["control"],
            opts.seed,
            opts.mismatch,
            engines=opts.engines,
            randomize=opts.randomize,
        )
    if opts.resume and (run_dir / runs.CONFIG).exists():
        locking.check_writable("--out", run_dir)
        lock = locking.RunLock(run_dir)
        try:
            return PreparedRun(_resumed_config(opts, run_dir), run_dir, None, lock, False)
        except BaseException:
            lock.release()
            raise
    cfg = cfg or new_config(opts)
    if (run_dir / runs.CONFIG).exists():
        raise runs.occupied_path("--out", run_dir, "already holds a run: pass --resume to continue it or another --out")
    fresh_dir = next((d for d in reversed([run_dir, *run_dir.parents]) if not d.exists()), None)
    locking.check_writable("--out", run_dir)
    lock = locking.RunLock(run_dir)
    if (run_dir / runs.CONFIG).exists():  # another process made it meanwhile
        lock.release()
        raise runs.occupied_path("--out", run_dir, "already holds a run: pass --resume to continue it or another --out")
    if opts.resume:
        opts.log(f"--resume: {run_dir} holds no run yet; starting a new one")
    try:
        runs.write_yaml(run_dir / runs.CONFIG, cfg)
        runs.write_json(
            run_dir / runs.META,
            {
                **runs.provenance(),
                "algo": opts.algo,
                "env_id": opts.env_id,
                "steps": 0,
                "target_steps": cfg["n_timesteps"],
                "wall_time_s": 0.0,
                "finished": False,
                "machine": runs.machine(),
                "created": runs.now(),
                "segments": [],
            },
        )
    except BaseException:  # a full disk while writing them: nothing of the run stays
        lock.release()
        discard_unstarted(run_dir, fresh_dir)
        raise
    return PreparedRun(cfg, run_dir, fresh_dir, lock, True)


def new_config(opts: TrainOptions) -> dict:
    """The resolved and checked config of a new run (what its config.yaml holds)."""
    extra_env: dict = dict(cfgmod.MISMATCH) if opts.mismatch else {}
    own = dict(opts.env_kwargs or {})
    if opts.randomize:  # the preset's ranges, a randomize of the user's own key by key over them
        preset = {k: list(v) for k, v in cfgmod.RANDOMIZE.items()}
        if isinstance(own.get("randomize"), Mapping):
            own["randomize"] = {**preset, **own["randomize"]}
        extra_env["randomize"] = preset
    extra_env.update(own)
    cfg = cfgmod.resolve(opts.algo, opts.env_id, opts.control, opts.config, opts.hyperparams, extra_env)
    if opts.steps is not None:
        cfg["n_timesteps"] = int(opts.steps)
    if opts.checkpoint_freq is not None:
        cfg["checkpoint_freq"] = int(opts.checkpoint_freq)
    if opts.engines is not None:
        engmod.apply_train_engines(cfg, engmod.check_train_engines(opts.engines), opts.hyperparams)
    cfgmod.require(cfg, ("n_timesteps",), "; pass --steps")
    cfgmod.algo_kwargs(cfg, None)  # every key and name checked, before the run directory is made
    env_traits(opts.env_id, cfg["env_kwargs"])  # every env kwarg's value too: the env is made (not reset)
    cfg["seed"] = int(opts.seed)
    cfg["mismatch"] = bool(opts.mismatch)
    if opts.randomize:  # only when on: the configs (and sweep cell hashes) without it are as before
        cfg["randomize"] = True
    cfg["command"] = " ".join(sys.argv)
    apply_vec(cfg, opts.vec, opts.vec_threads)
    if opts.init_actor:
        cfg["init_actor"] = str(opts.init_actor)
    return cfg


def _resumed_config(opts: TrainOptions, run_dir: Path) -> dict:
    cfg = runs.read_run_config(run_dir)
    if cfg["algo"] != opts.algo or cfg["env_id"] != opts.env_id:
        raise Cobot7ValueError(
            f"--resume --out {run_dir}: expected a {opts.algo} run on {opts.env_id}, "
            f"found a {cfg['algo']} run on {cfg['env_id']}"
        )
    if opts.engines is not None and list(opts.engines) != cfg.get("engines"):
        raise Cobot7ValueError(
            f"--resume --out {run_dir} --engines {' '.join(opts.engines)}: the run trains on "
            f"{' '.join(cfg.get('engines') or [cfg['env_kwargs'].get('plant', engmod.DEFAULT_ENGINE)])}; "
            "expected its own engines (or no --engines)"
        )
    if opts.randomize and not cfg.get("randomize"):
        raise Cobot7ValueError(
            f"--resume --out {run_dir} --randomize: the run trains on a fixed plant; expected no --randomize"
        )
    if opts.steps is not None:
        cfg["n_timesteps"] = int(opts.steps)
    apply_vec(cfg, opts.vec, opts.vec_threads)  # the run's own unless the command line says otherwise
    return cfg


def resume_command(cfg: dict, run_dir: Path, target: int) -> str:
    """The ``cobot7 train`` command line that continues the run in ``run_dir`` to ``target`` steps."""
    import shlex

    cmd = f"cobot7 train --algo {cfg['algo']} --env {cfg['env_id']} --out {shlex.quote(str(run_dir))} --resume"
    saved = runs.read_yaml(run_dir / runs.CONFIG).get("n_timesteps")
    return cmd + ("" if saved is not None and int(saved) == int(target) else f" --steps {int(target)}")


def discard_unstarted(run_dir: Path, fresh_dir: Path | None) -> None:
    """A run that failed before its first step leaves nothing behind (so the same --out works
    again): the directories this call made (``fresh_dir``, the topmost), else only the files it
    wrote in ``run_dir``."""
    if fresh_dir is not None:
        shutil.rmtree(fresh_dir, ignore_errors=True)
        return
    for name in (runs.MONITOR_DIR, runs.CHECKPOINTS, "tb"):
        shutil.rmtree(run_dir / name, ignore_errors=True)
    for name in (runs.CONFIG, runs.META, locking.LOCK, runs.LEARNING_CURVE, runs.MODEL, runs.VECNORMALIZE):
        (run_dir / name).unlink(missing_ok=True)
