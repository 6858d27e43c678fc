"""The Gymnasium environments (issue 5): API checkers, determinism, isolation, vectorisation, resource
hygiene, action validation, the expert's tracking and success, rewards and docstrings."""
from __future__ import annotations

import inspect
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import cobot7_env.envs  # noqa: F401  (registers the IDs)
from cobot7_env.envs import ENV_IDS
from cobot7_env.envs.reach import ReachEnv
from cobot7_env.envs.track import TrackEnv
from cobot7_env.tasks.reach import OBS_SIZE as REACH_OBS_SIZE
from cobot7_env.envs.expert import Expert, record_expert_episodes

MODES = ("torque", "residual", "task")
REPO = Path(__file__).resolve().parent.parent


def _make(env_id: str, **kwargs) -> gym.Env:
    return gym.make(env_id, **kwargs)


def _rollout(env: gym.Env, seed: int, n: int) -> tuple[list, list]:
    """Observations and rewards of n steps of seeded random actions (resetting at episode ends)."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    for _ in range(n):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            obs, _ = env.reset()
            observations.append(obs)
    return observations, rewards


def _flat(obs) -> np.ndarray:
    if isinstance(obs, dict):
        return np.concatenate([obs[k] for k in sorted(obs)])
    return obs


# --- API checkers ---------------------------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_gymnasium(env_id, mode):
    from gymnasium.utils.env_checker import check_env

    env = _make(env_id, control=mode).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # any checker warning fails the test
        warnings.filterwarnings("ignore", message=".*infinity")  # unbounded Box: intended (MuJoCo envs too)
        check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_check_env_sb3(env_id, mode):
    from stable_baselines3.common.env_checker import check_env

    env = _make(env_id, control=mode).unwrapped
    check_env(env, warn=False)
    env.close()


def test_check_env_gymnasium_render_rgb_array():
    # check_env's own render check makes an env for every listed mode, "human" included, which
    # needs a display; run its rgb_array part directly.
    from gymnasium.utils.env_checker import check_env
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = _make("cobot7/TrackLine-v0", render_mode="rgb_array", width=64, height=48).unwrapped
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
        env = _make(env_id, **kwargs)
        runs.append(_rollout(env, seed=7, n=40))
        env.close()
    (obs_a, rew_a), (obs_b, rew_b) = runs
    assert len(obs_a) == len(obs_b)
    for a, b in zip(obs_a, obs_b):
        np.testing.assert_array_equal(_flat(a), _flat(b))
    assert rew_a == rew_b


def test_seed_different_seeds_differ():
    env = _make("cobot7/Reach-v0")
    goal_a = env.reset(seed=1)[0]["desired_goal"]
    goal_b = env.reset(seed=2)[0]["desired_goal"]
    env.close()
    assert not np.array_equal(goal_a, goal_b)


def test_two_envs_independent():
    alone = _make("cobot7/TrackLine-v0", control="residual")
    ref_obs, ref_rew = _rollout(alone, seed=3, n=60)
    alone.close()
    a = _make("cobot7/TrackLine-v0", control="residual")
    b = _make("cobot7/TrackLine-v0", control="torque")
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


def test_gym_make_with_package_prefix_in_fresh_interpreter():
    code = ("import gymnasium as gym; env = gym.make('cobot7_env:cobot7/TrackLine-v0'); "
            "env.reset(seed=0); env.close(); print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr[-2000:]


# --- resources ----------------------------------------------------------------------------------

def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def test_make_close_cycles_leave_no_client_or_memory():
    import pybullet

    def cycle(i):
        env = _make("cobot7/TrackLine-v0")
        env.reset(seed=i)
        env.step(np.full(7, 0.1 * (i % 3 - 1), np.float32))
        client = env.unwrapped.robot.sim.client._client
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
    env = _make("cobot7/Reach-v0")
    env.close()
    env.close()


# --- action validation ------------------------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("bad, word", [("nan", "non-finite"), ("inf", "non-finite"),
                                       ("long", "shape"), ("batch", "shape")])
def test_bad_action_raises(mode, bad, word):
    env = _make("cobot7/TrackLine-v0", control=mode)
    env.reset(seed=0)
    robot = env.unwrapped.robot
    n = robot.action_size
    action = {"nan": np.r_[np.nan, np.zeros(n - 1)], "inf": np.r_[np.zeros(n - 1), np.inf],
              "long": np.zeros(n + 1), "batch": np.zeros((1, n))}[bad]
    q_before, tick = robot._state()[0], robot.tick
    with pytest.raises(ValueError, match=word):
        env.step(action)
    assert robot.tick == tick
    np.testing.assert_array_equal(robot._state()[0], q_before)  # nothing reached PyBullet
    env.close()


def test_action_outside_box_is_clipped():
    a, b = _make("cobot7/TrackLine-v0"), _make("cobot7/TrackLine-v0")
    a.reset(seed=0)
    b.reset(seed=0)
    oa = a.step(np.full(7, 5.0))[0]
    ob = b.step(np.ones(7))[0]
    np.testing.assert_array_equal(oa, ob)
    a.close()
    b.close()


# --- the expert ---------------------------------------------------------------------------------

def _expert_episode(env, seed):
    expert = Expert(env)
    obs, info = env.reset(seed=seed)
    worst, done = info["position_error_m"], False
    while not done:
        action, _ = expert.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        worst, done = max(worst, info["position_error_m"]), terminated or truncated
    return worst, terminated, info


def test_expert_residual_tracks_line():
    env = _make("cobot7/TrackLine-v0", control="residual")
    worst, terminated, info = _expert_episode(env, 0)
    env.close()
    assert not terminated and info["time_s"] == pytest.approx(3.0)
    assert worst <= 1e-4, worst


@pytest.mark.parametrize("mode, tol", [("torque", 1e-4), ("task", 1e-4)])
@pytest.mark.parametrize("env_id", ["cobot7/TrackCircle-v0", "cobot7/TrackRandom-v0"])
def test_expert_tracks_other_modes(env_id, mode, tol):
    env = _make(env_id, control=mode)
    worst, terminated, _ = _expert_episode(env, 1)
    env.close()
    assert not terminated and worst <= tol, worst


def test_expert_reach_success_rate():
    env = _make("cobot7/Reach-v0")
    successes = sum(_expert_episode(env, seed)[2]["is_success"] for seed in range(100))
    env.close()
    assert successes >= 99


@pytest.mark.parametrize("mode", ["residual", "task"])
def test_expert_reach_other_modes(mode):
    env = _make("cobot7/Reach-v0", control=mode)
    assert all(_expert_episode(env, seed)[2]["is_success"] for seed in range(5))
    env.close()


def test_expert_with_sb3_evaluate_policy():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(_make("cobot7/TrackLine-v0", control="torque"))
    mean_reward, _ = evaluate_policy(Expert(env), env, n_eval_episodes=1)
    env.close()
    assert mean_reward > 0.99 * 300  # alive bonus 1 per step minus tiny error/effort terms


def test_expert_residual_with_payload_mismatch_degrades_but_holds():
    env = _make("cobot7/TrackLine-v0", control="residual", payload_mass=2.0, joint_friction=0.5)
    worst, terminated, _ = _expert_episode(env, 0)
    env.close()
    assert not terminated and 1e-4 < worst < 2e-2


def test_record_expert_episodes(tmp_path):
    path = tmp_path / "expert.npz"
    summary = record_expert_episodes("cobot7/Reach-v0", path, n_episodes=3, seed=5, control="task")
    data = np.load(path)
    n = int(data["episode_lengths"].sum())
    assert data["actions"].shape == (n, 6) and data["observations.observation"].shape == (n, REACH_OBS_SIZE)
    assert data["rewards"].shape == data["terminated"].shape == data["truncated"].shape == (n,)
    assert data["episode_starts"].sum() == 3 and data["truncated"].sum() == 3
    assert summary["episode_success"].tolist() == [1.0, 1.0, 1.0]
    assert [p.name for p in tmp_path.iterdir()] == ["expert.npz"]  # no temporary file left


def test_expert_rejects_other_envs():
    with pytest.raises(TypeError, match="cobot7"):
        Expert(gym.make("CartPole-v1"))


# --- rewards ------------------------------------------------------------------------------------

@pytest.mark.parametrize("env_id, kwargs", [(i, {}) for i in ENV_IDS] + [("cobot7/Reach-v0", {"reward_type": "sparse"})])
def test_reward_sum(env_id, kwargs):
    env = _make(env_id, **kwargs)
    env.action_space.seed(0)
    env.reset(seed=0)
    for _ in range(30):
        _, reward, terminated, truncated, info = env.step(0.3 * env.action_space.sample())
        terms = {k: v for k, v in info.items() if k.startswith("reward_")}
        assert terms and reward == pytest.approx(sum(terms.values()), abs=1e-12)
        if terminated or truncated:
            break
    env.close()


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_compute_reward_batched_matches_step(reward_type):
    env = _make("cobot7/Reach-v0", reward_type=reward_type, control="task")
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    rewards, achieved, infos = [], [], []
    for _ in range(10):  # gentle seeded twists: no joint-limit violation in these 10 steps
        obs, reward, terminated, _, info = env.step(0.2 * env.action_space.sample())
        assert not terminated
        rewards.append(reward)
        achieved.append(obs["achieved_goal"])
        infos.append(info)
    batch = env.unwrapped.compute_reward(np.array(achieved), np.tile(obs["desired_goal"], (10, 1)), np.array(infos))
    np.testing.assert_array_equal(batch, rewards)
    relabelled = env.unwrapped.compute_reward(np.array(achieved), np.array(achieved), np.array(infos))
    if reward_type == "sparse":
        np.testing.assert_array_equal(relabelled, 0.0)
    env.close()


def test_reward_weights_are_stored_and_used():
    env = _make("cobot7/TrackLine-v0", reward_position_weight=0.0, reward_alive_weight=2.5)
    assert env.unwrapped.task._reward_alive_weight == 2.5
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(7))
    assert info["reward_position"] == 0.0 and info["reward_alive"] == 2.5
    env.close()


def test_joint_limit_violation_terminates_with_reason():
    env = _make("cobot7/TrackLine-v0")
    env.reset(seed=0)
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(np.ones(7))
        if terminated:
            break
    env.close()
    assert terminated and not truncated and info["termination_reason"] == "joint_limit"
    assert info["joint_limit_margin"] < 0 and info["reward_alive"] == 0.0


@pytest.mark.parametrize("env_id, steps", [("cobot7/TrackLine-v0", 300), ("cobot7/TrackCircle-v0", 500),
                                           ("cobot7/TrackRandom-v0", 400), ("cobot7/Reach-v0", 200)])
def test_truncation_by_registered_time_limit(env_id, steps):
    assert gym.spec(env_id).max_episode_steps == steps


# --- plant mismatch -----------------------------------------------------------------------------

def test_randomize_draws_per_reset_and_follows_seed():
    env = _make("cobot7/TrackLine-v0", randomize={"payload_mass": (0.5, 2.0), "joint_friction": (0.0, 0.3)})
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
        _make("cobot7/TrackLine-v0", randomize={"gravity": (0, 1)})


# --- rendering ----------------------------------------------------------------------------------

@pytest.mark.parametrize("env_id", ["cobot7/TrackRandom-v0", "cobot7/Reach-v0"])
def test_render_rgb_array(env_id):
    env = _make(env_id, render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (64, 96, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.reset(seed=1)  # markers move, no new bodies
    assert env.render().shape == (64, 96, 3)
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(_make("cobot7/TrackLine-v0", render_mode="rgb_array", width=64, height=48),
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
        _make("cobot7/TrackLine-v0", render_mode="human")


# --- docstrings ---------------------------------------------------------------------------------

HEADINGS = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State",
            "Episode End", "Arguments", "Version History")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_docstring_matches_code(env_id):
    env = _make(env_id).unwrapped
    doc = inspect.getdoc(type(env))
    positions = [doc.index(f"## {h}") for h in HEADINGS]
    assert positions == sorted(positions)
    assert str(env.observation_space) in doc
    obs_section = doc[doc.index("## Observation Space"):doc.index("## Rewards")]
    last = max(int(m.group(2) or m.group(1)) for m in re.finditer(r"^\| (\d+)(?:-(\d+))? \|", obs_section, re.M))
    space = env.observation_space["observation"] if isinstance(env.observation_space, gym.spaces.Dict) \
        else env.observation_space
    assert last + 1 == space.shape[0]
    args_section = doc[doc.index("## Arguments"):doc.index("## Version History")]
    rows = dict(re.findall(r"^\| `(\w+)` \| `(.*?)` \|", args_section, re.M))
    params = {n: p.default for n, p in inspect.signature(type(env).__init__).parameters.items() if n != "self"}
    assert list(rows) == list(params)
    for name, default in params.items():
        assert rows[name] == repr(default), name
    assert env_id in doc
    env.close()


@pytest.mark.parametrize("cls, registered", [(TrackEnv, "cobot7/TrackLine-v0"), (ReachEnv, "cobot7/Reach-v0")])
def test_registered_entry_points(cls, registered):
    spec = gym.spec(registered)
    module, name = spec.entry_point.split(":")
    assert (cls.__module__, cls.__name__) == (module, name)


def test_compute_reward_without_info_terms_says_what_is_missing():
    env = gym.make("cobot7/Reach-v0", control="task", reward_type="dense")
    try:
        obs, _ = env.reset(seed=0)
        with pytest.raises(KeyError, match="copy_info_dict"):
            env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], {})
    finally:
        env.close()
