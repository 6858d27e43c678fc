"""Bad input, continued: render, compute_reward, a property test of step on random arrays, and the
callers that must never step a finished episode (vector envs, SB3's VecEnv/Monitor/HER, the expert
recorder)."""
from __future__ import annotations

import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cobot7_env.envs.core import ResetNeeded
from cobot7_env.errors import Cobot7Error, Cobot7TypeError, Cobot7ValueError

from ._util import flat, make
from .test_validation import _check, snapshot

NAN, V, T = float("nan"), Cobot7ValueError, Cobot7TypeError


# --- render --------------------------------------------------------------------------------------

def test_render_before_reset_and_after_close_is_reset_needed():
    env = make("cobot7/TrackLine-v0", render_mode="rgb_array", width=32, height=24).unwrapped
    with pytest.raises(ResetNeeded, match=r"render\(\) before the first reset\(\)"):
        env.render()
    env.reset(seed=0)
    assert env.render().shape == (24, 32, 3)
    env.close()
    with pytest.raises(ResetNeeded, match=r"after close\(\)"):
        env.render()


RENDER_SIZES = [(-5, 24, V, ["width", "-5"]), (32, 0, V, ["height", "0"]), (2.5, 24, T, ["width", "2.5", "int"]),
                (32, 10 ** 5, V, ["height", "100000", "8192"])]


@pytest.mark.parametrize(("width", "height", "exc", "words"), RENDER_SIZES)
def test_render_rejects_a_size_set_after_construction(width, height, exc, words):
    # The env checks its arguments; a size set on the instance later reaches the plant's own check.
    env = make("cobot7/TrackLine-v0", render_mode="rgb_array", width=32, height=24)
    env.reset(seed=0)
    env.unwrapped.width, env.unwrapped.height = width, height
    before = snapshot(env)
    with pytest.raises(exc) as info:
        env.render()
    _check(info, exc, words)
    assert snapshot(env) == before
    env.close()


ABORT_SCRIPT = """
import gymnasium as gym, cobot7_env.envs
from cobot7_env.errors import Cobot7ValueError
for kw in ({"width": -5}, {"height": 0}, {"width": 100000}):
    try:
        gym.make("cobot7/TrackLine-v0", render_mode="rgb_array", **kw)
    except Cobot7ValueError as exc:
        print("raised:", exc)
env = gym.make("cobot7/TrackLine-v0", render_mode="rgb_array", width=32, height=24)
env.reset(seed=0)
env.unwrapped.width = -5
try:
    env.render()
except Cobot7ValueError as exc:
    print("raised:", exc)
env.close()
print("survived")
"""


def test_bad_frame_size_no_longer_aborts_the_process():
    # Was: std::bad_alloc in PyBullet's TinyRenderer, exit 134 (SIGABRT) on render().
    res = subprocess.run([sys.executable, "-c", ABORT_SCRIPT], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.count("raised:") == 4 and "survived" in res.stdout
    assert "width: expected a number of pixels in [1, 8192], got -5" in res.stdout


# --- compute_reward ------------------------------------------------------------------------------

G = [0.3, -0.4, 0.3]
INFO = {"orientation_error_rad": 0.1, "effort": 0.0, "limit_closeness": 0.0, "violation": False}
REWARD_CASES = [
    ([0.3, -0.4], G, INFO, V, ["achieved_goal", "(..., 3)", "(2,)"]),
    (G, G + [0.0], INFO, V, ["desired_goal", "(..., 3)", "(4,)"]),
    (0.3, G, INFO, V, ["achieved_goal", "(..., 3)", "shape ()"]),
    ([G] * 5, [G] * 4, [INFO] * 5, V, ["one shape", "(5, 3)", "(4, 3)"]),
    (["a", "b", "c"], G, INFO, T, ["achieved_goal", "real numbers", "<U1"]),
    (G, np.array(G) * 1j, INFO, T, ["desired_goal", "real numbers", "complex"]),
    ([[0.3], [0.1, 0.2]], G, INFO, V, ["achieved_goal", "(..., 3)"]),
    ([NAN, -0.4, 0.3], G, INFO, V, ["achieved_goal", "NaN"]),
    (G, [0.3, float("inf"), 0.3], INFO, V, ["desired_goal", "inf"]),
    (G, G, 5, T, ["info", "dict", "int"]),
    (G, G, "abc", T, ["info", "dict", "str"]),
    ([G] * 2, [G] * 2, [INFO] * 3, V, ["info", "3 dicts", "(2,)"]),
    (G, G, None, V, ["info=None", "copy_info_dict"]),
    (G, G, {**INFO, "effort": "x"}, V, ["info terms", "numbers"]),
    (G, G, {"effort": 0.0}, V, ["violation", "limit_closeness"]),
    ([G] * 2, [G] * 2, [INFO, 5], V, ["violation"]),
]


@pytest.fixture(scope="module")
def reach():
    env = make("cobot7/Reach-v0")
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.parametrize(("achieved", "desired", "info", "exc", "words"), REWARD_CASES)
def test_compute_reward_rejects(reach, achieved, desired, info, exc, words):
    before = snapshot(reach)
    with pytest.raises(exc) as caught:
        reach.unwrapped.compute_reward(achieved, desired, info)
    _check(caught, exc, words)
    assert snapshot(reach) == before


def test_compute_reward_still_takes_what_her_passes(reach):
    env = reach.unwrapped
    assert env.compute_reward(np.array(G, np.float32), np.array(G), INFO) == pytest.approx(-0.01, abs=1e-6)
    batch = env.compute_reward(np.array([G] * 3), np.array([G] * 3), np.array([INFO] * 3))  # SB3: ndarray of dicts
    assert batch.shape == (3,)
    assert env.compute_reward([G] * 2, [G] * 2, INFO).shape == (2,)  # one info for all goals
    assert np.shape(env.compute_reward(G, G, [INFO])) == (1,)


# --- the property: a valid step or our own error, never NaN, never a crash ----------------------

DTYPES = st.sampled_from([np.float64, np.float32, np.float16, np.int8, np.int64, np.uint16, np.bool_,
                          np.complex128, np.dtype("<U3")])
SHAPES = st.sampled_from([(7,), (7,), (7,), (), (6,), (8,), (1, 7), (7, 1), (0,)])


@st.composite
def actions(draw):
    dtype = np.dtype(draw(DTYPES))
    elements = hnp.from_dtype(dtype, allow_nan=False, allow_infinity=False) if dtype.kind in "fc" else None
    a = draw(hnp.arrays(dtype, draw(SHAPES), elements=elements))
    return a.tolist() if draw(st.booleans()) and a.ndim else a


@pytest.fixture(scope="module")
def torque_env():
    env = make("cobot7/TrackLine-v0", control="torque")
    env.reset(seed=0)
    yield env
    env.close()


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(action=actions())
def test_step_is_valid_or_our_error_with_the_state_unchanged(torque_env, action):
    env = torque_env
    a = np.asarray(action)
    valid = a.dtype.kind in "iuf" and a.shape == (7,)
    before = snapshot(env)
    try:
        obs, reward, terminated, truncated, info = env.step(action)
    except Cobot7Error:
        assert not valid
        assert snapshot(env) == before
        return
    assert valid
    assert np.isfinite(flat(obs)).all() and math.isfinite(reward)
    assert all(math.isfinite(v) for k, v in info.items() if k.startswith("reward_"))
    if terminated or truncated:
        env.reset(seed=0)


# --- callers that must never step a finished episode ---------------------------------------------

def _terminating(env_id="cobot7/TrackLine-v0", **kwargs):
    # Full torque reaches a joint limit within a few dozen steps; a short time limit adds truncations.
    return gym.make(env_id, control="torque", max_episode_steps=15, **kwargs)


def test_sb3_dummy_vec_env_with_monitor_resets_first():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: Monitor(_terminating()), lambda: Monitor(_terminating())])
    vec.seed(0)
    vec.reset()
    rng = np.random.default_rng(0)
    terminations = truncations = 0
    for _ in range(120):
        # env 0 at full torque (terminations), env 1 gently (truncations at 15 steps)
        _, _, dones, infos = vec.step(np.sign(rng.normal(size=(2, 7))) * [[1.0], [0.02]])
        for done, info in zip(dones, infos):
            truncated = info.get("TimeLimit.truncated", False)
            terminations, truncations = terminations + (done and not truncated), truncations + truncated
    assert terminations >= 2 and truncations >= 2  # both kinds of ending, and Monitor never complained
    vec.close()


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_gymnasium_vector_env_resets_first(mode):
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    vec = SyncVectorEnv([_terminating, _terminating], autoreset_mode=AutoresetMode(mode))
    vec.reset(seed=0)
    terminations = 0
    for _ in range(100):
        _, _, terminated, _, _ = vec.step(np.ones((2, 7), np.float32))
        terminations += int(terminated.sum())
    assert terminations >= 2
    vec.close()


def test_sb3_her_buffer_relabels_through_compute_reward():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: Monitor(gym.make("cobot7/Reach-v0", max_episode_steps=10))])
    buf = HerReplayBuffer(200, vec.observation_space, vec.action_space, env=vec, copy_info_dict=True,
                          n_sampled_goal=4)
    vec.seed(0)
    obs = vec.reset()
    rng = np.random.default_rng(0)
    for _ in range(35):
        action = rng.uniform(-0.2, 0.2, (1, 7)).astype(np.float32)
        next_obs, reward, done, infos = vec.step(action)
        buf.add(obs, next_obs, action, reward, done, infos)
        obs = next_obs
    sample = buf.sample(32)
    assert np.isfinite(sample.rewards.numpy()).all()
    vec.close()


def test_expert_recording_stops_at_episode_ends(tmp_path):
    from cobot7_env.envs.expert import record_expert_episodes

    summary = record_expert_episodes("cobot7/TrackLine-v0", tmp_path / "x.npz", 2, control="torque",
                                     max_episode_steps=12)
    assert list(summary["episode_lengths"]) == [12, 12]
    env = gym.make("cobot7/TrackLine-v0", control="torque", max_episode_steps=300)
    np.testing.assert_equal(
        record_expert_episodes(env, tmp_path / "y.npz", 1)["episode_lengths"], [300])
    env.close()
