"""cobot7_agents.bounds: the training numbers that multiply work or memory, each refused with its
range (and what it would cost); every shipped recipe is within them."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import bounds
from cobot7_agents import config as cfgmod
from cobot7_env.envs import ENV_IDS
from cobot7_env.errors import Cobot7ValueError


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_shipped_recipe_is_within_the_bounds(algo, env_id):
    for control in ("torque", "residual", "task"):
        bounds.check_config(cfgmod.resolve(algo, env_id, control))


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"gamma": 0.0}, "gamma: expected a discount in (0, 1], got 0.0"),
        ({"gamma": 1.01}, "gamma: expected a discount in (0, 1], got 1.01"),
        ({"gamma": True}, "gamma: expected a discount in (0, 1], got True"),
        ({"learning_rate": "lin_-1"}, "learning_rate: expected a finite number > 0 (or lin_<number>), got 'lin_-1'"),
        ({"learning_rate": float("nan")}, "learning_rate: expected a finite number > 0"),
        ({"batch_size": 0}, "batch_size: expected an integer >= 1 (samples per gradient step), got 0"),
        ({"batch_size": 2.5}, "batch_size: expected an integer >= 1"),
        ({"buffer_size": 10**9}, "buffer_size = 1000000000: 10^9 transitions held in memory; expected at most 10^7"),
        ({"n_envs": 1000}, "n_envs = 1000: 10^3 envs, each with its own engine; expected at most 256"),
        ({"n_steps": 10**6, "n_envs": 64}, "n_steps x n_envs = 1000000 x 64: a rollout buffer of ~6.4x10^7 steps"),
        (
            {"policy_kwargs": {"net_arch": [64] * 17}},
            "policy_kwargs.net_arch: expected a list of at most 16 layer sizes",
        ),
        (
            {"policy_kwargs": {"net_arch": {"pi": [64], "qf": [0]}}},
            "policy_kwargs.net_arch.qf: expected layer sizes in",
        ),
    ],
)
def test_a_size_or_rate_out_of_range_is_refused_with_its_range(cfg, message):
    with pytest.raises(Cobot7ValueError) as err:
        bounds.check_config(cfg)
    assert message in str(err.value)


def test_seeds_are_numpy_s_32_bit_range():
    assert bounds.check_seed("--seed", 2**32 - 1) == 2**32 - 1
    for bad in (-1, 2**32, 1.0, True):
        with pytest.raises(Cobot7ValueError, match=r"--seed: expected an integer seed in 0 \.\. 2\^32 - 1"):
            bounds.check_seed("--seed", bad)
