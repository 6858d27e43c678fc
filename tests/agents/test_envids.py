"""cobot7_agents.envids: which env IDs the agents take, and what they read of an env instead of its
name (the observation space, the task's success test)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from cobot7_env.errors import Cobot7ValueError

from cobot7_agents import envids

from ..envs.test_custom_task import HOLD_ID, HOLD_MODULE_ID
from .common import LINE, REACH


def test_the_policy_and_the_success_test_come_from_the_env():
    traits = {e: envids.env_traits(e, {}) for e in (REACH, LINE, HOLD_MODULE_ID)}
    assert {e: envids.default_policy(space) for e, (space, _) in traits.items()} == {
        REACH: "MultiInputPolicy", LINE: "MlpPolicy", HOLD_MODULE_ID: "MlpPolicy"}
    # Reach (a Dict observation) and the held pose (a Box) have a success test; Track has none
    assert {e: success for e, (_, success) in traits.items()} == {REACH: True, LINE: False, HOLD_MODULE_ID: True}
    box = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    assert envids.default_policy(gym.spaces.Dict({"observation": box})) == "MultiInputPolicy"
    with pytest.raises(Cobot7ValueError, match="expected a cobot7 env, got a CartPoleEnv"):
        envids.has_success(gym.make("CartPole-v1"))


@pytest.mark.parametrize("env_id, match", [
    ("CartPole-v1", "its entry point .* is not a Cobot7Env subclass"),
    ("no_such_module_x:cobot7/Hold-v0", "cannot import 'no_such_module_x'"),
    ("cobot7_env.envs:cobot7/Nope-v0", "expected a cobot7 env ID .* got 'cobot7_env.envs:cobot7/Nope-v0'$"),
])
def test_check_env_takes_registered_cobot7_envs_only(env_id, match):
    with pytest.raises(Cobot7ValueError, match=match):
        envids.check_env(env_id)


def test_check_env_takes_module_ids_and_new_tasks():
    assert envids.check_env("cobot7_env.envs:" + LINE) == "cobot7_env.envs:" + LINE
    assert envids.check_env(HOLD_ID) == HOLD_ID  # registered (this process imported its module)
    assert envids.env_class(HOLD_MODULE_ID).__name__ == "HoldEnv"
    envids.check_env_kwargs(HOLD_MODULE_ID, {"tolerance": 0.1, "max_episode_steps": 5})
    with pytest.raises(Cobot7ValueError, match=f"'path': not an env kwarg of {HOLD_MODULE_ID}"):
        envids.check_env_kwargs(HOLD_MODULE_ID, {"path": "line"})
