"""``cobot7 train``: SAC, TD3 or PPO (stable-baselines3) on a cobot7 environment, into a run directory.

The hyperparameters come from ``agents/configs/<algo>_<task>.yaml`` (:mod:`cobot7_agents.config`);
the options, the resolved config and the run directory's preparation are in
:mod:`cobot7_agents.rundir`; the run directory's layout is described in :mod:`cobot7_agents.runs`.
Checkpoints after every ``checkpoint_freq`` env steps (:mod:`cobot7_agents.checkpoints`; on the
first episode boundary after each interval for SAC and TD3) hold the model, the replay buffer
(off-policy), the VecNormalize statistics and the random states, so ``resume=True`` continues from
the newest one with the step counter, the optimiser state, the entropy coefficient, the replay
buffer, the normalisation and the random streams intact: a SAC or TD3 run resumed from a checkpoint
equals the uninterrupted run with the same seed. The monitor files are cut back to the checkpoint's
step, so the learning curve has no duplicated stretch.

Ctrl-C finishes the current episode, takes a checkpoint and stops (``cobot7 train`` prints one line
naming it and the ``--resume`` command, exit 130); a second Ctrl-C stops at once. One process at a
time trains a run directory (an OS file lock, released however the process ends); what a killed
process left is cleaned up by the next start, and ``meta.json`` keeps every segment.

All training runs in this process (``DummyVecEnv``; ``torch.set_num_threads(1)``): the machine this
was made on has two cores, and the env steps are cheap next to the gradient updates.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path

from cobot7_env.errors import Cobot7ValueError

from . import config as cfgmod
from . import curves, locking, runs
from .loading import legacy_module_names, load_model, load_vecnormalize
from .rundir import OFF_POLICY, PreparedRun, TrainOptions, discard_unstarted, prepare_run_dir, resume_command
from .vecenv import build_vec_env, normalize_kwargs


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
            discard_unstarted(run_dir, prepared.fresh_dir)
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
            discard_unstarted(run_dir, fresh_dir)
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
