"""The policy FMU's parts (cobot7_agents.policy_c): the generated-C network equals the numpy
description evaluated in float64 to round-off and SB3's float32 predict to float32's, for every
exported algorithm, untrained (every stage) and trained (real runs, real observations)."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from cobot7_env.errors import Cobot7ValueError

from .common import ACTOR_CASES, actor_case

N_OBS = 300


def _compare(actor, model, vecnorm, obs, flat_model=False):
    """``flat_model``: the model takes the flattened Dict (a run's env_wrapper), the network's input."""
    from cobot7_agents import onnx_export as ox
    from cobot7_agents.policy_c import CPolicy

    flat = ox.flatten(actor.layout, obs)
    got = CPolicy(actor)(flat)
    want = ox.sb3_actions(model, vecnorm, list(flat) if flat_model else obs)
    assert np.median(np.ptp(want, axis=0)) > 1e-3  # the actions vary: the comparison means something
    assert got.shape == want.shape and got.dtype == np.float64
    np.testing.assert_allclose(got, actor(flat, np.float64), atol=1e-12, rtol=0)
    np.testing.assert_allclose(got, want, atol=1e-6, rtol=0)  # SB3: float32 torch
    return got, flat


@pytest.mark.parametrize("name", ACTOR_CASES)
def test_the_generated_network_equals_the_description_and_predict(name):
    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe

    model, vecnorm, env_id, kwargs = actor_case(name)
    actor = describe(model, vecnorm)
    got, flat = _compare(actor, model, vecnorm, ox.collect_observations(env_id, kwargs, N_OBS, seed=11))
    # float64 is not float32: the C network is not a copy of the float32 numbers
    assert np.abs(got - actor(flat)).max() > 0


def test_the_float64_description_rounds_to_the_float32_one():
    """Actor(obs, float64) is the float32 evaluation's stages without their roundings (an oracle
    the 1e-12 comparison leans on): the two agree to float32's precision."""
    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe

    model, vecnorm, env_id, kwargs = actor_case("SAC")
    actor = describe(model, vecnorm)
    flat = ox.flatten(actor.layout, ox.collect_observations(env_id, kwargs, 100, seed=2))
    a64, a32 = actor(flat, np.float64), actor(flat)
    assert a64.dtype == np.float64 and a32.dtype == np.float32
    np.testing.assert_allclose(a64, a32, atol=2e-6, rtol=0)


@pytest.mark.slow  # the trained runs
@pytest.mark.parametrize("algo", ["sac", "td3", "tqc", "ppo", "crossq"])
def test_the_generated_network_of_a_trained_run_equals_predict(trained, algo):
    from cobot7_agents import onnx_export as ox

    cfg, model, vecnorm = ox.load_run(trained[1][algo])
    obs = ox.collect_observations(cfg["env_id"], cfg["env_kwargs"], 1000, seed=21)
    actor = ox.run_actor(cfg, model, vecnorm)  # CrossQ's Reach layout: the Dict's keys, as the others'
    assert [e["key"] for e in actor.layout] == ([None] if algo == "ppo" else ["achieved_goal", "desired_goal", "observation"])
    _compare(actor, model, vecnorm, obs, flat_model=algo == "crossq")


def test_a_network_with_a_non_finite_weight_is_refused():
    from cobot7_agents.actor import describe
    from cobot7_agents.policy_c import generate

    model, vecnorm, _, _ = actor_case("TD3")
    actor = describe(model, vecnorm)
    actor.layers[0][1][2, 3] = np.nan
    with pytest.raises(Cobot7ValueError, match=r"^policy W0: nan is not finite; a policy with finite weights"):
        generate(actor)
