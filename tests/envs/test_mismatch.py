"""PlantMismatch (envs/mismatch.py): fixed values, randomisation per reset, validation."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.envs.mismatch import PlantMismatch

from ._util import make


def test_randomize_draws_per_reset_and_follows_seed():
    env = make("cobot7/TrackLine-v0", randomize={"payload_mass": (0.5, 2.0), "joint_friction": (0.0, 0.3)})
    robot = env.unwrapped.robot
    env.reset(seed=4)
    first = robot.plant_values
    env.reset()
    second = robot.plant_values
    env.reset(seed=4)
    again = robot.plant_values
    env.close()
    assert 0.5 <= first["payload_mass"] <= 2.0 and first["payload_mass"] != second["payload_mass"]
    assert first["payload_mass"] == again["payload_mass"]
    np.testing.assert_array_equal(first["joint_friction"], again["joint_friction"])
    assert robot.model.payload_mass == 0.0  # the expert's (nominal) model is untouched


def test_unknown_randomize_key_raises():
    with pytest.raises(ValueError, match="randomize"):
        make("cobot7/TrackLine-v0", randomize={"gravity": (0, 1)})


@pytest.mark.parametrize("kwargs", [{"payload_mass": -1.0}, {"joint_friction": -0.1},
                                    {"randomize": {"obs_noise_std": (0.2, 0.1)}}])
def test_bad_values_raise(kwargs):
    with pytest.raises(ValueError):
        PlantMismatch(**kwargs)


def test_values_broadcast():
    v = PlantMismatch(joint_friction=0.2).values()
    assert v["joint_friction"].shape == (7,) and v["payload_offset"].shape == (3,)
    np.testing.assert_array_equal(v["joint_friction"], 0.2)


@pytest.mark.parametrize("kwargs, message", [
    ({"joint_friction": 1e300}, "joint_friction: expected one number >= 0 or 7 (one per joint), N m s/rad, at most 10000"),
    ({"torque_noise_std": 1e5}, "torque_noise_std: expected one number >= 0, a fraction of tau_max, at most 10"),
    ({"obs_noise_std": 1e300}, "obs_noise_std: expected one number >= 0, rad and rad/s, at most 10"),
    ({"randomize": {"obs_noise_std": (0.0, 1e300)}}, "randomize['obs_noise_std'] high: expected one number"),
])
def test_values_whose_products_overflow_are_refused_where_given(kwargs, message):
    with pytest.raises(ValueError) as err:
        PlantMismatch(**kwargs)
    assert message in str(err.value)
    PlantMismatch(joint_friction=1e4, torque_noise_std=10.0, obs_noise_std=10.0)  # the bounds themselves


def test_the_largest_observation_noise_still_observes_finite_numbers():
    env = make("cobot7/Reach-v0", plant="ideal", obs_noise_std=10.0, control="task")
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, reward, *_ = env.step(env.action_space.sample())
        assert all(np.isfinite(v).all() for v in obs.values()) and np.isfinite(reward)
    env.close()


def test_nominal_probability_makes_that_share_of_episodes_the_nominal_plant():
    ranges = {"payload_mass": (0.5, 2.0), "joint_friction": (0.1, 0.3), "torque_delay_ticks": (1, 2),
              "joint_speed_limit": (1.5, 3.0)}
    nominal = PlantMismatch().values()
    for p, lo, hi in ((0.0, 0, 0), (1.0, 400, 400), (0.25, 70, 130)):  # 400 draws: 100 +- 3 sigma at 0.25
        m = PlantMismatch(payload_mass=2.0, joint_friction=1.0, randomize={**ranges, "nominal_probability": p})
        rng = np.random.default_rng(9)
        draws = [m.sample(rng) for _ in range(400)]
        plain = [d for d in draws if d["payload_mass"] != 0.0]
        assert lo <= len(draws) - len(plain) <= hi
        for d in draws:
            if d["payload_mass"] == 0.0:  # the nominal plant, whole: no friction, delay or speed limit
                assert all(np.array_equal(d[k], v) for k, v in nominal.items())
        assert all(0.5 <= d["payload_mass"] <= 2.0 and d["torque_delay_ticks"] >= 1 for d in plain)
    # drawn after the ranges: with p = 0 a seed's plants are those without the key
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    with_key = PlantMismatch(randomize={**ranges, "nominal_probability": 0.0})
    without = PlantMismatch(randomize=ranges)
    for _ in range(5):
        x, y = with_key.sample(a), without.sample(b)
        b.uniform()  # the key's own draw
        assert all(np.array_equal(x[k], y[k]) for k in x)
    env = make("cobot7/TrackLine-v0", payload_mass=2.0, randomize={**ranges, "nominal_probability": 1.0})
    env.reset(seed=0)
    assert env.unwrapped.robot.plant_values["payload_mass"] == 0.0
    env.close()


@pytest.mark.parametrize("p", [-0.1, 1.5, "0.5", True, float("nan"), (0.1, 0.2)])
def test_a_bad_nominal_probability_is_refused(p):
    with pytest.raises(ValueError, match=r"randomize\['nominal_probability'\]: expected a probability, a number in \[0, 1\], got "):
        PlantMismatch(randomize={"nominal_probability": p})
