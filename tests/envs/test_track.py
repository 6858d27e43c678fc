"""TrackEnv (envs/track.py): keyword arguments reach the task and the arm; reward weights."""
from __future__ import annotations

import inspect

import numpy as np
import pytest

from cobot7_env.envs.track import TrackEnv
from cobot7_env.tasks.track import TrackRewardWeights

from ._util import make


def test_reward_weights_are_stored_and_used():
    env = make("cobot7/TrackLine-v0", reward_position_weight=0.0, reward_alive_weight=2.5)
    assert env.unwrapped.task.weights.alive == 2.5
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(7))
    assert info["reward_position"] == 0.0 and info["reward_alive"] == 2.5
    env.close()


def test_signature_defaults_are_the_weights_and_config_defaults():
    params = inspect.signature(TrackEnv.__init__).parameters
    w = TrackRewardWeights()
    for term in ("position", "orientation", "effort", "limit", "alive"):
        assert params[f"reward_{term}_weight"].default == getattr(w, term)


def test_keywords_reach_the_arm():
    env = make("cobot7/TrackLine-v0", control="task", action_rate_hz=50.0, max_linear_speed=0.2,
               max_angular_speed=0.3, payload_mass=0.5)
    robot = env.unwrapped.robot
    assert robot.n_ticks == 20 and robot.config.max_linear_speed == 0.2
    np.testing.assert_array_equal(robot.mode.twist_scale, [0.2] * 3 + [0.3] * 3)
    assert robot.mismatch.payload_mass == 0.5
    env.close()


def test_bad_path_raises():
    with pytest.raises(ValueError, match="path"):
        make("cobot7/TrackLine-v0", path="spiral")
