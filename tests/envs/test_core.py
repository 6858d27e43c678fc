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
        if b.step(b.action_space.sample())[2]:  # b moves wildly in between a's steps
            b.reset()  # (terminated: a step would raise ResetNeeded)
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


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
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


@pytest.mark.slow  # a soak: many make/close cycles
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
    clients = {cycle(i) for i in range(250)}
    grown = _rss_mb() - rss0
    for c in clients | set(range(max(clients) + 8)):
        assert pybullet.getConnectionInfo(physicsClientId=c)["isConnected"] == 0
    assert grown < 15.0, f"RSS grew by {grown:.1f} MB over 250 make/close cycles"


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


def test_render_rgb_array_on_the_ideal_plant_is_pybullets_frame_of_its_state():
    # the ideal plant draws through a render-only PyBullet scene posed at its state: at the same
    # joint state (the reset pose) its frame is the PyBullet plant's, to the byte
    frames = []
    for plant in ("ideal", "pybullet"):
        env = make("cobot7/TrackLine-v0", plant=plant, render_mode="rgb_array", width=80, height=60)
        env.reset(seed=4)
        frames.append(env.render())
        env.close()
    assert frames[0].shape == (60, 80, 3) and frames[0].std() > 5
    np.testing.assert_array_equal(frames[0], frames[1])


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


# --- copies: pickle, copy.deepcopy, cloudpickle -------------------------------------------------

def _pickle_copy(env):
    import pickle

    return pickle.loads(pickle.dumps(env))


def _cloudpickle_copy(env):
    import cloudpickle

    return cloudpickle.loads(cloudpickle.dumps(env))


def _deep_copy(env):
    import copy

    return copy.deepcopy(env)


COPIES = {"pickle": _pickle_copy, "deepcopy": _deep_copy, "cloudpickle": _cloudpickle_copy}
# Noise and a randomised plant: the copy must carry np_random and the episode's mismatch draw.
MISMATCH = dict(torque_noise_std=0.01, obs_noise_std=1e-3, randomize={"payload_mass": (0.0, 1.0)})


def _run(env, actions) -> list:
    """What a run shows, in order: observations, rewards, flags, infos (resetting at episode ends)."""
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((flat(obs), reward, terminated, truncated, info))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((flat(obs), info))
    out.append(env.unwrapped.np_random.random())
    return out


def _assert_same_run(a, b):
    assert len(a) == len(b)
    for x, y in zip(a[:-1], b[:-1]):
        assert len(x) == len(y)  # both stepped, or both reset
        np.testing.assert_array_equal(x[0], y[0], strict=True)  # observations, bit for bit
        assert x[1:-1] == y[1:-1]  # reward, terminated, truncated
        info_x, info_y = x[-1], y[-1]
        assert list(info_x) == list(info_y)
        for k in info_x:
            assert info_x[k] == info_y[k] and type(info_x[k]) is type(info_y[k]), k
    assert a[-1] == b[-1]  # and np_random is where the original's is


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_copy_mid_episode_continues_identically(env_id, mode, how):
    env = make(env_id, control=mode, **MISMATCH)
    env.action_space.seed(1)
    env.reset(seed=3)
    for _ in range(7):  # small actions: the episode goes on (torque mode's 0.3 hits a limit in 6 steps)
        assert not env.step(0.05 * env.action_space.sample())[2]
    copy_ = COPIES[how](env)
    try:
        assert copy_.unwrapped.robot.tick == env.unwrapped.robot.tick == 70
        actions = [0.3 * env.action_space.sample() for _ in range(25)]
        _assert_same_run(_run(env, actions), _run(copy_, actions))
        # ... and on into the next episode: the reset draws from the copied np_random alike.
        np.testing.assert_array_equal(flat(env.reset()[0]), flat(copy_.reset()[0]), strict=True)
        _assert_same_run(_run(env, actions[:5]), _run(copy_, actions[:5]))
    finally:
        copy_.close()
        env.close()


def _arm_state(env) -> tuple:
    robot = env.unwrapped.robot
    q, qd = robot.plant.state()
    return (q.tobytes(), qd.tobytes(), robot.tick, repr(env.unwrapped.np_random.bit_generator.state),
            robot.mode.action.tobytes())


@pytest.mark.parametrize("how", COPIES)
def test_copy_is_independent(how):
    env = make("cobot7/TrackLine-v0", control="task", obs_noise_std=1e-3)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.full(6, 0.2, np.float32))
    before = _arm_state(env)
    copy_ = COPIES[how](env)
    assert copy_.unwrapped.robot.plant.sim.client._client != env.unwrapped.robot.plant.sim.client._client
    for _ in range(5):
        copy_.step(np.full(6, -0.5, np.float32))
    copy_.reset(seed=1)
    copy_.step(np.full(6, -0.5, np.float32))
    assert _arm_state(env) == before  # stepping and resetting the copy left the original alone
    copy_.close()
    assert _arm_state(env) == before
    obs, *_ = env.step(np.zeros(6, np.float32))  # closing the copy left the original's client open
    assert np.isfinite(obs).all() and env.unwrapped.robot.tick == 40
    env.close()


def test_copy_before_reset_and_after_close():
    env = make("cobot7/Reach-v0")
    fresh = _pickle_copy(env)  # no plant yet: nothing to rebuild
    assert fresh.unwrapped.robot.plant is None
    np.testing.assert_array_equal(flat(fresh.reset(seed=4)[0]), flat(env.reset(seed=4)[0]), strict=True)
    env.close()
    closed = _deep_copy(env)
    assert closed.unwrapped.robot.plant is None
    closed.reset(seed=4)  # a closed env's copy reopens on reset, as the original does
    closed.close()
    fresh.close()


def test_copy_renders_as_the_original():
    env = make("cobot7/TrackCircle-v0", render_mode="rgb_array", width=96, height=72)
    env.reset(seed=0)
    env.step(np.full(7, 0.05, np.float32))
    copy_ = _pickle_copy(env)
    try:
        np.testing.assert_array_equal(copy_.render(), env.render())  # its own markers, same view
        copy_.reset()
        copy_.step(np.zeros(7, np.float32))  # resets move the copy's markers, not the original's
        assert len(copy_.unwrapped._markers) == len(env.unwrapped._markers)
    finally:
        copy_.close()
        env.close()


def test_pickle_is_small_for_the_paper_paths():
    import pickle

    env = make("cobot7/TrackCircle-v0")
    env.reset(seed=0)
    blob = pickle.dumps(env)
    env.close()
    assert len(blob) < 50_000  # the paper case's reference pickles as its cache key, not 1.7 MB of arrays


# --- reset info and dt ------------------------------------------------------------------------

@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("env_id, kwargs", [(env_id, {}) for env_id in ENV_IDS]
                         + [("cobot7/Reach-v0", {"reward_type": "sparse"})])
def test_reset_info_has_the_step_info_keys(env_id, kwargs, mode):
    env = make(env_id, control=mode, **kwargs)
    _, reset_info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(np.zeros(env.action_space.shape, np.float32))
    env.close()
    assert list(reset_info) == list(step_info)
    assert all(reset_info[k] == 0.0 for k in reset_info if k.startswith("reward_"))


@pytest.mark.parametrize("rate, dt", [(100.0, 0.01), (50.0, 0.02), (1000.0, 0.001)])
def test_dt_is_the_action_period(rate, dt):
    env = make("cobot7/TrackLine-v0", action_rate_hz=rate)
    assert env.unwrapped.dt == pytest.approx(dt, abs=1e-15)
    assert env.unwrapped.metadata["render_fps"] == round(1.0 / dt)
    env.close()


# --- render_mode="human" under a virtual X server -----------------------------------------------

_HUMAN_SCRIPT = r"""
import copy, json, sys
import numpy as np
from PIL import ImageGrab
import gymnasium as gym
import cobot7_env.envs

display = sys.argv[1]
blank = np.asarray(ImageGrab.grab(xdisplay=display))
env = gym.make("cobot7/TrackCircle-v0", render_mode="human")
env.reset(seed=0)
for _ in range(5):
    obs, reward, terminated, truncated, info = env.step(np.full(7, 0.05, np.float32))
assert env.render() is None
grab = np.asarray(ImageGrab.grab(xdisplay=display))
view = grab[200:600, 300:700]  # the middle of the GUI's 3D view (GL-drawn: the arm, its path)
try:
    copy.deepcopy(env)
    second_gui = "opened"
except RuntimeError as exc:
    second_gui = str(exc)
env.close()
print("RESULT " + json.dumps({
    "tick": env.unwrapped.robot.tick, "finite": bool(np.isfinite(obs).all()),
    "shape": list(grab.shape), "colours": int(len(np.unique(grab.reshape(-1, grab.shape[-1]), axis=0))),
    "std": float(grab.std()), "changed": float(np.mean(np.any(grab != blank, axis=-1))),
    "view_colours": int(len(np.unique(view.reshape(-1, view.shape[-1]), axis=0))),
    "second_gui": second_gui}))
"""


@pytest.fixture(scope="module")
def xvfb_display():
    """A virtual X server on a free display (Xvfb -displayfd picks it): its name, e.g. ":1"."""
    import shutil
    import subprocess

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb; .ci/run installs it): "
                    "render_mode='human' needs an X display")
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(write_fd), "-screen", "0", "1024x768x24",
                             "-nolisten", "tcp"], pass_fds=(write_fd,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as fh:
            number = fh.readline().strip()  # written once the server accepts connections
        if not number:
            pytest.fail(f"Xvfb exited ({proc.wait(5)}) before it named its display")
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(10)


@pytest.mark.slow  # starts an X server
def test_render_human_under_xvfb(xvfb_display):
    import json
    import subprocess
    import sys

    # In a subprocess: a GL crash in PyBullet's GUI must not take pytest with it.
    env = {**os.environ, "DISPLAY": xvfb_display}
    env.pop("WAYLAND_DISPLAY", None)
    proc = subprocess.run([sys.executable, "-c", _HUMAN_SCRIPT, xvfb_display], env=env,
                          capture_output=True, text=True, timeout=300)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, f"rc {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    result = json.loads(lines[-1][len("RESULT "):])
    assert result["tick"] == 50 and result["finite"]
    assert result["shape"][:2] == [768, 1024]
    # The GUI drew something: not a uniform (blank) screen, and not the empty root window.
    assert result["colours"] > 50 and result["std"] > 10.0, result
    assert result["changed"] > 0.5 and result["view_colours"] > 50, result
    assert "one local in-process GUI" in result["second_gui"], result


def test_copy_of_an_env_on_the_ideal_plant():
    import copy

    model = Model.default()
    arm = Arm(model, ArmConfig(control="residual"), plant="ideal")
    env = Cobot7Env(arm, TrackTask(model, "line", arm.dt))
    env.reset(seed=0)
    env.step(np.full(7, 0.1))
    copy_ = copy.deepcopy(env)
    assert copy_.robot.plant is not env.robot.plant and copy_.robot.model is copy_.task.model
    actions = [np.full(7, x) for x in (0.2, -0.1, 0.05)]
    _assert_same_run(_run(env, actions), _run(copy_, actions))
    env.close()
    copy_.close()
