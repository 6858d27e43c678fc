"""Expert (envs/expert.py): tracking and success in every mode, SB3 use, recording, mismatch."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from cobot7_env.envs.arm import Arm, ArmConfig
from cobot7_env.envs.core import Cobot7Env, ResetNeeded
from cobot7_env.envs.expert import Expert, record_expert_episodes
from cobot7_env.envs.mismatch import PlantMismatch
from cobot7_env.model import Model
from cobot7_env.tasks.reach import OBS_SIZE as REACH_OBS_SIZE
from cobot7_env.tasks.track import TrackTask

from ._util import expert_episode, make


def test_expert_residual_tracks_line():
    env = make("cobot7/TrackLine-v0", control="residual")
    worst, terminated, info = expert_episode(env, 0)
    env.close()
    assert not terminated and info["time_s"] == pytest.approx(3.0)
    assert worst <= 1e-4, worst


@pytest.mark.parametrize("mode, tol", [("torque", 1e-4), ("task", 1e-4)])
@pytest.mark.parametrize("env_id", ["cobot7/TrackCircle-v0", "cobot7/TrackRandom-v0"])
def test_expert_tracks_other_modes(env_id, mode, tol):
    env = make(env_id, control=mode)
    worst, terminated, _ = expert_episode(env, 1)
    env.close()
    assert not terminated and worst <= tol, worst


@pytest.mark.slow  # 100 whole episodes (test_expert_reach_other_modes runs 5 a mode in the fast lane)
def test_expert_reach_success_rate():
    env = make("cobot7/Reach-v0")
    successes = sum(expert_episode(env, seed)[2]["is_success"] for seed in range(100))
    env.close()
    assert successes >= 99


@pytest.mark.parametrize("mode", ["residual", "task"])
def test_expert_reach_other_modes(mode):
    env = make("cobot7/Reach-v0", control=mode)
    assert all(expert_episode(env, seed)[2]["is_success"] for seed in range(5))
    env.close()


def test_expert_with_sb3_evaluate_policy():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(make("cobot7/TrackLine-v0", control="torque"))
    mean_reward, _ = evaluate_policy(Expert(env), env, n_eval_episodes=1)
    env.close()
    assert mean_reward > 0.99 * 300  # alive bonus 1 per step minus tiny error/effort terms


def _line_on(plant: str, physics_hz: float = 1000.0, **mismatch) -> gym.Env:
    model = Model.default()
    arm = Arm(model, ArmConfig(control="residual", physics_hz=physics_hz), PlantMismatch(**mismatch), plant=plant)
    return gym.wrappers.TimeLimit(Cobot7Env(arm, TrackTask(model, "line", arm.dt)), 300)


@pytest.mark.slow  # five whole episodes, one of them at 10 kHz
def test_expert_residual_with_payload_mismatch_degrades_but_holds():
    # The same closed loop on two engines that integrate the same rigid-body model: PyBullet
    # (semi-implicit Euler) and the model's RK4 (the friction split off and integrated exactly in
    # both). What they may disagree by is their integration error: on the nominal plant below the
    # nominal tracking error itself (both track to a few um); under the friction PyBullet's first-
    # order error grows to ~3e-5 m, which its own 10 kHz run measures (the ideal plant's is 4e-7).
    # So the mismatched worst error must agree across engines to twice the nominal error plus
    # that, while the unknown 2 kg payload and friction raise it far above the nominal one.
    kwargs = dict(payload_mass=2.0, joint_friction=0.5)
    env = make("cobot7/TrackLine-v0", control="residual", **kwargs)
    worst, terminated, _ = expert_episode(env, 0)
    env.close()
    nominal = [expert_episode(_line_on(p), 0)[0] for p in ("pybullet", "ideal")]
    ideal, ideal_terminated, _ = expert_episode(_line_on("ideal", **kwargs), 0)
    fine, _, _ = expert_episode(_line_on("pybullet", 10_000.0, **kwargs), 0)
    assert not terminated and not ideal_terminated
    assert abs(worst - ideal) <= 2 * max(nominal) + abs(worst - fine), (worst, ideal, fine, nominal)
    assert abs(fine - ideal) <= 2 * max(nominal), (fine, ideal)  # PyBullet converges to the RK4's
    assert worst > 100 * max(nominal), (worst, nominal)  # the mismatch shows (~1.8 cm vs ~5 um)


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


def test_expert_batched_and_count_checks():
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: make("cobot7/TrackLine-v0", control="torque") for _ in range(2)])
    obs = venv.reset()
    expert = Expert(venv)
    actions, _ = expert.predict(obs)
    assert actions.shape == (2, 7)
    with pytest.raises(ValueError, match="observation"):
        expert.predict(obs[0])
    venv.close()


@pytest.mark.parametrize("env_id", ["cobot7/Reach-v0", "cobot7/TrackLine-v0"])
def test_the_expert_acts_on_camera_observations_as_on_the_state(env_id):
    # obs_mode "rgb" leaves the joint state out: the expert acts on the state observation its env
    # made beside the pictures, so its episode is the state env's, step for step
    def run(obs_mode: str, batched: bool = False):
        env = make(env_id, control="task", obs_mode=obs_mode, image_size=36, obs_noise_std=1e-3)
        expert = Expert(env)
        obs, _ = env.reset(seed=5)
        actions = []
        for _ in range(15):
            if batched:  # a VecEnv's batch of one
                a = expert.predict({k: np.asarray(v)[None] for k, v in obs.items()})[0][0]
            else:
                a = expert.predict(obs)[0]
            actions.append(a)
            obs, *_ = env.step(a)
        env.close()
        return np.array(actions)

    state = run("state")
    np.testing.assert_array_equal(run("rgb"), state)
    np.testing.assert_array_equal(run("rgb", batched=True), state)
    env = make(env_id, obs_mode="rgb", image_size=36)
    with pytest.raises(ResetNeeded, match="call reset"):
        Expert(env).predict(env.observation_space.sample())
    env.close()
