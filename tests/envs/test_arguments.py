"""The env arguments (envs/arguments.py): each shared one reaches its dataclass through its home, the
envs' flat signatures lay them out, binding errs as Python does, and bad layouts are refused."""
from __future__ import annotations

import dataclasses
import os
import inspect
import pydoc

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cobot7_env.envs import ENV_IDS, arguments
from cobot7_env.envs.arguments import Argument, Arguments
from cobot7_env.envs.arm import ArmConfig
from cobot7_env.envs.mismatch import PlantMismatch
from cobot7_env.envs.reach import ReachEnv
from cobot7_env.envs.track import TrackEnv
from cobot7_env.errors import Cobot7Error, Cobot7ValueError
from cobot7_env.tasks.track import TrackRewardWeights

# A value other than the default for every field the shared arguments fill.
ARM = {"control": "task", "action_rate_hz": 50.0, "residual_fraction": 0.2, "max_linear_speed": 0.3,
       "max_angular_speed": 0.7, "joint_limits": "enforce", "nominal_drives": False}
MISMATCH = {"payload_mass": 1.0, "payload_offset": (0.0, 0.0, 0.1), "joint_friction": 0.5,
            "torque_noise_std": 0.01, "obs_noise_std": 0.001, "randomize": {"payload_mass": (0.0, 1.0)},
            "torque_delay_ticks": 2, "joint_speed_limit": 3.0}


def test_every_field_has_one_shared_argument_with_its_default():
    for home, skip in ((ArmConfig, {"physics_hz"}), (PlantMismatch, set())):
        homed = {a.name: a for a in arguments.SHARED if a.home is home}
        fields = {f.name: f.default for f in dataclasses.fields(home)}
        assert set(homed) == set(fields) - skip, home.__name__  # physics_hz: no env argument (1 kHz)
        assert {n: a.default for n, a in homed.items()} == {n: fields[n] for n in homed}
    assert set(ARM) | set(MISMATCH) == {a.name for a in arguments.SHARED if a.home is not None}


@pytest.mark.parametrize("env_id", ("cobot7/TrackLine-v0", "cobot7/Reach-v0"))
def test_the_arguments_reach_their_dataclasses(env_id):
    env = gym.make(env_id, **ARM, **MISMATCH, plant="ideal").unwrapped
    assert env.robot.config == ArmConfig(**ARM) and env.robot.mismatch == PlantMismatch(**MISMATCH)
    assert env.robot.plant_name == "ideal" and env.task.joint_limits == "enforce"
    env.close()


@pytest.mark.parametrize("cls", (TrackEnv, ReachEnv))
def test_the_signatures_hold_the_shared_arguments_in_their_runs(cls):
    names = list(inspect.signature(cls).parameters)
    for run in (arguments.HEAD, arguments.TAIL, arguments.NEWEST):
        start = names.index(run[0].name)
        assert names[start:start + len(run)] == [a.name for a in run]
    newest = len(arguments.NEWEST)  # appended after the task's: the v0-later weight keeps its place
    assert names[-newest - 1] == "reward_limit_contact_weight" and names[-newest:] == [a.name for a in arguments.NEWEST]
    text = pydoc.render_doc(cls, renderer=pydoc.plaintext)
    assert f"__init__(self, {str(inspect.signature(cls))[1:]}" in text  # help() shows the flat keywords


def test_binding_errs_as_a_python_signature_does():
    def python(self, path="line"):
        pass

    with pytest.raises(TypeError) as expected:
        python(None, bogus=1)
    with pytest.raises(TypeError) as got:
        TrackEnv(bogus=1)
    assert str(got.value) == str(expected.value).replace(python.__qualname__, "TrackEnv.__init__")
    with pytest.raises(TypeError, match=r"ReachEnv.__init__\(\) multiple values for argument 'control'"):
        ReachEnv("torque", control="task")
    env = TrackEnv("circle", "residual")  # positional, in signature order
    assert (env.task.path, env.robot.control) == ("circle", "residual")
    env.close()


def test_bad_layouts_and_fields_are_refused():
    with pytest.raises(Cobot7ValueError, match=r"missing the shared arguments \['render_mode'\]"):
        Arguments(arguments.HEAD[:2], arguments.TAIL)
    with pytest.raises(Cobot7ValueError, match=r"\['control'\] given more than once"):
        Arguments(arguments.HEAD, arguments.TAIL, [Argument("control", "x", "again")])
    with pytest.raises(Cobot7ValueError, match="ArmConfig has no such field"):
        arguments.field(ArmConfig, "gain", "float", "a gain")
    with pytest.raises(Cobot7ValueError, match=r"expected the meaning of each of \['position'"):
        arguments.reward_weights(TrackRewardWeights, {"position": "w"})


# --- property: random keyword arguments, a clear error at make or finite episodes ----------------

_NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.floats(-2.0, 2.0), st.sampled_from([0, 1, -1, 1e-320, 1e300]),
    st.integers(-(10**12), 10**12),
)
_ANY = st.one_of(_NUMBERS, st.none(), st.booleans(), st.text(max_size=4), st.tuples(_NUMBERS, _NUMBERS, _NUMBERS),
                 st.lists(_NUMBERS, max_size=8))
_RANDOMIZE = st.dictionaries(st.sampled_from(["payload_mass", "payload_offset", "joint_friction", "torque_noise_std",
                                              "obs_noise_std", "nope"]),
                             st.one_of(st.tuples(_NUMBERS, _NUMBERS), _ANY), max_size=2)
#: argument -> its values: a plausible one, the shapes around it and anything at all.
_KWARGS = {
    "control": st.sampled_from(["torque", "residual", "task", "joint", 3]),
    "action_rate_hz": st.one_of(st.sampled_from([100.0, 50, 1000.0, 0.1, 1e-6, 3.0, 250.0]), _NUMBERS),
    "residual_fraction": st.one_of(_NUMBERS, st.lists(_NUMBERS, min_size=6, max_size=8)), "max_linear_speed": _NUMBERS, "max_angular_speed": _NUMBERS,
    "payload_mass": st.one_of(st.floats(0, 5.0), _ANY), "payload_offset": st.one_of(st.floats(-0.1, 0.1), _ANY),
    "joint_friction": st.one_of(st.floats(0, 0.5), _ANY), "torque_noise_std": st.one_of(st.floats(0, 0.2), _ANY),
    "obs_noise_std": st.one_of(st.floats(0, 0.1), _ANY), "randomize": st.one_of(st.none(), _RANDOMIZE),
    "joint_limits": st.sampled_from(["terminate", "enforce", "clip"]),
    "reward_position_weight": _NUMBERS, "reward_effort_weight": _NUMBERS,
    "width": st.one_of(st.integers(-2, 20000), _ANY), "height": st.integers(-2, 20000),
    "distance_threshold": _NUMBERS, "duration": st.one_of(st.floats(0.1, 5.0), _NUMBERS),
    "render_mode": st.sampled_from([None, "rgb_array"]),
}
_REACH_ONLY = {"distance_threshold", "duration"}
#: Examples per property: a few seconds in the suite; a longer run offline sets COBOT7_FUZZ_EXAMPLES.
EXAMPLES = int(os.environ.get("COBOT7_FUZZ_EXAMPLES", "25"))


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(env_id=st.sampled_from(ENV_IDS), plant=st.sampled_from(["ideal", "ideal", "mujoco", "pybullet"]),
       data=st.data())
def test_random_kwargs_give_a_clear_error_at_make_or_finite_episodes(env_id, plant, data):
    names = sorted(n for n in _KWARGS if env_id == "cobot7/Reach-v0" or n not in _REACH_ONLY)
    chosen = data.draw(st.lists(st.sampled_from(names), max_size=4, unique=True))
    kwargs = {name: data.draw(_KWARGS[name], label=name) for name in chosen}
    if kwargs.get("render_mode") == "rgb_array":
        kwargs.setdefault("width", 32)
        kwargs.setdefault("height", 32)
    try:
        env = gym.make(env_id, plant=plant, **kwargs)
    except (Cobot7Error, TypeError) as exc:  # TypeError: gym.make's own for an argument of the wrong type
        assert isinstance(exc, Cobot7Error) or "got an unexpected" not in str(exc), repr(exc)
        assert "\n" not in str(exc)
        event(f"make: {type(exc).__name__}")
        return
    event("made: finite episodes")
    try:
        obs, _ = env.reset(seed=0)
        for _ in range(3):
            assert all(np.isfinite(v).all() for v in (obs.values() if isinstance(obs, dict) else [obs])), kwargs
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.isfinite(reward)
            if terminated or truncated:
                obs, _ = env.reset()
    finally:
        env.close()
