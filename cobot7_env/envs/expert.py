"""The paper's controller as a policy for the cobot7 environments, and a recorder of its episodes.

``Expert(env).predict(observation, state=None, episode_start=None, deterministic=True)`` has
stable-baselines3's policy signature, so ``evaluate_policy`` and imitation tools take it as is:

- ``torque``: the computed torque of eq. (25) (nominal model, the gains of the env's controller)
  tracking the task's CLIK joint reference at the step's start, divided by tau_max (held over the step by the env);
- ``residual``: zeros (the env's own computed torque is the paper's controller);
- ``task``: the reference pose rate at the step's end plus feedback ``feedback_gain`` (1/s) on the
  current commanded-pose error, divided by the task-mode scales.

What it reads: the joint state from the observation (``tasks.features.joint_state_from_obs`` of the
Track observation or of Reach's ``observation``), so observation noise reaches the expert as it
reaches an agent; and from ``env.unwrapped`` only what is not observable: the task's reference, the
time ``robot.tick`` and, in task mode, the commanded pose of the env's CLIK (``robot.mode.eta_c``).
Each mode's action is its own (``robot.mode.expert_action``, :mod:`cobot7_env.envs.modes`), with the
gains of the controller object the env itself uses. It must therefore be bound to the very env
instance(s) it acts in: a gymnasium env (wrapped or not) or an SB3 ``DummyVecEnv`` of them, not a
``SubprocVecEnv``.

``record_expert_episodes`` writes expert episodes to one ``.npz`` file, atomically.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import Cobot7TypeError, Cobot7ValueError
from ..tasks.features import joint_state_from_obs
from .core import Cobot7Env, ResetNeeded
from .modes import FEEDBACK_GAIN

__all__ = ["Expert", "record_expert_episodes"]


class Expert:
    """The paper's controller (CLIK + computed torque, nominal model) acting through ``env``.

    Args:
        env: a cobot7 env (``gym.make(...)`` result or unwrapped) or an SB3 DummyVecEnv of them.
        feedback_gain: task mode's pose feedback, 1/s.
    """

    def __init__(self, env, feedback_gain: float = FEEDBACK_GAIN):
        if hasattr(env, "envs"):
            self.envs = [e.unwrapped for e in env.envs]
        elif hasattr(env, "unwrapped"):
            self.envs = [env.unwrapped]
        else:
            raise Cobot7TypeError(
                f"Expert needs the env instance itself (not a {type(env).__name__}): it "
                "reads the task's reference through env.unwrapped"
            )
        for e in self.envs:
            if not isinstance(e, Cobot7Env):
                raise Cobot7TypeError(f"Expert works with cobot7 environments, got {type(e).__name__}")
        self.feedback_gain = float(feedback_gain)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """(action, state): one action (7,) / (6,) or, for batched observations, (n_envs, 7). A
        camera observation without the joint state (obs_mode "rgb", "rgbd"): the expert acts on
        the state observation its env made beside it (the same joint state, noise included)."""
        if isinstance(observation, dict) and "observation" not in observation:
            states = [e.state_observation for e in self.envs]
            if any(x is None for x in states):
                raise ResetNeeded("Expert.predict: an env has no observation yet: call reset() first")
            states = [x["observation"] if isinstance(x, dict) else x for x in states]
            batched = any(np.ndim(v) == 4 for v in observation.values())  # (n, H, W, C) pictures
            observation = np.stack(states) if batched else states[0]
        obs = observation["observation"] if isinstance(observation, dict) else observation
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim == 1:
            if len(self.envs) != 1:
                raise Cobot7ValueError(f"observation: one observation for {len(self.envs)} envs")
            return self._action(self.envs[0], obs), state
        if len(obs) != len(self.envs):
            raise Cobot7ValueError(f"observation: {len(obs)} observations for {len(self.envs)} envs")
        return np.stack([self._action(e, o) for e, o in zip(self.envs, obs)]), state

    def _action(self, env, obs: np.ndarray) -> np.ndarray:
        q, qd = joint_state_from_obs(env.model, obs)
        return env.robot.mode.expert_action(q, qd, env.robot.tick, self.feedback_gain)


def record_expert_episodes(env, path: str | os.PathLike, n_episodes: int, seed: int = 0, **make_kwargs) -> dict:
    """Run the expert for ``n_episodes`` (reset seeds ``seed``, ``seed + 1``, ...) and write them.

    Args:
        env: an env ID (made with ``gym.make(env, **make_kwargs)`` and closed afterwards) or an env.
        path: the ``.npz`` file; written to a temporary file beside it, then renamed (atomic).

    The file holds, per step (N steps in all): ``observations`` (N, d) (for Dict observations one
    array per key, ``observations.<key>``), ``actions`` (N, a), ``rewards``, ``terminated``,
    ``truncated``, ``episode_starts`` (bool), ``episode_index`` (int); per episode:
    ``episode_returns``, ``episode_lengths``, ``episode_success`` (``info["is_success"]`` at the
    end, or NaN where the env has none), ``episode_max_position_error_m``; and ``metadata``, a
    JSON string (env ID, kwargs, seed, control). Returns the per-episode summary.
    """
    import gymnasium as gym

    own = isinstance(env, str)
    env_id = env if own else (env.spec.id if env.spec else type(env.unwrapped).__name__)
    env = gym.make(env, **make_kwargs) if own else env
    try:
        arrays = _run_episodes(env, Expert(env), n_episodes, seed)
        meta = {
            "env_id": env_id,
            "kwargs": make_kwargs,
            "seed": seed,
            "n_episodes": n_episodes,
            "control": env.unwrapped.robot.control,
        }
        arrays["metadata"] = np.asarray(json.dumps(meta, default=repr))
        _atomic_savez(Path(path), arrays)
    finally:
        if own:
            env.close()
    return {
        k: arrays[k] for k in ("episode_returns", "episode_lengths", "episode_success", "episode_max_position_error_m")
    }


_STEP_COLUMNS = {
    "actions": np.float32,
    "rewards": np.float64,
    "terminated": bool,
    "truncated": bool,
    "episode_starts": bool,
    "episode_index": np.int64,
}


def _run_episodes(env, expert: Expert, n_episodes: int, seed: int) -> dict:
    """The arrays of :func:`record_expert_episodes` (without ``metadata``)."""
    obs_log: list = []
    cols: dict[str, list] = {k: [] for k in _STEP_COLUMNS}
    per_episode: dict[str, list] = {
        k: [] for k in ("episode_returns", "episode_lengths", "episode_success", "episode_max_position_error_m")
    }
    for ep in range(n_episodes):
        obs, info = env.reset(seed=seed + ep)
        done, ret, n, err = False, 0.0, 0, info["position_error_m"]
        while not done:
            action, _ = expert.predict(obs)
            next_obs, reward, terminated, truncated, info = env.step(action)
            obs_log.append(obs)
            for key, value in zip(_STEP_COLUMNS, (action, reward, terminated, truncated, n == 0, ep)):
                cols[key].append(value)
            obs, ret, n, done = next_obs, ret + reward, n + 1, terminated or truncated
            err = max(err, info["position_error_m"])
        for key, value in zip(
            per_episode, (ret, n, float(info["is_success"]) if "is_success" in info else np.nan, err)
        ):
            per_episode[key].append(value)
    arrays = {k: np.asarray(cols[k], dtype) for k, dtype in _STEP_COLUMNS.items()}
    arrays.update({k: np.asarray(v) for k, v in per_episode.items()})
    if obs_log and isinstance(obs_log[0], dict):
        for key in obs_log[0]:
            arrays[f"observations.{key}"] = np.stack([o[key] for o in obs_log])
    else:
        arrays["observations"] = np.asarray(obs_log, np.float32)
    return arrays


def _atomic_savez(path: Path, arrays: dict) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
