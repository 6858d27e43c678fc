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
naming it and the ``--resume`` command, exit 130); a second Ctrl-C stops at once. SIGTERM does the
same (segment ``terminated``, exit 143). ``--resume`` starts from the newest checkpoint that
verifies (:mod:`cobot7_agents.integrity`), and says so on stderr when that is not latest.json's. One process at a
time trains a run directory (an OS file lock, released however the process ends); what a killed
process left is cleaned up by the next start, and ``meta.json`` keeps every segment.

All training runs in this process (``DummyVecEnv``; ``torch.set_num_threads(1)``): the machine this
was made on has two cores, and the env steps are cheap next to the gradient updates.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from cobot7_env.errors import ENVIRONMENT_ERRNOS, Cobot7ValueError, unwritable_path

from . import config as cfgmod
from . import curves, integrity, locking, runs
from .loading import legacy_module_names, load_model, load_vecnormalize
from .rundir import PreparedRun, TrainOptions, discard_unstarted, prepare_run_dir, resume_command
from .vecenv import build_vec_env, normalize_kwargs


def train(algo: str, env_id: str, **options) -> Path:
    """Train (or resume) one run; returns its directory. ``options``: :class:`TrainOptions`' fields."""
    return run_training(TrainOptions(algo, env_id, **options))


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped a run (a KeyboardInterrupt, so callers that do not catch it stop
    as on any Ctrl-C). ``str()`` is the one line ``cobot7 train`` prints: the checkpoint and the
    command that continues from it. ``run_dir``; ``checkpoint``: its
    :func:`cobot7_agents.runs.latest_checkpoint` record, or None when the run had none (a new run is
    then removed); ``signum``: the signal that asked first; ``exit_code``: 128 + it (130, 143)."""

    def __init__(self, message: str, run_dir: Path | None, checkpoint: dict | None, signum: int = signal.SIGINT):
        super().__init__(message)
        self.message, self.run_dir, self.checkpoint, self.signum = message, run_dir, checkpoint, int(signum)
        self.exit_code = 128 + self.signum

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
    with _signals_stop(opts.signals) as stopper:
        prepared = prepare_run_dir(opts)
        try:
            return _run_locked(opts, prepared, stopper)
        finally:
            prepared.lock.release()


def _run_locked(opts: TrainOptions, prepared: PreparedRun, stopper: _Stopper) -> Path:
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.logger import Logger

    from .checkpoints import RunCheckpointCallback

    cfg, run_dir, created = prepared.cfg, prepared.run_dir, prepared.created
    found = _resume_point(run_dir) if opts.resume and not created else integrity.Scan()
    ck = found.chosen
    removed = locking.remove_stale_files(run_dir, found)
    if removed:
        opts.log(f"removed {len(removed)} file(s) an interrupted process left in {run_dir}")
    target = int(cfg["n_timesteps"])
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
    stopper.ckpt = ckpt
    status: str | None = "failed"
    t0 = time.time()
    try:  # the env's simulators are freed however the run ends (Ctrl-C included)
        try:
            if stopper.signum:  # a signal while the run was being set up: stop before training
                ckpt.stopped = ck or {}
            elif target > start:
                if not opts.tensorboard:  # else SB3 makes an empty SB3-<time> folder in the temp dir
                    model.set_logger(Logger(folder=None, output_formats=[]))
                model.learn(
                    total_timesteps=target - start,
                    reset_num_timesteps=False,
                    tb_log_name="run",
                    callback=CallbackList([ckpt] + list(opts.callbacks or [])),
                    progress_bar=opts.progress_bar,
                )
        except KeyboardInterrupt:  # a second Ctrl-C (or one outside the main thread's handler)
            status = stopper.status
            raise _interrupted(opts, cfg, run_dir, prepared, stopper.signum or signal.SIGINT) from None
        except OSError as exc:  # a full disk under SB3's own writers (monitor, progress): no file named
            if exc.filename is None and exc.errno in ENVIRONMENT_ERRNOS:
                raise unwritable_path(run_dir, exc, "--out") from exc
            raise
        if ckpt.stopped is not None:
            status = stopper.status
            raise _interrupted(opts, cfg, run_dir, prepared, stopper.signum or signal.SIGINT)
        if model.num_timesteps > (ck["steps"] if ck else 0):
            ckpt.save(draw_curve=False)  # so that a later --resume --steps M extends the run; _finish draws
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


class _Stopper:
    """What the signals of :func:`_signals_stop` set: the first one's number, and the checkpoint
    callback it asks for a stop (once there is one)."""

    def __init__(self, handled: list):
        self.handled, self.signum = handled, 0
        self.ckpt: Any = None  # the RunCheckpointCallback, once made

    @property
    def status(self) -> str:
        """The segment's status: ``terminated`` by SIGTERM, else ``interrupted``."""
        return "terminated" if self.signum == signal.SIGTERM else "interrupted"

    def first(self, signum, frame) -> None:  # nothing but flags here: printing can hit a reentrant write
        self.signum = self.signum or int(signum)
        if self.ckpt is not None:
            self.ckpt.request_stop(signal.Signals(signum).name if signum != signal.SIGINT else "Ctrl-C")
        for sig in self.handled:
            signal.signal(sig, self.again)

    def again(self, signum, frame) -> None:
        raise KeyboardInterrupt


@contextlib.contextmanager
def _signals_stop(signals) -> Iterator[_Stopper]:
    """While the block runs (main thread only): the first of ``signals`` (SIGINT, SIGTERM) asks
    for a checkpoint and a stop at the next boundary (before training starts: no training), a
    second raises KeyboardInterrupt."""
    import threading

    main = threading.current_thread() is threading.main_thread()
    stopper = _Stopper([signal.Signals(s) for s in signals] if main else [])
    previous = {sig: signal.signal(sig, stopper.first) for sig in stopper.handled}
    try:
        yield stopper
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _resume_point(run_dir: Path) -> integrity.Scan:
    """The scan of ``run_dir``'s checkpoints (``chosen``: the newest that verifies, or None where
    it has none: :mod:`cobot7_agents.integrity`); one line on stderr when that is not what
    latest.json named, and latest.json rewritten to name it. Where checkpoints exist and none
    verifies, a Cobot7ValueError (and nothing changed)."""
    found = integrity.scan(run_dir)
    line = integrity.describe(run_dir, found)
    if found.verified_none:
        raise Cobot7ValueError(
            f"{line}; nothing was changed: restore the checkpoints, or move {run_dir / runs.CHECKPOINTS} "
            "away to train from step 0"
        )
    if line:
        print(line, file=sys.stderr)
    if found.chosen is not None and found.latest is not None:
        runs.write_json(run_dir / runs.CHECKPOINTS / runs.LATEST, found.stored)
    return found


def _interrupted(
    opts: TrainOptions, cfg: dict, run_dir: Path, prepared: PreparedRun, signum: int
) -> TrainingInterrupted:
    ck = runs.latest_checkpoint(run_dir)
    what = "terminated" if signum == signal.SIGTERM else "interrupted"
    if ck is None and prepared.created:
        return TrainingInterrupted(
            f"{what} before the first checkpoint; the new run was removed (nothing to resume)", run_dir, None, signum
        )
    cmd = resume_command(cfg, run_dir, int(cfg["n_timesteps"]))
    if ck is None:
        return TrainingInterrupted(
            f"{what} before the first checkpoint of {run_dir}; continue (from step 0) with: {cmd}",
            run_dir,
            None,
            signum,
        )
    return TrainingInterrupted(
        f"{what}; checkpoint at {ck['steps']} steps: {ck['model']}; continue with: {cmd}", run_dir, ck, signum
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
        if "replay_buffer" in ck:  # saved where the model has one (RunCheckpointCallback): off-policy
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
