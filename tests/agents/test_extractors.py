"""cobot7_agents.extractors: the goal-error feature, and its bad arguments as user errors."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from .common import REACH  # noqa: E402


def test_goal_error_extractor_appends_scaled_goal_error():
    import gymnasium as gym
    import torch as th

    from cobot7_agents.extractors import GoalErrorExtractor

    env = gym.make(REACH, control="task")
    try:
        space = env.observation_space
        obs = [env.reset(seed=s)[0] for s in (0, 1)]
    finally:
        env.close()
    ext = GoalErrorExtractor(space, error_scale=0.01)
    batch = {k: th.as_tensor(np.stack([o[k] for o in obs])) for k in space.spaces}
    out = ext(batch).numpy()
    n_obs = space["observation"].shape[0]
    assert out.shape == (2, ext.features_dim) and ext.features_dim == 3 + 3 + n_obs + 3
    for row, o in zip(out, obs):
        np.testing.assert_allclose(row[:6], np.concatenate([o["achieved_goal"], o["desired_goal"]]))
        np.testing.assert_allclose(row[6:6 + n_obs], o["observation"])
        # HER relabels desired_goal: the error feature must be recomputed from it, not stored
        np.testing.assert_allclose(row[-3:], (o["desired_goal"] - o["achieved_goal"]) / 0.01, rtol=1e-5)
    assert np.linalg.norm(out[0, -3:]) > 1.0  # goals are >= 5 cm away: several error scales
    with pytest.raises(ValueError, match="missing"):
        GoalErrorExtractor(gym.spaces.Dict({"observation": space["observation"]}))
    with pytest.raises(ValueError, match="error_scale"):
        GoalErrorExtractor(space, error_scale=0.0)
    # a config's mistake, so the CLI's one-line error (Cobot7ValueError is also a ValueError)
    with pytest.raises(Cobot7ValueError, match="features_extractor_kwargs.error_scale: expected a goal error > 0"):
        GoalErrorExtractor(space, error_scale=-1.0)
    unequal = gym.spaces.Dict({**space.spaces, "desired_goal": gym.spaces.Box(-1, 1, (2,))})
    with pytest.raises(Cobot7ValueError, match="achieved_goal and desired_goal of one size"):
        GoalErrorExtractor(unequal)
