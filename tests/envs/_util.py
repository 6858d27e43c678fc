"""Helpers the env tests share: make, seeded rollouts, flat observations, expert episodes."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

import cobot7_env.envs  # noqa: F401  (registers the IDs)
from cobot7_env.envs.expert import Expert

MODES = ("torque", "residual", "task")


def make(env_id: str, **kwargs) -> gym.Env:
    return gym.make(env_id, **kwargs)


def rollout(env: gym.Env, seed: int, n: int) -> tuple[list, list]:
    """Observations and rewards of n steps of seeded random actions (resetting at episode ends)."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(n):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            obs, _ = env.reset()
            observations.append(obs)
    return observations, rewards


def flat(obs) -> np.ndarray:
    if isinstance(obs, dict):
        return np.concatenate([obs[k] for k in sorted(obs)])
    return obs


def expert_episode(env, seed):
    """(worst position error, terminated, last info) of one expert episode."""
    expert = Expert(env)
    obs, info = env.reset(seed=seed)
    worst, done = info["position_error_m"], False
    while not done:
        action, _ = expert.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        worst, done = max(worst, info["position_error_m"]), terminated or truncated
    return worst, terminated, info
