"""ReachEnv (envs/reach.py): goals per seed, batched compute_reward, its error message."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import Cobot7ValueError

from ._util import make


def test_seed_different_seeds_differ():
    env = make("cobot7/Reach-v0")
    goal_a = env.reset(seed=1)[0]["desired_goal"]
    goal_b = env.reset(seed=2)[0]["desired_goal"]
    env.close()
    assert not np.array_equal(goal_a, goal_b)


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_compute_reward_batched_matches_step(reward_type):
    env = make("cobot7/Reach-v0", reward_type=reward_type, control="task")
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    rewards, achieved, infos = [], [], []
    for _ in range(10):  # gentle seeded twists: no joint-limit violation in these 10 steps
        obs, reward, terminated, _, info = env.step(0.2 * env.action_space.sample())
        assert not terminated
        rewards.append(reward)
        achieved.append(obs["achieved_goal"])
        infos.append(info)
    batch = env.unwrapped.compute_reward(np.array(achieved), np.tile(obs["desired_goal"], (10, 1)), np.array(infos))
    np.testing.assert_array_equal(batch, rewards)
    relabelled = env.unwrapped.compute_reward(np.array(achieved), np.array(achieved), np.array(infos))
    if reward_type == "sparse":
        np.testing.assert_array_equal(relabelled, 0.0)
    env.close()


def test_compute_reward_without_info_terms_says_what_is_missing():
    env = make("cobot7/Reach-v0", control="task", reward_type="dense")
    try:
        obs, _ = env.reset(seed=0)
        for info in ({}, None, [{"effort": 0.0}]):
            with pytest.raises(Cobot7ValueError, match="copy_info_dict") as exc:
                env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
            assert "limit_closeness" in str(exc.value) and "violation" in str(exc.value)
    finally:
        env.close()


def test_compute_reward_sparse_without_info_is_the_goal_term():
    env = make("cobot7/Reach-v0", control="task", reward_type="sparse")
    try:
        obs, _ = env.reset(seed=0)
        obs, reward, terminated, _, info = env.step(np.zeros(6, np.float32))
        assert not terminated
        ag, dg = obs["achieved_goal"], obs["desired_goal"]
        assert env.unwrapped.compute_reward(ag, dg, None) == reward == -1.0
        assert env.unwrapped.compute_reward(dg, dg, None) == 0.0
        batch = env.unwrapped.compute_reward(np.stack([ag, dg]), np.stack([dg, dg]), None)
        np.testing.assert_array_equal(batch, [-1.0, 0.0])
        # A violation is an info term: without info it is taken as none.
        assert env.unwrapped.compute_reward(ag, dg, {"violation": True}) == -1.0 - 200.0
    finally:
        env.close()


def test_keywords_reach_the_task():
    env = make("cobot7/Reach-v0", reward_type="sparse", distance_threshold=0.02, duration=1.0,
               reward_termination_weight=50.0)
    task = env.unwrapped.task
    assert (task.reward_type, task.distance_threshold, task.duration) == ("sparse", 0.02, 1.0)
    assert task.weights.termination == 50.0
    env.close()
