"""The native vector env: N arms of one ID, the ideal plant's physics of all of them in one C call.

``gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point")`` (every ID registers this
module's entry point) returns a :class:`NativeVectorEnv`: Gymnasium's ``SyncVectorEnv`` of N
``gym.make(ID, **kwargs)`` envs (so the same spaces, batched as ``batch_space`` does, the same infos,
a dict of arrays with ``_key`` masks, the same seeding, ``reset(seed=s)`` seeding env i with
``s + i``, and the same autoreset, ``AutoresetMode.NEXT_STEP`` unless ``autoreset_mode=`` says
otherwise) whose ``step`` first runs the physics of every arm on the ideal plant in one call,
``_c7.mode_ideal_step_many`` (csrc/_c7mode.c: the interpreter lock released, the arms split over
``num_threads`` threads, ``os.cpu_count()`` by default: c7pool.c's POSIX or Windows threads, or
serial in a build without them, ``_c7.POOL_THREADED``), then steps the envs as SyncVectorEnv does;
each env's step ends its arm's step (:meth:`Arm.stage <cobot7_env.envs.arm.Arm.stage>`) and builds
the observation, reward and info in Python, per arm. The results are the same bits as
SyncVectorEnv's of the same envs under the same seeds and actions. An arm on another plant (or one
whose step C declines) steps as it would in SyncVectorEnv (MuJoCo's own batched stepping gives the
same bits but was measured not to pay: BENCHMARKS.md, "MuJoCo's arms").

:func:`step_arms` is that first half on its own, for any list of envs (SB3's adapter,
``agents/nativevec.py``, uses it).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.vector.utils import iterate

from ..errors import Cobot7TypeError, Cobot7ValueError
from ..model._core import _c7
from .core import Cobot7Env

__all__ = ["NativeVectorEnv", "check_threads", "clear_stages", "default_threads", "step_arms"]

#: Most threads one call splits the arms over (c7pool.c's C7_POOL_MAX).
MAX_THREADS = 256


def default_threads() -> int:
    """The threads a vector env steps its arms over unless told: every core (``os.cpu_count()``)."""
    return min(os.cpu_count() or 1, MAX_THREADS)


def check_threads(num_threads) -> int:
    """``num_threads``: None (:func:`default_threads`) or an int in [1, MAX_THREADS]."""
    if num_threads is None:
        return default_threads()
    if isinstance(num_threads, bool) or not isinstance(num_threads, (int, np.integer)):
        raise Cobot7TypeError(
            f"num_threads: expected None or an int in [1, {MAX_THREADS}], got {num_threads!r} "
            f"({type(num_threads).__name__})"
        )
    if not 1 <= num_threads <= MAX_THREADS:
        raise Cobot7ValueError(f"num_threads: expected None or an int in [1, {MAX_THREADS}], got {num_threads!r}")
    return int(num_threads)


def step_arms(envs: Sequence[gym.Env], actions: np.ndarray | Sequence, num_threads: int) -> int:
    """Begin the step of each env under its action and run the ideal-plant physics of all of them
    in one C call; each env's own ``step(action)``, with the same action, must follow (it ends its
    arm's step, as if it had run it all). Every action is checked first (nothing changes on a bad
    one: the error is the env's own, naming the action). An env whose episode has ended is left out
    (its step raises as it always does), and so is an arm on a plant without the C step (its own
    step runs it all, as in SyncVectorEnv). Returns the arms whose physics ran in the call."""
    arms = []
    # one finiteness test of a float batch (the hot path); else each action's own check, which
    # names what is wrong
    checked = type(actions) is np.ndarray and actions.dtype.kind == "f" and bool(np.isfinite(actions).all())
    for env, action in zip(envs, actions, strict=True):
        base = env.unwrapped
        if isinstance(base, Cobot7Env) and base._ended is None:  # running: its step reaches set_action
            if not checked:
                base.robot._checked(action)
            # an arm whose plant has no C step (MuJoCo, PyBullet, the FMU) is not begun here: its
            # own step runs all of it, as in SyncVectorEnv (begun, it paid the action check twice)
            if hasattr(base.robot.plant, "mode_args"):
                arms.append((base.robot, action))
    jobs, staged = [], []
    for arm, action in arms:
        args = arm.stage(action)
        if args is not None:
            jobs.append(args)
            staged.append(arm)
    if jobs:
        for arm, (done, contacts) in zip(staged, _c7.mode_ideal_step_many(jobs, num_threads), strict=True):
            arm.staged(done, contacts)
    return len(jobs)


def clear_stages(envs: Sequence[gym.Env]) -> None:
    """Drop any arm's begun step (after a step that raised midway, e.g. on one env's error)."""
    for env in envs:
        base = env.unwrapped
        if isinstance(base, Cobot7Env):
            base.robot.unstage()


class NativeVectorEnv(SyncVectorEnv):
    """N envs of ``env_id`` (``gym.make(env_id, **env_kwargs)`` each) stepped as SyncVectorEnv
    steps them, their ideal-plant physics in one C call (the module docstring).

    Args:
        env_id: a registered cobot7 ID. num_envs: the number of envs, >= 1.
        num_threads: the threads the C call splits the arms over (None: ``os.cpu_count()``).
        autoreset_mode: Gymnasium's (``AutoresetMode`` or its value), NEXT_STEP by default; with
            DISABLED an ended env steps again after ``reset(options={"reset_mask": ...})``.
        copy: SyncVectorEnv's (return copies of the batched observations).
        env_kwargs: the envs' keyword arguments (``max_episode_steps`` included).
    """

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        num_threads: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        **env_kwargs,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise Cobot7ValueError(f"num_envs: expected an int >= 1, got {num_envs!r}")
        self.num_threads = check_threads(num_threads)
        names = tuple(m.value for m in AutoresetMode)
        if not isinstance(autoreset_mode, AutoresetMode) and autoreset_mode not in names:  # before any env
            raise Cobot7ValueError(
                f"autoreset_mode: expected an AutoresetMode or one of {names}, got {autoreset_mode!r}"
            )
        self.env_id = env_id
        fns = [lambda: gym.make(env_id, **env_kwargs) for _ in range(int(num_envs))]
        super().__init__(fns, copy=copy, autoreset_mode=autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}

    def step(self, actions):
        envs = self.envs
        acts = actions if isinstance(actions, np.ndarray) else list(iterate(self.action_space, actions))
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset_envs.any():
            keep = ~self._autoreset_envs  # an env due to reset is reset, not stepped
            envs = [env for env, k in zip(self.envs, keep) if k]
            acts = acts[keep] if isinstance(acts, np.ndarray) else [a for a, k in zip(acts, keep) if k]
        try:
            step_arms(envs, acts, self.num_threads)
            return super().step(actions)
        finally:
            clear_stages(self.envs)


def _entry(env_id: str):
    def make(num_envs: int = 1, **kwargs) -> NativeVectorEnv:
        return NativeVectorEnv(env_id, num_envs, **kwargs)

    make.__name__ = make.__qualname__ = "make_" + env_id.split("/")[1].split("-")[0].lower()
    make.__doc__ = f"``gym.make_vec({env_id!r}, N, vectorization_mode='vector_entry_point')``: a NativeVectorEnv."
    return make


make_trackcircle = _entry("cobot7/TrackCircle-v0")
make_trackline = _entry("cobot7/TrackLine-v0")
make_trackrandom = _entry("cobot7/TrackRandom-v0")
make_reach = _entry("cobot7/Reach-v0")
