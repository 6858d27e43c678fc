"""Bad input to the environments (issue 13, item 4): one table per entry point (gym.make keywords,
reset, step, render, compute_reward) of (bad input, exception, words the message must contain); each
rejected call on a live env leaves its state (plant, tick, np_random, mode, last info) unchanged."""
from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

from cobot7_env.envs import ENV_IDS
from cobot7_env.envs.core import DisplayError, ResetNeeded
from cobot7_env.errors import Cobot7Error, Cobot7TypeError, Cobot7ValueError

from ._util import make

NAN, INF = float("nan"), float("inf")
V, T = Cobot7ValueError, Cobot7TypeError

# (keywords, exception, words): for every ID.
MAKE_CASES = [
    ({"width": -5}, V, ["width", "-5", "[1, 8192]"]),
    ({"height": 0}, V, ["height", "0", "[1, 8192]"]),
    ({"width": 8193}, V, ["width", "8193", "[1, 8192]"]),
    ({"height": 10 ** 6}, V, ["height", "1000000", "[1, 8192]"]),
    ({"width": 2.5}, T, ["width", "2.5", "int"]),
    ({"width": "480"}, T, ["width", "'480'", "int"]),
    ({"height": True}, T, ["height", "True", "int"]),
    ({"height": None}, T, ["height", "None", "int"]),
    ({"reward_position_weight": NAN}, V, ["reward_position_weight", "nan", "finite"]),
    ({"reward_effort_weight": INF}, V, ["reward_effort_weight", "inf", "finite"]),
    ({"reward_orientation_weight": "1"}, T, ["reward_orientation_weight", "'1'", "real number"]),
    ({"reward_limit_weight": None}, T, ["reward_limit_weight", "None", "real number"]),
    ({"model": "x"}, T, ["model", "'x'", "Model"]),
    ({"model": 5}, T, ["model", "5", "Model"]),
    ({"payload_offset": [0, 0]}, V, ["payload_offset", "[0, 0]", "3 numbers"]),
    ({"payload_offset": [0, 0, NAN]}, V, ["payload_offset", "nan", "finite"]),
    ({"payload_offset": "abc"}, T, ["payload_offset", "'abc'", "real numbers"]),
    ({"joint_friction": [1, 2]}, V, ["joint_friction", "[1, 2]", "7"]),
    ({"joint_friction": -0.1}, V, ["joint_friction", "-0.1", ">= 0"]),
    ({"joint_friction": [NAN] * 7}, V, ["joint_friction", "nan", "finite"]),
    ({"joint_friction": [[0.1] * 7]}, V, ["joint_friction", "(1, 7)", "7"]),
    ({"payload_mass": -1.0}, V, ["payload_mass", "-1.0", ">= 0"]),
    ({"payload_mass": NAN}, V, ["payload_mass", "nan", "finite"]),
    ({"payload_mass": INF}, V, ["payload_mass", "inf", "finite"]),
    ({"payload_mass": "a"}, T, ["payload_mass", "'a'", "real numbers"]),
    ({"payload_mass": [1, 2]}, V, ["payload_mass", "[1, 2]", "one number"]),
    ({"payload_mass": True}, T, ["payload_mass", "True", "real numbers"]),
    ({"torque_noise_std": NAN}, V, ["torque_noise_std", "nan", "finite"]),
    ({"torque_noise_std": -0.1}, V, ["torque_noise_std", "-0.1", ">= 0"]),
    ({"torque_noise_std": [0.1, 0.1]}, V, ["torque_noise_std", "[0.1, 0.1]", "one number"]),
    ({"obs_noise_std": -1}, V, ["obs_noise_std", "-1", ">= 0"]),
    ({"obs_noise_std": INF}, V, ["obs_noise_std", "inf", "finite"]),
    ({"randomize": 5}, T, ["randomize", "5", "dict"]),
    ({"randomize": {"gravity": (0, 1)}}, V, ["randomize", "'gravity'", "payload_mass"]),
    ({"randomize": {"payload_mass": 3}}, V, ["randomize['payload_mass']", "3", "pair (low, high)"]),
    ({"randomize": {"torque_noise_std": "ab"}}, V, ["randomize['torque_noise_std']", "'ab'", "pair"]),
    ({"randomize": {"payload_mass": (1, 0)}}, V, ["randomize['payload_mass']", "(1, 0)", "low <= high"]),
    ({"randomize": {"payload_mass": (-1, 1)}}, V, ["randomize['payload_mass'] low", "-1", ">= 0"]),
    ({"randomize": {"payload_mass": (0, NAN)}}, V, ["randomize['payload_mass'] high", "nan", "finite"]),
    ({"randomize": {"payload_offset": ((0, 0), (1, 1))}}, V, ["randomize['payload_offset'] low", "(0, 0)",
                                                             "3 numbers"]),
    ({"randomize": {"joint_friction": (0, [1, 2])}}, V, ["randomize['joint_friction'] high", "[1, 2]", "7"]),
    ({"randomize": {"obs_noise_std": (0.2, 0.1)}}, V, ["randomize['obs_noise_std']", "(0.2, 0.1)", "low <= high"]),
    ({"randomize": {"obs_noise_std": ("a", "b")}}, T, ["randomize['obs_noise_std'] low", "'a'", "real numbers"]),
    ({"render_mode": "x"}, V, ["render_mode", "'x'", "rgb_array"]),
    ({"render_mode": "rgb"}, V, ["render_mode", "'rgb'", "rgb_array"]),
    ({"control": "x"}, V, ["control", "'x'", "torque"]),
    ({"control": None}, V, ["control", "None", "residual"]),
    ({"action_rate_hz": 7}, V, ["action_rate_hz", "7", "whole number"]),
    ({"action_rate_hz": 0}, V, ["action_rate_hz", "0", "whole number"]),
    ({"action_rate_hz": -100.0}, V, ["action_rate_hz", "-100.0", "whole number"]),
    ({"action_rate_hz": 2000.0}, V, ["action_rate_hz", "2000.0", "whole number"]),
    ({"action_rate_hz": NAN}, V, ["action_rate_hz", "nan", "whole number"]),
    ({"action_rate_hz": "100"}, T, ["action_rate_hz", "'100'", "number"]),
    ({"residual_fraction": -1}, V, ["residual_fraction", "-1", "> 0"]),
    ({"residual_fraction": 0.0}, V, ["residual_fraction", "0.0", "> 0"]),
    ({"residual_fraction": NAN}, V, ["residual_fraction", "nan", "finite"]),
    ({"residual_fraction": "0.1"}, T, ["residual_fraction", "'0.1'", "number"]),
    ({"max_linear_speed": INF}, V, ["max_linear_speed", "inf", "finite"]),
    ({"max_angular_speed": -1.0}, V, ["max_angular_speed", "-1.0", "> 0"]),
]
TRACK_CASES = [
    ({"path": "x"}, V, ["path", "'x'", "circle"]),
    ({"reward_alive_weight": NAN}, V, ["reward_alive_weight", "nan", "finite"]),
]
REACH_CASES = [
    ({"reward_type": "shaped"}, V, ["reward_type", "'shaped'", "sparse"]),
    ({"distance_threshold": 0.0}, V, ["distance_threshold", "0.0", "> 0"]),
    ({"distance_threshold": NAN}, V, ["distance_threshold", "nan", "finite"]),
    ({"distance_threshold": "a"}, T, ["distance_threshold", "'a'", "real number"]),
    ({"duration": -1}, V, ["duration", "-1", "> 0"]),
    ({"duration": INF}, V, ["duration", "inf", "finite"]),
    ({"reward_termination_weight": NAN}, V, ["reward_termination_weight", "nan", "finite"]),
]
ALL_MAKE = ([(i, *c) for i in ENV_IDS for c in MAKE_CASES] + [(i, *c) for i in ENV_IDS[:3] for c in TRACK_CASES]
            + [("cobot7/Reach-v0", *c) for c in REACH_CASES])


def _check(exc_info, exc, words):
    assert isinstance(exc_info.value, Cobot7Error) and isinstance(exc_info.value, exc)
    for w in words:
        assert w in str(exc_info.value), (w, str(exc_info.value))


@pytest.mark.filterwarnings("ignore:.*render_mode")
@pytest.mark.parametrize(("env_id", "kwargs", "exc", "words"), ALL_MAKE,
                         ids=[f"{i.split('/')[1]}-{k}" for i, k, _, _ in ALL_MAKE])
def test_make_rejects(env_id, kwargs, exc, words):
    with pytest.raises(exc) as info:
        gym.make(env_id, **kwargs)
    _check(info, exc, words)


def test_human_without_display_is_ours(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(DisplayError, match="render_mode='human'.*DISPLAY") as info:
        make("cobot7/Reach-v0", render_mode="human")
    assert isinstance(info.value, RuntimeError)


# --- live envs: a rejected call changes nothing ----------------------------------------------------

def snapshot(env, wrappers: bool = True) -> bytes:
    """Everything a rejected call must leave alone, as bytes (``wrappers``: and the TimeLimit count)."""
    u, w = env.unwrapped, env
    r, mode = u.robot, u.robot.mode
    plant = r.plant.state() if r.plant is not None else None
    steps = []
    while wrappers and w is not u:  # the TimeLimit wrapper's count
        steps.append(getattr(w, "_elapsed_steps", None))
        w = w.env
    return pickle.dumps((r.q, r.qd, plant, r.tick, r.saturated, r.effort, u.np_random.bit_generator.state,
                         getattr(u, "_info", None), u._ended, mode.action, getattr(mode, "eta_c", None),
                         getattr(mode, "q_r", None), getattr(mode, "v_prev", None), steps))


@pytest.fixture(scope="module")
def envs():
    made = {}

    def get(env_id, control="torque"):
        if (env_id, control) not in made:
            env = made[env_id, control] = make(env_id, control=control)
            env.reset(seed=0)
            env.step(np.zeros(env.action_space.shape))
        return made[env_id, control]

    yield get
    for env in made.values():
        env.close()


RESET_CASES = [
    ({"options": 5}, T, ["options", "5", "dict"]),
    ({"options": "a"}, T, ["options", "'a'", "dict"]),
    ({"options": [("a", 1)]}, T, ["options", "[('a', 1)]", "dict"]),
    ({"options": {"foo": 1}}, V, ["options", "'foo'", "no reset options"]),
    ({"options": {"seed": 1}}, V, ["options", "'seed'", "no reset options"]),
    ({"seed": -1}, V, ["seed", "-1", ">= 0"]),
    ({"seed": 1.5}, T, ["seed", "1.5", "int"]),
    ({"seed": "3"}, T, ["seed", "'3'", "int"]),
    ({"seed": True}, T, ["seed", "True", "int"]),
    ({"seed": 3, "options": 5}, T, ["options", "5", "dict"]),  # checked before the seed is used
]


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize(("kwargs", "exc", "words"), RESET_CASES, ids=[str(c[0]) for c in RESET_CASES])
def test_reset_rejects(envs, env_id, kwargs, exc, words):
    env = envs(env_id)
    before = snapshot(env, wrappers=False)  # TimeLimit.reset zeroes its count before the env's reset
    with pytest.raises(exc) as info:
        env.reset(**kwargs)
    _check(info, exc, words)
    assert snapshot(env, wrappers=False) == before


def test_reset_takes_empty_options_and_numpy_seeds():
    env = make("cobot7/TrackLine-v0")
    a = env.reset(seed=5, options={})[0]
    b = env.reset(seed=np.int64(5), options=None)[0]
    np.testing.assert_array_equal(a, b)
    env.close()


def _step_cases(n: int) -> list:
    return [
        ("a" * n, T, ["action", "dtype <U", "real numbers"]),
        (np.ones(n) * 1j, T, ["action", "complex", "real numbers"]),
        (np.ones(n, complex), T, ["action", "complex128"]),
        (np.array(["1"] * n), T, ["action", "<U1"]),
        (np.ones(n, dtype=object), T, ["action", "object"]),
        (None, T, ["action", "object", "None"]),
        ({"a": 1}, T, ["action", "object"]),
        (np.ones(n, bool), T, ["action", "bool"]),
        ([1.0] * (n + 1), V, ["action", f"({n + 1},)", f"({n},)"]),
        (np.ones((1, n)), V, ["action", f"(1, {n})", f"({n},)"]),
        (0.5, V, ["action", "()", f"({n},)"]),
        ([[1.0], [1.0, 2.0]], V, ["action", "real numbers"]),
        ([NAN] + [0.0] * (n - 1), V, ["action", "non-finite", "[0]"]),
        ([0.0] * (n - 1) + [-INF], V, ["action", "non-finite", f"[{n - 1}]"]),
    ]


STEP_CASES = [(c, *case) for c, n in (("torque", 7), ("task", 6)) for case in _step_cases(n)]


@pytest.mark.parametrize(("control", "action", "exc", "words"), STEP_CASES,
                         ids=[f"{c}-{i}" for i, (c, *_) in enumerate(STEP_CASES)])
def test_step_rejects(envs, control, action, exc, words):
    env = envs("cobot7/Reach-v0" if control == "task" else "cobot7/TrackLine-v0", control)
    before = snapshot(env)
    with pytest.raises(exc) as info:
        env.step(action)
    _check(info, exc, words)
    assert snapshot(env) == before


def _terminate(env):
    env.reset(seed=0)
    for _ in range(300):
        if env.step(np.ones(7))[2]:
            return
    raise AssertionError("no termination")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_step_after_termination_before_reset_and_after_close(env_id):
    env = make(env_id).unwrapped  # no OrderEnforcing: the env itself refuses
    with pytest.raises(ResetNeeded, match=r"before the first reset\(\): call reset\(\)"):
        env.step(np.zeros(7))
    _terminate(env)
    before = snapshot(env)
    for _ in range(2):
        with pytest.raises(ResetNeeded, match=r"terminated \(joint_limit\): call reset\(\)") as info:
            env.step(np.zeros(7))
        assert isinstance(info.value, gym.error.ResetNeeded) and isinstance(info.value, Cobot7Error)
        assert snapshot(env) == before
    env.reset(seed=1)
    assert not env.step(np.zeros(7))[2]  # a reset clears it
    env.close()
    with pytest.raises(ResetNeeded, match=r"after close\(\): call reset\(\)"):
        env.step(np.zeros(7))
    env.reset(seed=0)  # and a reset after close reopens
    env.step(np.zeros(7))
    env.close()


def test_termination_survives_a_copy():
    env = make("cobot7/TrackLine-v0")
    _terminate(env)
    copy_ = pickle.loads(pickle.dumps(env))
    with pytest.raises(ResetNeeded):
        copy_.step(np.zeros(7))
    copy_.reset(seed=0)
    copy_.step(np.zeros(7))
    copy_.close()
    env.close()
