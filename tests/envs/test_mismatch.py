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
