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


def test_the_flat_goal_error_extractor_gives_the_dict_extractors_features():
    import gymnasium as gym
    import torch as th

    from cobot7_agents.extractors import FlatGoalErrorExtractor, GoalErrorExtractor

    env = gym.make(REACH, control="task")
    try:
        space = env.observation_space
        obs = [env.reset(seed=s)[0] for s in (0, 1, 2)]
    finally:
        env.close()
    flat_space = gym.spaces.flatten_space(space)
    want = GoalErrorExtractor(space, error_scale=0.03)({k: th.as_tensor(np.stack([o[k] for o in obs])) for k in space.spaces})
    flat = th.as_tensor(np.stack([gym.spaces.flatten(space, o) for o in obs]))
    got = FlatGoalErrorExtractor(flat_space, goal_size=3, error_scale=0.03)(flat)
    assert got.shape == want.shape and FlatGoalErrorExtractor(flat_space).features_dim == want.shape[1]
    np.testing.assert_array_equal(got.numpy(), want.numpy())
    with pytest.raises(Cobot7ValueError, match="FlatGoalErrorExtractor: expected a flat Box observation"):
        FlatGoalErrorExtractor(space)
    with pytest.raises(Cobot7ValueError, match=r"GoalErrorExtractor: expected a goal-conditioned Dict .*FlatGoalErrorExtractor\)$"):
        GoalErrorExtractor(flat_space)
    with pytest.raises(Cobot7ValueError, match=r"goal_size: expected an int in 1\.\.18 .* got 19"):
        FlatGoalErrorExtractor(flat_space, goal_size=19)
    with pytest.raises(Cobot7ValueError, match="goal_size: expected an int .* got True"):
        FlatGoalErrorExtractor(flat_space, goal_size=True)
    with pytest.raises(Cobot7ValueError, match="error_scale: expected a goal error > 0"):
        FlatGoalErrorExtractor(flat_space, error_scale=0)


def _pixel_batch(**kwargs):
    """(space as SB3's policy sees it, channel-first; a batch of two resets) of Reach rgb."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3.common.preprocessing import preprocess_obs
    from stable_baselines3.common.vec_env import DummyVecEnv, VecTransposeImage

    venv = VecTransposeImage(DummyVecEnv([lambda: gym.make(REACH, control="task", obs_mode="rgb", image_size=40)]))
    try:
        obs = [venv.reset() for _ in range(2)]
    finally:
        venv.close()
    space = venv.observation_space
    batch = {k: th.as_tensor(np.concatenate([o[k] for o in obs])) for k in space.spaces}
    return space, preprocess_obs(batch, space)


def test_pixel_goal_extractor_is_the_cnn_beside_the_goal_error():
    import torch as th

    from cobot7_agents.extractors import PixelGoalExtractor

    space, batch = _pixel_batch()
    th.manual_seed(0)
    ext = PixelGoalExtractor(space, error_scale=0.01, cnn_output_dim=16)
    out = ext(batch).detach().numpy()
    assert out.shape == (2, ext.features_dim) and ext.features_dim == 3 + 3 + 16 + 3
    a, d = batch["achieved_goal"].numpy(), batch["desired_goal"].numpy()
    np.testing.assert_allclose(out[:, :6], np.concatenate([a, d], axis=1))
    np.testing.assert_allclose(out[:, 6:22], ext.extractors["scene"](batch["scene"]).detach().numpy())
    np.testing.assert_allclose(out[:, -3:], (d - a) / 0.01, rtol=1e-5)
    # hidden: the hand's position moves nothing; the picture and the goal do
    th.manual_seed(0)
    blind = PixelGoalExtractor(space, error_scale=0.01, cnn_output_dim=16, see_achieved_goal=False)
    assert blind.features_dim == 3 + 16 and "achieved_goal" not in blind.extractors
    moved = dict(batch, achieved_goal=batch["achieved_goal"] + 0.1)
    th.testing.assert_close(blind(moved), blind(batch))
    assert not th.equal(blind(dict(batch, desired_goal=batch["desired_goal"] + 0.1)), blind(batch))
    assert not th.equal(blind(dict(batch, scene=1.0 - batch["scene"])), blind(batch))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"error_scale": -1.0}, "error_scale: expected a goal error > 0"),
        ({"cnn_output_dim": 0}, "cnn_output_dim: expected an int >= 1, got 0"),
        ({"cnn_output_dim": 2.5}, "cnn_output_dim: expected an int >= 1, got 2.5"),
        ({"see_achieved_goal": "no"}, "see_achieved_goal: expected true or false, got 'no'"),
    ],
)
def test_pixel_goal_extractor_bad_arguments(kwargs, match):
    from cobot7_agents.extractors import PixelGoalExtractor

    space, _ = _pixel_batch()
    with pytest.raises(Cobot7ValueError, match=match):
        PixelGoalExtractor(space, **kwargs)


def test_pixel_goal_extractor_needs_goals_and_a_picture():
    import gymnasium as gym

    from cobot7_agents.extractors import PixelGoalExtractor

    env = gym.make(REACH, control="task")
    try:
        with pytest.raises(Cobot7ValueError, match=r"PixelGoalExtractor: expected .* an image key .*got keys \['achieved_goal', 'desired_goal', 'observation'\]"):
            PixelGoalExtractor(env.observation_space)
    finally:
        env.close()


def test_pixel_goal_extractor_refuses_to_hide_a_hand_the_state_shows_and_channel_last_pictures():
    import gymnasium as gym

    from cobot7_agents.extractors import PixelGoalExtractor

    env = gym.make(REACH, control="task", obs_mode="state+rgb", image_size=40)
    try:
        space = env.observation_space
    finally:
        env.close()
    with pytest.raises(Cobot7ValueError, match=r"see_achieved_goal: false hides the hand's position, but the "
                       r"observation's \['observation'\] would show it; expected obs_mode 'rgb' or 'rgbd'"):
        PixelGoalExtractor(space, see_achieved_goal=False)
    with pytest.raises(Cobot7ValueError, match=r"expected channel-first pictures .*got \['scene'\] of shape \(40, 40, 3\)"):
        PixelGoalExtractor(space)  # the env's own channel-last space, not the one SB3 hands its policy
