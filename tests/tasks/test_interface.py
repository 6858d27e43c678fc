"""The Task interface (tasks/interface.py): what a subclass must give (reset, observation, reward),
its defaults, the env's refusal of anything else, Track and Reach as Tasks, and envs pickled before
the env kept ``has_success``."""
from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import cobot7_env.envs  # noqa: F401  (registers the IDs)
from cobot7_env.envs.arm import Arm
from cobot7_env.envs.core import Cobot7Env
from cobot7_env.errors import Cobot7TypeError
from cobot7_env.model import Model
from cobot7_env.tasks.interface import Task
from cobot7_env.tasks.reach import ReachTask
from cobot7_env.tasks.track import TrackTask


class _Partial(Task):
    def reset(self, rng):
        return np.zeros(7)

    def get_obs(self, f, f_true):
        return np.zeros(1)


class _Least(_Partial):
    reward_terms = ()

    def _get_rew(self, f, effort, terminated, obs, info):
        return 0.0, {}


def test_a_task_must_give_reset_observation_and_reward():
    with pytest.raises(TypeError, match="abstract methods _get_rew, reward_terms"):
        _Partial()
    task = _Least()  # the rest has defaults: no goal, no success test, the v0 joint limits
    assert task.goal is None and task.reference is None and not task.has_success
    assert task.joint_limits == "terminate" and task.extra_info(None) == {}
    with pytest.raises(NotImplementedError, match="_Least has no success test"):
        task.success({})


def test_the_env_refuses_what_is_not_a_task():
    model = Model.default()
    track = TrackTask(model)

    class LooksLikeATask:  # every attribute the env reads, but not a Task
        def __init__(self):
            self.__dict__.update(vars(track))
            self.observation_space = track.observation_space
            self.reset, self.get_obs, self._get_rew = track.reset, track.get_obs, track._get_rew

    with pytest.raises(Cobot7TypeError, match=r"task: expected a cobot7_env.tasks.interface.Task .*\(LooksLikeATask\)"):
        Cobot7Env(Arm(model), LooksLikeATask())
    env = Cobot7Env(Arm(model), track)  # the same task, as a Task
    assert env.task is track
    env.close()


def test_track_and_reach_are_tasks_and_only_reach_has_a_success_test():
    model = Model.default()
    track, reach = TrackTask(model), ReachTask(model)
    assert isinstance(track, Task) and isinstance(reach, Task)
    assert (track.has_success, reach.has_success) == (False, True) and track.goal is None
    reach.reset(np.random.default_rng(0))
    near, far = reach.goal + [0.0, 0.0, 0.5 * reach.distance_threshold], reach.goal + [0.0, 0.0, 0.1]
    for achieved, expected in ((near, True), (far, False)):
        obs = {"achieved_goal": achieved.astype(np.float32), "desired_goal": reach.goal.astype(np.float32)}
        assert reach.success(obs) is expected == bool(reach.is_success(obs["achieved_goal"], obs["desired_goal"]))


@pytest.mark.parametrize("env_id, success", (("cobot7/Reach-v0", True), ("cobot7/TrackLine-v0", False)))
def test_an_env_pickled_before_has_success_was_kept_restores_it_from_its_task(env_id, success):
    env = gym.make(env_id, plant="ideal").unwrapped
    env.reset(seed=0)
    state = env.__getstate__()
    del state["_has_success"]  # as a pickle of an earlier version holds it
    old = pickle.loads(pickle.dumps(state))
    restored = Cobot7Env.__new__(type(env))
    restored.__setstate__(old)
    _, _, _, _, info = restored.step(np.zeros(7, np.float32))
    assert restored._has_success is success and ("is_success" in info) is success
    restored.close()
    env.close()
