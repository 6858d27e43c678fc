"""joint_limits (issue 16, item 4): "terminate" (the v0 default) ends the episode at a limit;
"enforce" has the plant's limit stops hold the joints, pays reward_limit_contact per joint on a stop
and ends the episode only on a non-finite state, so that random torques run whole episodes."""
from __future__ import annotations

import importlib.util
import inspect

import numpy as np
import pytest

from cobot7_env.envs import ENV_IDS
from cobot7_env.envs.arm import Arm, ArmConfig
from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError
from cobot7_env.model import Model
from cobot7_env.plants import base as plants
from cobot7_env.tasks.reach import ReachRewardWeights
from cobot7_env.tasks.track import TrackRewardWeights

from ._util import make

#: How far past a limit a joint may be at the end of a step under random full torques (no speed
#: limit), rad: the ideal plant and the FMU put it back on the limit (0); PyBullet's stop acts from
#: the tick after contact, so a joint passes it by up to one tick of travel at the ~400 rad/s the
#: light wrist joints reach (0.40 rad measured); MuJoCo's soft stop (time constant 2 ms) lets it in
#: by about speed x 2 ms / e (0.28 rad measured).
TOLERANCE_RAD = {"ideal": 0.0, "fmu": 0.0, "pybullet": 0.5, "mujoco": 0.4}
EPISODES = 2


@pytest.fixture(scope="module")
def cached_fmu(c_compiler):
    from cobot7_env.export import fmu as fmu_tools

    return fmu_tools.ensure_fmu()  # the user's cache: built once, not per env


def _plant(name, request):
    if name == "mujoco" and importlib.util.find_spec("mujoco") is None:
        pytest.skip("the mujoco extra is not installed")
    return request.getfixturevalue("cached_fmu") if name == "fmu" else None


def _episodes(env, n: int, seed: int = 0):
    """Yield (q, reward, terminated, truncated, info) of n episodes of seeded random actions."""
    env.action_space.seed(seed)
    for k in range(n):
        env.reset(seed=seed + k)
        done = False
        while not done:
            _, reward, terminated, truncated, info = env.step(env.action_space.sample())
            done = terminated or truncated
            yield env.unwrapped.robot.q, reward, terminated, truncated, info


@pytest.mark.parametrize("plant", [p.name for p in plants.BUILTIN])
@pytest.mark.parametrize("env_id", ["cobot7/TrackLine-v0", "cobot7/Reach-v0"])
def test_enforce_holds_the_joints_and_runs_whole_episodes(env_id, plant, request):
    fmu_path = _plant(plant, request)
    env = make(env_id, control="torque", plant=plant, joint_limits="enforce")
    if fmu_path is not None:  # the cached FMU instead of one built for this env
        env.unwrapped.robot.plant_options["fmu_path"] = fmu_path
    model, weight = env.unwrapped.model, env.unwrapped.task.weights.limit_contact
    lengths, steps, contacts, worst = [], 0, 0, 0.0
    for q, reward, terminated, truncated, info in _episodes(env, EPISODES):
        steps += 1
        worst = max(worst, float(np.max(np.maximum(q - model.q_max, model.q_min - q))))
        assert not terminated and info["termination_reason"] == ""
        assert info["reward_limit_contact"] == -weight * info["limit_contacts"]
        contacts += info["limit_contacts"]
        if truncated:
            lengths.append(steps)
            steps = 0
    env.close()
    limit = env.spec.max_episode_steps
    assert np.mean(lengths) >= 0.8 * limit and lengths == [limit] * EPISODES
    assert contacts > 0  # random torques do drive the joints onto their stops
    assert worst <= TOLERANCE_RAD[plant], worst


@pytest.mark.parametrize("env_id", ["cobot7/TrackLine-v0", "cobot7/Reach-v0"])
def test_terminate_still_ends_the_episode_at_a_limit(env_id):
    env = make(env_id, control="torque")
    assert env.unwrapped.robot.joint_limits == "terminate"  # the v0 default
    for _, _, terminated, truncated, info in _episodes(env, 1):
        assert "limit_contacts" not in info and "reward_limit_contact" not in info
    assert terminated and not truncated and info["termination_reason"] == "joint_limit"
    assert info["time_s"] < 0.5
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_non_finite_state_still_terminates(env_id):
    env = make(env_id, plant="ideal", joint_limits="enforce")
    env.reset(seed=0)
    plant = env.unwrapped.robot.plant
    plant.state = lambda: (np.full(7, np.nan), np.zeros(7))
    _, reward, terminated, _, info = env.step(np.zeros(7))
    assert terminated and info["termination_reason"] == "non_finite_state" and np.isfinite(reward)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_reward_term_is_in_info_and_in_the_reward(env_id):
    env = make(env_id, plant="ideal", joint_limits="enforce", reward_limit_contact_weight=2.5)
    _, info = env.reset(seed=0)
    assert info["reward_limit_contact"] == 0.0 and info["limit_contacts"] == 0
    assert "limit_contact" in env.unwrapped.task.reward_terms
    robot = env.unwrapped.robot
    q0 = robot.q.copy()
    q0[[0, 4]] = robot.model.q_max[0], robot.model.q_min[4]  # two joints on their stops, at rest
    robot.plant.reset(q0)
    robot.q, robot.qd = robot.plant.state()
    _, reward, _, _, info = env.step(np.zeros(7))
    assert info["limit_contacts"] >= 1 and info["reward_limit_contact"] == -2.5 * info["limit_contacts"]
    terms = sum(v for k, v in info.items() if k.startswith("reward_"))
    assert reward == pytest.approx(terms, abs=1e-12)
    env.close()


@pytest.mark.parametrize("reward_type", ["dense", "sparse"])
def test_reach_compute_reward_includes_the_contacts(reward_type):
    """HER recomputes the step's reward from the goals and the info: with the contact term too."""
    env = make("cobot7/Reach-v0", control="torque", plant="ideal", joint_limits="enforce", reward_type=reward_type)
    env.action_space.seed(0)
    env.reset(seed=0)
    contacts = 0
    for _ in range(30):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        contacts += info["limit_contacts"]
        assert env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == reward
    assert contacts > 0
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("value, exc, words", [
    ("clamp", Cobot7ValueError, ["joint_limits", "'clamp'", "'terminate', 'enforce'"]),
    (1, Cobot7TypeError, ["joint_limits", "1", "str"]),
])
def test_bad_values_are_named(env_id, value, exc, words):
    with pytest.raises(exc) as info:
        make(env_id, joint_limits=value)
    assert all(w in str(info.value) for w in words), str(info.value)


def test_arm_config_and_plant_options():
    model = Model.default()
    with pytest.raises(Cobot7ValueError, match="joint_limits: expected one of"):
        ArmConfig(joint_limits="clamp")
    enforce = ArmConfig(joint_limits="enforce")
    assert Arm(model, enforce, plant="ideal").plant_options == {"limit_stops": True}
    assert Arm(model, ArmConfig(), plant="ideal").plant_options == {}  # "terminate": the plant's defaults
    with pytest.raises(Cobot7ValueError, match="limit_stops=False contradicts joint_limits='enforce'"):
        Arm(model, enforce, plant="ideal", plant_options={"limit_stops": False})


def test_a_plant_without_limit_stops_is_refused_under_enforce(monkeypatch):
    monkeypatch.setitem(plants._REGISTRY, "free", lambda model, dt=1e-3: None)
    with pytest.raises(Cobot7ValueError, match="plant 'free' takes no limit_stops"):
        Arm(Model.default(), ArmConfig(joint_limits="enforce"), plant="free")


def test_signature_defaults():
    from cobot7_env.envs.reach import ReachEnv
    from cobot7_env.envs.track import TrackEnv

    for cls, weights in ((TrackEnv, TrackRewardWeights()), (ReachEnv, ReachRewardWeights())):
        params = inspect.signature(cls.__init__).parameters
        assert params["joint_limits"].default == "terminate"
        assert params["reward_limit_contact_weight"].default == weights.limit_contact == 1.0
