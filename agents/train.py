"""``cobot7 train``: SAC, TD3 or PPO (stable-baselines3) on a cobot7 environment, into a run directory.

The hyperparameters come from ``agents/configs/<algo>_<task>.yaml`` (:mod:`cobot7_agents.config`);
the run directory's layout is described in :mod:`cobot7_agents.runs`. Checkpoints after every
``checkpoint_freq`` env steps (:mod:`cobot7_agents.checkpoints`; on the first episode boundary
after each interval for SAC and TD3) hold the model, the replay buffer (off-policy), the
VecNormalize statistics and the random states, so ``resume=True`` continues from the newest one
with the step counter, the optimiser state, the entropy coefficient, the replay buffer, the
normalisation and the random streams intact: a SAC or TD3 run resumed from a checkpoint equals the
uninterrupted run with the same seed. The monitor files are cut back to the checkpoint's step, so
the learning curve has no duplicated stretch.

Ctrl-C finishes the current episode, takes a checkpoint and stops (``cobot7 train`` prints one line
naming it and the ``--resume`` command, exit 130); a second Ctrl-C stops at once. One process at a
time trains a run directory (an OS file lock, released however the process ends); what a killed
process left is cleaned up by the next start, and ``meta.json`` keeps every segment.

All training runs in this process (``DummyVecEnv``; ``torch.set_num_threads(1)``): the machine this
was made on has two cores, and the env steps are cheap next to the gradient updates.
"""

from __future__ import annotations

import contextlib
import dataclasses
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

from cobot7_env.errors import Cobot7ValueError

from . import ALGOS, curves, locking, runs
from . import config as cfgmod
from .envids import check_env
from .loading import legacy_module_names, load_model, load_vecnormalize
from .vecenv import build_vec_env, normalize_kwargs

OFF_POLICY = ("sac", "td3")


@dataclasses.dataclass
class TrainOptions:
    """One training request (the options of ``cobot7 train``).

    Attributes:
        algo: "sac", "td3" or "ppo".  env_id: a cobot7 ID.  control: overrides the config's mode.
        steps: total env steps (default: the config's ``n_timesteps``); on resume, the new total.
        seed: the run's seed.  out: run directory (default :func:`cobot7_agents.runs.default_run_dir`).
        resume: continue from the newest checkpoint in ``out`` (its config.yaml wins).
        tensorboard: log to ``<out>/tb``.  config: a hyperparameter YAML (default: the shipped one).
        hyperparams, env_kwargs: merged over the config entry.  mismatch: train on config.MISMATCH.
        progress_bar: SB3's progress bar.  checkpoint_freq: env steps between checkpoints
        (default: the config's).  init_actor: a model.zip (e.g. ``cobot7 bc``'s) whose actor
        weights start this run's actor.  callbacks: extra SB3 callbacks (the tests use one to
        interrupt a run).  log: where the progress lines go.  stop: an object with ``is_set()``
        (a ``threading.Event``); once set, the run stops as on Ctrl-C (a checkpoint first).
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
    progress_bar: bool = True
    checkpoint_freq: int | None = None
    init_actor: str | Path | None = None
    callbacks: list | None = None
    log: Callable = print
    stop: Any = None

    def check(self) -> None:
        """Raise the user error of a bad option before anything is built or written."""
        cfgmod.check_algo(self.algo, ALGOS)
        check_env(self.env_id)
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


def train(algo: str, env_id: str, **options) -> Path:
    """Train (or resume) one run; returns its directory. ``options``: :class:`TrainOptions`' fields."""
    return run_training(TrainOptions(algo, env_id, **options))


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run (a KeyboardInterrupt, so callers that do not catch it stop as on any
    Ctrl-C). ``str()`` is the one line ``cobot7 train`` prints: the checkpoint and the command that
    continues from it. ``run_dir``; ``checkpoint``: its :func:`cobot7_agents.runs.latest_checkpoint`
    record, or None when the run had none (a new run is then removed)."""

    def __init__(self, message: str, run_dir: Path, checkpoint: dict | None):
        super().__init__(message)
        self.message, self.run_dir, self.checkpoint = message, run_dir, checkpoint

    def __str__(self) -> str:
        return self.message


class PreparedRun(NamedTuple):
    """What :func:`prepare_run_dir` returns: the resolved config, the run directory, the topmost
    directory this call made (or None), the run's lock (held), and whether this call wrote the
    run's config.yaml and meta.json (a new run, which a failure before its first checkpoint removes)."""

    cfg: dict
    run_dir: Path
    fresh_dir: Path | None
    lock: locking.RunLock
    created: bool


def run_training(opts: TrainOptions) -> Path:
    """Train (or resume) the run ``opts`` asks for (see the module docstring); returns its directory.

    The run directory is locked (:class:`cobot7_agents.locking.RunLock`) while this runs. Ctrl-C (in
    the main thread) finishes the current episode, takes a checkpoint and raises
    :class:`TrainingInterrupted`; a second Ctrl-C raises it at once. A new run that fails or is
    stopped before its first checkpoint leaves nothing behind.
    """
    import torch

    torch.set_num_threads(1)
    opts.check()
    prepared = prepare_run_dir(opts)
    try:
        return _run_locked(opts, prepared)
    finally:
        prepared.lock.release()


def _run_locked(opts: TrainOptions, prepared: PreparedRun) -> Path:
    from stable_baselines3.common.callbacks import CallbackList

    from .checkpoints import RunCheckpointCallback

    cfg, run_dir, created = prepared.cfg, prepared.run_dir, prepared.created
    removed = locking.remove_stale_files(run_dir)
    if removed:
        opts.log(f"removed {len(removed)} file(s) an interrupted process left in {run_dir}")
    target = int(cfg["n_timesteps"])
    ck = runs.latest_checkpoint(run_dir) if opts.resume else None
    if ck is not None and ck["steps"] >= target and (run_dir / runs.MODEL).exists():
        opts.log(f"{run_dir} already has {ck['steps']} >= {target} steps; nothing to do")
        return run_dir
    if not created:
        runs.update_meta(run_dir, finished=False, target_steps=target)
    if ck is not None:
        model = _resume_model(cfg, run_dir, ck, opts)
    else:
        if not created:
            opts.log(f"--resume: {run_dir} has no checkpoint yet; training from step 0")
        model = _new_model(cfg, run_dir, prepared.fresh_dir if created else None, opts, discard=created)
    start = int(model.num_timesteps)
    segment = runs.start_segment(run_dir, start)
    ckpt = RunCheckpointCallback(
        run_dir,
        int(cfg["checkpoint_freq"]),
        ck["wall_time_s"] if ck else 0.0,
        opts.log,
        segment=segment,
        stop=opts.stop,
    )
    status: str | None = "failed"
    t0 = time.time()
    try:  # the env's simulators are freed however the run ends (Ctrl-C included)
        try:
            with _ctrl_c_stops(ckpt):
                if target > start:
                    model.learn(
                        total_timesteps=target - start,
                        reset_num_timesteps=False,
                        tb_log_name="run",
                        callback=CallbackList([ckpt] + list(opts.callbacks or [])),
                        progress_bar=opts.progress_bar,
                    )
        except KeyboardInterrupt:  # a second Ctrl-C (or one outside the main thread's handler)
            status = "interrupted"
            raise _interrupted(opts, cfg, run_dir, prepared) from None
        if ckpt.stopped is not None:
            status = "interrupted"
            raise _interrupted(opts, cfg, run_dir, prepared)
        if model.num_timesteps > (ck["steps"] if ck else 0):
            ckpt.save()  # so that a later --resume --steps M extends the run
        _finish(model, run_dir, ckpt.wall(), opts.log)
        status = "finished"
    except BaseException:
        if created and runs.latest_checkpoint(run_dir) is None:
            model.get_env().close()
            prepared.lock.release()
            _discard_unstarted(run_dir, prepared.fresh_dir)
            status = None
        raise
    finally:
        if status is not None:
            model.get_env().close()
            runs.update_segment(
                run_dir,
                segment,
                end_step=int(model.num_timesteps),
                wall_s=time.time() - t0,
                status=status,
                ended=runs.now(),
            )
    return run_dir


@contextlib.contextmanager
def _ctrl_c_stops(ckpt) -> Iterator[None]:
    """While the block runs (main thread only): the first SIGINT asks ``ckpt`` for a checkpoint
    and a stop at the next boundary; a second raises KeyboardInterrupt."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def first(signum, frame):  # nothing but flags here: printing in a handler can hit a reentrant write
        ckpt.request_stop()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    previous = signal.signal(signal.SIGINT, first)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def resume_command(cfg: dict, run_dir: Path, target: int) -> str:
    """The ``cobot7 train`` command line that continues the run in ``run_dir`` to ``target`` steps."""
    import shlex

    cmd = f"cobot7 train --algo {cfg['algo']} --env {cfg['env_id']} --out {shlex.quote(str(run_dir))} --resume"
    saved = runs.read_yaml(run_dir / runs.CONFIG).get("n_timesteps")
    return cmd + ("" if saved is not None and int(saved) == int(target) else f" --steps {int(target)}")


def _interrupted(opts: TrainOptions, cfg: dict, run_dir: Path, prepared: PreparedRun) -> TrainingInterrupted:
    ck = runs.latest_checkpoint(run_dir)
    if ck is None and prepared.created:
        return TrainingInterrupted(
            "interrupted before the first checkpoint; the new run was removed (nothing to resume)", run_dir, None
        )
    cmd = resume_command(cfg, run_dir, int(cfg["n_timesteps"]))
    if ck is None:
        return TrainingInterrupted(
            f"interrupted before the first checkpoint of {run_dir}; continue (from step 0) with: {cmd}", run_dir, None
        )
    return TrainingInterrupted(
        f"interrupted; checkpoint at {ck['steps']} steps: {ck['model']}; continue with: {cmd}", run_dir, ck
    )


def prepare_run_dir(opts: TrainOptions) -> PreparedRun:
    """The resolved config and the locked run directory (:class:`PreparedRun`): a resumed run's own
    config.yaml, or a new run's, checked and written with a fresh meta.json."""
    cfg: dict | None = None
    if opts.out:
        run_dir = Path(opts.out)
    else:
        cfg = new_config(opts)
        run_dir = runs.default_run_dir(opts.algo, opts.env_id, cfg["env_kwargs"]["control"], opts.seed, opts.mismatch)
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
    return PreparedRun(cfg, run_dir, fresh_dir, lock, True)


def new_config(opts: TrainOptions) -> dict:
    """The resolved and checked config of a new run (what its config.yaml holds)."""
    extra_env = dict(cfgmod.MISMATCH) if opts.mismatch else {}
    extra_env.update(opts.env_kwargs or {})
    cfg = cfgmod.resolve(opts.algo, opts.env_id, opts.control, opts.config, opts.hyperparams, extra_env)
    if opts.steps is not None:
        cfg["n_timesteps"] = int(opts.steps)
    if opts.checkpoint_freq is not None:
        cfg["checkpoint_freq"] = int(opts.checkpoint_freq)
    cfgmod.require(cfg, ("n_timesteps",), "; pass --steps")
    cfgmod.algo_kwargs(cfg, None)  # every key and name checked, before the run directory is made
    cfg["seed"] = int(opts.seed)
    cfg["mismatch"] = bool(opts.mismatch)
    cfg["command"] = " ".join(sys.argv)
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
    if opts.steps is not None:
        cfg["n_timesteps"] = int(opts.steps)
    return cfg


def _tensorboard_dir(run_dir: Path, opts: TrainOptions) -> str | None:
    return str(run_dir / "tb") if opts.tensorboard else None


def _new_model(cfg: dict, run_dir: Path, fresh_dir: Path | None, opts: TrainOptions, discard: bool = True):
    """A new model on a new env (its actor from ``--init-actor``); a failure removes the run
    (with ``discard``: a run this call created)."""
    from stable_baselines3.common.vec_env import VecNormalize

    norm = normalize_kwargs(cfg)
    env = None
    try:
        env = build_vec_env(cfg, run_dir)
        if norm is not None:
            env = VecNormalize(env, gamma=float(cfg.get("gamma", 0.99)), **norm)
        model = cfgmod.algo_class(opts.algo)(
            cfg["policy"],
            env,
            seed=int(cfg["seed"]),
            device="cpu",
            verbose=0,
            tensorboard_log=_tensorboard_dir(run_dir, opts),
            **cfgmod.algo_kwargs(cfg, env),
        )
        if opts.init_actor:
            _init_actor(model, Path(opts.init_actor), env)
    except BaseException:
        if env is not None:
            env.close()
        if discard:
            _discard_unstarted(run_dir, fresh_dir)
        raise
    opts.log(f"training {opts.algo} on {opts.env_id} ({cfg['env_kwargs']}) for {cfg['n_timesteps']} steps -> {run_dir}")
    return model


def _resume_model(cfg: dict, run_dir: Path, ck: dict, opts: TrainOptions):
    """The checkpoint ``ck``'s model, replay buffer, VecNormalize and random states, on an env whose
    monitor files are cut back to its step, reset into the episode the checkpoint's run was at."""
    from .checkpoints import load_rng_state, restore_env, set_rng_state

    env = build_vec_env(cfg, run_dir, resume_steps=ck["steps"])
    try:
        if normalize_kwargs(cfg) is not None:
            env = load_vecnormalize(ck["vecnormalize"], env, training=True)
        model = load_model(ck["model"], cfg["algo"], env=env, tensorboard_log=_tensorboard_dir(run_dir, opts))
        if cfg["algo"] in OFF_POLICY and "replay_buffer" in ck:
            with legacy_module_names():
                model.load_replay_buffer(str(ck["replay_buffer"]))
    except BaseException:
        env.close()
        raise
    if "rng" in ck:  # the random streams continue where the checkpoint left them (checkpoints module)
        state = load_rng_state(ck["rng"])
        set_rng_state(model, state)
        restore_env(model, state)
    else:  # a checkpoint from before the random states were saved: new streams, reproducibly
        model.set_random_seed(int(cfg["seed"]) + ck["steps"])
    opts.log(f"resuming {run_dir} from checkpoint at {ck['steps']} steps (target {cfg['n_timesteps']})")
    return model


def _finish(model, run_dir: Path, wall: float, log) -> None:
    """The final model.zip (and vecnormalize.pkl), meta.json finished, the learning curve."""
    with runs.atomic_path(run_dir / runs.MODEL) as tmp:
        model.save(tmp)
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        with runs.atomic_path(run_dir / runs.VECNORMALIZE) as tmp:
            vecnorm.save(tmp)
    runs.update_meta(run_dir, steps=int(model.num_timesteps), wall_time_s=wall, finished=True, finished_at=runs.now())
    curves.plot_learning_curve(run_dir)
    log(f"done: {model.num_timesteps} steps in {wall:.0f} s; " + curves.summary_line(run_dir))


def _discard_unstarted(run_dir: Path, fresh_dir: Path | None) -> None:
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


def _init_actor(model, path: Path, env) -> None:
    """Start ``model``'s actor from the actor in ``path`` (same spaces and net_arch), and its
    VecNormalize observation statistics from the file beside it, if both normalise."""
    from stable_baselines3.common.vec_env import VecNormalize

    src = load_model(path, type(model), inference=True)
    try:
        model.actor.load_state_dict(src.actor.state_dict())
    except RuntimeError as exc:  # torch's size-mismatch list: say which two policies differ
        raise Cobot7ValueError(
            f"--init-actor {path}: its actor does not fit this run's policy (net_arch "
            f"{src.policy_kwargs.get('net_arch')} vs {model.policy_kwargs.get('net_arch')}, features "
            f"extractor {src.actor.features_extractor.__class__.__name__} vs "
            f"{model.actor.features_extractor.__class__.__name__}); "
            "pass matching --hyperparams policy_kwargs..."
        ) from exc
    if hasattr(model, "actor_target"):
        model.actor_target.load_state_dict(src.actor.state_dict())
    stats = path.parent / runs.VECNORMALIZE
    vecnorm = model.get_vec_normalize_env()
    if stats.exists() and vecnorm is not None:
        vecnorm.obs_rms = load_vecnormalize(stats, env.venv if isinstance(env, VecNormalize) else env).obs_rms
