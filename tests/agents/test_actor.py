"""cobot7_agents.actor: the plain description of a policy's deterministic actor, evaluated in numpy,
equals SB3's predict(deterministic=True) after VecNormalize; anything else is one error line."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from cobot7_env.errors import Cobot7ValueError

from .common import ACTOR_CASES, LINE, LINE_KW, REACH, REACH_KW, actor_case, untrained

N_OBS = 400  # observations per model (about 0.5 s of env steps)


@pytest.mark.parametrize("name", ACTOR_CASES)
def test_the_description_in_numpy_equals_predict(name):
    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe

    model, vecnorm, env_id, kwargs = actor_case(name)
    actor = describe(model, vecnorm)
    obs = ox.collect_observations(env_id, kwargs, N_OBS, seed=5)
    want = ox.sb3_actions(model, vecnorm, obs)
    assert np.median(np.ptp(want, axis=0)) > 1e-3  # the actions vary: the comparison means something
    got = actor(ox.flatten(actor.layout, obs))
    assert got.shape == want.shape == (N_OBS, actor.action_size) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, atol=1e-6, rtol=0)
    # the stages: what each case has to exercise
    kinds = [layer[0] for layer in actor.layers]
    assert actor.output == ("clip" if name == "PPO" else "unscale")
    assert kinds[-1] == ("linear" if name == "PPO" else "tanh")
    if name == "TD3":  # its bounds are not [-1, 1]: unscaling is not the identity
        assert actor.low[0] == -2.0 and actor.high[2] == 3.0 and (want[:, 2] > 1).any()
    assert ("affine" in kinds) == (name == "CrossQ") and (actor.norm is None) == (vecnorm is None)
    assert (actor.goal_error is None) == (env_id == LINE)
    if env_id == REACH:
        assert [(e["key"], e["start"], e["size"]) for e in actor.layout] == [
            ("achieved_goal", 0, 3), ("desired_goal", 3, 3), ("observation", 6, 31)]
        assert actor.goal_error == {"achieved": (0, 3), "desired": (3, 3), "scale": 0.02}
    if name == "PPO":
        assert (np.abs(want) == 1.0).any()  # some means left [-1, 1]: the clip stage ran
    if vecnorm is not None:
        normed = ox.flatten(actor.layout, [vecnorm.normalize_obs(o) for o in obs])  # SB3's, one at a time
        assert np.abs(normed).max() == 2.0  # clip_obs bit
        n = actor.norm
        mine = np.clip((ox.flatten(actor.layout, obs).astype(np.float64) - n["mean"]) / n["std"], -n["clip"], n["clip"])
        np.testing.assert_array_equal(mine.astype(np.float32), normed)  # bit for bit


def test_crossq_on_the_flattened_goal_dict_keeps_the_goal_error_in_the_description():
    import gymnasium as gym
    import torch

    from cobot7_agents import onnx_export as ox
    from cobot7_agents import wrappers
    from cobot7_agents.actor import describe
    from cobot7_agents.extractors import FlatGoalErrorExtractor

    model = untrained("CrossQ", REACH, REACH_KW, net_arch=[32, 32], features_extractor_class=FlatGoalErrorExtractor,
                      features_extractor_kwargs={"error_scale": 0.02}, flatten=True)
    gen = torch.Generator().manual_seed(4)
    for m in model.policy.actor.modules():
        if type(m).__name__ == "BatchRenorm1d":
            m.ra_mean.copy_(torch.randn(m.num_features, generator=gen) * 0.5)
            m.ra_var.copy_(torch.rand(m.num_features, generator=gen) + 0.2)
    model.policy.set_training_mode(False)
    assert [(e["key"], e["start"], e["size"]) for e in describe(model).layout] == [(None, 0, 37)]
    env = gym.make(REACH, **REACH_KW)
    space = env.observation_space
    env.close()
    actor = describe(model, observation_space=space)  # the env's Dict: its keys named, as every Reach agent's
    assert [(e["key"], e["start"], e["size"]) for e in actor.layout] == [
        ("achieved_goal", 0, 3), ("desired_goal", 3, 3), ("observation", 6, 31)]
    assert actor.goal_error == {"achieved": (0, 3), "desired": (3, 3), "scale": 0.02}
    obs = ox.collect_observations(REACH, REACH_KW, N_OBS, seed=6)
    adapted = wrappers.observation_fn(wrappers.FLATTEN, space)
    want = ox.sb3_actions(model, None, [adapted(o) for o in obs])  # the model on FlattenObservation's vector
    assert np.median(np.ptp(want, axis=0)) > 1e-3
    np.testing.assert_allclose(actor(ox.flatten(actor.layout, obs)), want, atol=1e-6, rtol=0)
    assert isinstance(model.observation_space, gym.spaces.Box)
    with pytest.raises(Cobot7ValueError, match="^observation_space: expected the space whose flattening is the model's input"):
        describe(model, observation_space=gym.spaces.Dict({"a": gym.spaces.Box(-1, 1, (36,))}))


def test_unsupported_policies_are_one_line_errors_naming_what_is():
    import gymnasium as gym
    import stable_baselines3 as sb3
    import torch.nn as nn

    from cobot7_agents.actor import describe

    with pytest.raises(Cobot7ValueError, match=r"^layer LeakyReLU: not exportable; supported: feed-forward \(MLP\) "
                       r"policies of SAC, TD3, PPO, TQC, CrossQ .*layers Linear, ReLU, Tanh, BatchRenorm1d\)$"):
        describe(untrained("SAC", REACH, REACH_KW, activation_fn=nn.LeakyReLU))
    with pytest.raises(Cobot7ValueError, match=r"^algorithm A2C: not exportable"):
        describe(sb3.A2C("MlpPolicy", gym.make(LINE, **LINE_KW), device="cpu"))
    with pytest.raises(Cobot7ValueError, match=r"^policy SACPolicy with use_sde"):
        describe(sb3.SAC("MlpPolicy", gym.make(LINE, **LINE_KW), use_sde=True, device="cpu"))
