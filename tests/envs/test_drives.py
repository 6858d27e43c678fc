"""The envs' ``nominal_drives`` (docs/model.md#drives): whether the nominal model of the
controllers and the expert knows the model's drive trains; the plant has them either way."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError
from cobot7_env.model import Model
from cobot7_env.model.modelfile import DRIVES_FILE

from ._util import expert_episode, make


@pytest.mark.parametrize("known", [True, False])
def test_the_nominal_model_knows_the_drives_or_not(known):
    env = make("cobot7/TrackLine-v0", model=str(DRIVES_FILE), plant="ideal", nominal_drives=known)
    try:
        arm = env.unwrapped.robot
        assert arm.config.nominal_drives is known
        assert arm.nominal.has_drives is known and arm.controller.model is arm.nominal
        assert arm.model.has_drives  # the plant's
        env.reset(seed=0)
        assert arm.plant.model.has_drives
        np.testing.assert_array_equal(arm.nominal.tau_max, arm.model.tau_max)  # one joint limit
    finally:
        env.close()


def test_the_default_is_known_and_tracks_better_than_unknown():
    """The expert on TrackLine in residual mode: with the drives known the computed torque is the
    plant's inverse dynamics; not knowing the armature and the gear friction, it tracks worse
    (measured: 1.7e-6 m against 2.5e-2 m, the paper's model 3.3e-6 m)."""
    errors = {}
    for known in (True, False):
        env = make("cobot7/TrackLine-v0", model=str(DRIVES_FILE), plant="ideal", control="residual",
                   **({} if known else {"nominal_drives": False}))
        try:
            errors[known], terminated, _ = expert_episode(env, seed=1)
            assert not terminated
        finally:
            env.close()
    assert errors[True] < 1e-4
    assert errors[False] > 1e-2


def test_a_model_without_drives_ignores_it():
    env = make("cobot7/TrackLine-v0", plant="ideal", nominal_drives=False)
    try:
        assert env.unwrapped.robot.nominal is env.unwrapped.robot.model
        assert not Model.default().has_drives
    finally:
        env.close()


def test_a_non_boolean_is_refused_naming_the_argument():
    with pytest.raises(Cobot7TypeError, match=r"nominal_drives: expected True or False, got 'no' \(str\)"):
        make("cobot7/TrackLine-v0", nominal_drives="no")
