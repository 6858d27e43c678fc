"""Cobot7Env (envs/core.py): API checkers, determinism, isolation, vectorisation, resources,
rewards, termination and rendering."""
from __future__ import annotations

import os
import warnings

import gymnasium as gym
import numpy as np
import pytest

from cobot7_env.envs import ENV_IDS
from cobot7_env.envs.arm import Arm, ArmConfig
from cobot7_env.envs.core import Cobot7Env
from cobot7_env.model import Model
from cobot7_env.tasks.reach import OBS_SIZE as REACH_OBS_SIZE
from cobot7_env.tasks.track import TrackTask

from ._util import MODES, flat, make, rollout


# --- API checkers ---------------------------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_gymnasium(env_id, mode):
    from gymnasium.utils.env_checker import check_env

    env = make(env_id, control=mode).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # any checker warning fails the test
        warnings.filterwarnings("ignore", message=".*infinity")  # unbounded Box: intended (MuJoCo envs too)
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_sb3(env_id, mode):
    from stable_baselines3.common.env_checker import check_env

    env = make(env_id, control=mode).unwrapped
    check_env(env, warn=False)
    env.close()


def test_check_env_gymnasium_render_rgb_array():
    # check_env's own render check makes an env for every listed mode, "human" included, which
    # needs a display; run its rgb_array part directly.
    from gymnasium.utils.env_checker import check_env
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = make("cobot7/TrackLine-v0", render_mode="rgb_array", width=64, height=48).unwrapped
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity")
        check_env(env, skip_render_check=True)
    env.reset(seed=0)
    env_render_passive_checker(env)
    env.close()


# --- determinism and isolation ------------------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seed_identical_episodes(env_id, mode):
    kwargs = dict(control=mode, torque_noise_std=0.01, obs_noise_std=1e-3,
                  randomize={"payload_mass": (0.0, 1.0), "joint_friction": (0.0, 0.2)})
    runs = []
    for _ in range(2):
        env = make(env_id, **kwargs)
        runs.append(rollout(env, seed=7, n=40))
        env.close()
    (obs_a, rew_a), (obs_b, rew_b) = runs
    assert len(obs_a) == len(obs_b)
    for a, b in zip(obs_a, obs_b):
        np.testing.assert_array_equal(flat(a), flat(b))
    assert rew_a == rew_b


def test_two_envs_independent():
    alone = make("cobot7/TrackLine-v0", control="residual")
    ref_obs, ref_rew = rollout(alone, seed=3, n=60)
    alone.close()
    a = make("cobot7/TrackLine-v0", control="residual")
    b = make("cobot7/TrackLine-v0", control="torque")
    a.action_space.seed(3)
    b.action_space.seed(4)
    obs, _ = a.reset(seed=3)
    b.reset(seed=99)
    observations, rewards = [obs], []
    for _ in range(60):
        b.step(b.action_space.sample())  # b moves wildly in between a's steps
        obs, reward, terminated, truncated, _ = a.step(a.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
    a.close()
    b.close()
    np.testing.assert_array_equal(np.array(observations), np.array(ref_obs[:61]))
    assert rewards == ref_rew[:60]


# --- vectorisation ------------------------------------------------------------------------------

def test_make_vec_sync():
    envs = gym.make_vec("cobot7/TrackLine-v0", num_envs=2, vectorization_mode="sync", control="task")
    obs, _ = envs.reset(seed=0)
    envs.action_space.seed(0)
    assert obs.shape == (2, 34)
    for _ in range(5):
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape == (2, 34) and reward.shape == (2,)
    envs.close()


def test_sb3_subproc_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # "module:ID": the worker (forkserver) imports cobot7_env.envs, which registers the IDs.
    venv = make_vec_env("cobot7_env.envs:cobot7/Reach-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                        env_kwargs={"control": "residual"})
    obs = venv.reset()
    assert obs["observation"].shape == (2, REACH_OBS_SIZE)
    for _ in range(5):
        obs, reward, done, info = venv.step(np.zeros((2, 7), np.float32))
    assert reward.shape == (2,) and "is_success" in info[0]
    venv.close()


# --- resources ----------------------------------------------------------------------------------

def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def test_make_close_cycles_leave_no_client_or_memory():
    import pybullet

    def cycle(i):
        env = make("cobot7/TrackLine-v0")
        env.reset(seed=i)
        env.step(np.full(7, 0.1 * (i % 3 - 1), np.float32))
        client = env.unwrapped.robot.plant.sim.client._client
        env.close()
        env.close()  # idempotent
        return client

    for i in range(20):  # warm-up: caches, allocator pools
        cycle(i)
    rss0 = _rss_mb()
    clients = {cycle(i) for i in range(500)}
    grown = _rss_mb() - rss0
    for c in clients | set(range(max(clients) + 8)):
        assert pybullet.getConnectionInfo(physicsClientId=c)["isConnected"] == 0
    assert grown < 30.0, f"RSS grew by {grown:.1f} MB over 500 make/close cycles"


def test_close_idempotent_and_before_reset():
    env = make("cobot7/Reach-v0")
    robot = env.unwrapped.robot
    assert robot.plant is None  # no plant before the first reset: closing has nothing to free
    env.close()
    env.close()
    env.reset(seed=0)
    assert robot.plant is not None
    env.close()
    assert robot.plant is None
    env.close()  # and again after a reset
    assert robot.plant is None


# --- rewards and termination ------------------------------------------------------------------

@pytest.mark.parametrize("env_id, kwargs", [(i, {}) for i in ENV_IDS] + [("cobot7/Reach-v0", {"reward_type": "sparse"})])
def test_reward_sum(env_id, kwargs):
    env = make(env_id, **kwargs)
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(0.3 * env.action_space.sample())
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert terms and reward == pytest.approx(sum(terms.values()), abs=1e-12)
        if terminated or truncated:
            break
    env.close()


def test_joint_limit_violation_terminates_with_reason():
    env = make("cobot7/TrackLine-v0")
    env.reset(seed=0)
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(np.ones(7))
        if terminated:
            break
    env.close()
    assert terminated and not truncated and info["termination_reason"] == "joint_limit"
    assert info["joint_limit_margin"] < 0 and info["reward_alive"] == 0.0


def test_robot_and_task_must_share_the_model():
    with pytest.raises(ValueError, match="nominal model"):
        Cobot7Env(Arm(Model.default()), TrackTask(Model.default()))


# --- another plant, rendering -------------------------------------------------------------------

def test_env_runs_on_the_ideal_plant_without_renderer():
    model = Model.default()
    arm = Arm(model, ArmConfig(control="residual"), plant="ideal")
    env = Cobot7Env(arm, TrackTask(model, "line", arm.dt))
    env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.zeros(7))
    assert not terminated and info["position_error_m"] < 1e-4 and arm.renderer is None
    env.close()
    with pytest.raises(ValueError, match="renders"):
        Cobot7Env(Arm(model, plant="ideal"), TrackTask(model), render_mode="rgb_array").reset(seed=0)


@pytest.mark.parametrize("env_id", ["cobot7/TrackRandom-v0", "cobot7/Reach-v0"])
def test_render_rgb_array(env_id):
    env = make(env_id, render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8 and frame.std() > 5
    markers = list(env.unwrapped._markers)
    env.reset(seed=1)  # markers move, no new bodies
    assert env.unwrapped._markers == markers
    assert env.render().shape == (64, 96, 3)
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(make("cobot7/TrackLine-v0", render_mode="rgb_array", width=64, height=48),
                      str(tmp_path / "videos"), episode_trigger=lambda ep: True, disable_logger=True)
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(7))
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


def test_human_without_display_raises(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="display"):
        make("cobot7/TrackLine-v0", render_mode="human")
