"""The native vector env (envs/vector.py): the same bits as Gymnasium's SyncVectorEnv of the same envs
(observations, rewards, terminations, truncations, infos with their masks and dtypes) under the same
seeds and actions, for every ID and mode, the mismatch on and off, with episode ends inside; the
ideal-plant physics in one C call (counted), other plants stepped as SyncVectorEnv steps them; the
binding's threads give the same bits as one thread; bad input refused naming it."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import cobot7_env.envs  # noqa: F401  (registers the IDs)
from cobot7_env.envs import ENV_IDS, vector
from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError
from cobot7_env.model._core import _c7

#: The mismatch "on": payload, friction, torque and observation noise, randomised per reset.
MISMATCH = {"payload_mass": 1.0, "joint_friction": 0.5, "torque_noise_std": 0.02, "obs_noise_std": 0.001,
            "randomize": {"payload_mass": (0.0, 2.0)}}
#: All of it as ``cobot7 train --randomize`` draws it per reset (agents/config.py's RANDOMIZE): a torque
#: delay of 0-2 ticks (its arms out of the C call) and a joint-speed limit (the plant rebuilt for it).
MISMATCH_ALL = {**MISMATCH, "randomize": {"payload_mass": (0.0, 3.0), "joint_friction": (0.0, 1.5),
                                          "torque_delay_ticks": (0, 2), "joint_speed_limit": (1.5, 3.0)}}


@pytest.fixture
def calls(monkeypatch):
    """The arms each mode_ideal_step_many call ran, call by call."""
    seen: list[int] = []
    real = _c7.mode_ideal_step_many

    def spy(jobs, num_threads):
        seen.append(len(jobs))
        return real(jobs, num_threads)

    monkeypatch.setattr(_c7, "mode_ideal_step_many", spy)
    return seen


def _pair(env_id, n, autoreset_mode=AutoresetMode.NEXT_STEP, **kwargs):
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                          autoreset_mode=autoreset_mode, num_threads=2, **kwargs)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": autoreset_mode}, **kwargs)
    return native, sync


def _same(x, y, where):
    """Equal to the bit: arrays by dtype, shape and bytes; dicts key by key (infos, their masks)."""
    if isinstance(x, tuple):  # reset's (obs, info), step's five
        assert isinstance(y, tuple) and len(x) == len(y), where
        for i, (a, b) in enumerate(zip(x, y)):
            _same(a, b, f"{where}[{i}]")
    elif isinstance(x, dict):
        assert isinstance(y, dict) and list(x) == list(y), where
        for k in x:
            _same(x[k], y[k], f"{where}[{k!r}]")
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape, where
        if x.dtype == object:  # SAME_STEP's final_obs and final_info: arrays and dicts, or None
            for i, (a, b) in enumerate(zip(x, y)):
                _same(a, b, f"{where}[{i}]")
        else:
            assert x.tobytes() == y.tobytes(), where
    else:
        assert type(x) is type(y) and x == y, where


def _run(native, sync, steps, seed=7, scale=1.3):
    """Step both under the same random actions (some beyond [-1, 1]); returns the episode ends seen
    and the env steps that were steps (NEXT_STEP: not an autoreset)."""
    _same(native.reset(seed=seed), sync.reset(seed=seed), "reset")
    rng, ends, stepped = np.random.default_rng(seed), 0, 0
    done = np.zeros(native.num_envs, bool)
    for t in range(steps):
        a = rng.uniform(-scale, scale, native.action_space.shape).astype(np.float32)
        out = native.step(a)
        _same(out, sync.step(a), f"step {t}")
        stepped += int(np.sum(~done))
        done = out[2] | out[3]
        ends += int(np.sum(done))
    return ends, stepped


@pytest.mark.parametrize("control", ["torque", "residual", "task"])
@pytest.mark.parametrize("mismatch", [False, True], ids=["nominal", "mismatch"])
def test_native_equals_sync_to_the_bit(calls, control, mismatch):
    native, sync = _pair("cobot7/TrackLine-v0", 3, plant="ideal", control=control, max_episode_steps=25,
                         **(MISMATCH if mismatch else {}))
    ends, stepped = _run(native, sync, 120)
    assert ends >= 12  # every env's episodes ended inside, autoreset after
    assert sum(calls) == stepped and len(calls) <= 120 and calls[0] == 3  # one C call a step, every arm stepped
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP


@pytest.mark.parametrize("control", ["torque", "residual", "task"])
def test_a_torque_delay_and_a_speed_limit_step_as_sync_does(calls, control):
    """A delay line needs the ticks in Python: an arm with a delay is left out of the C call and
    steps as in SyncVectorEnv, the others in it; the delay drawn per reset (0, 1 or 2 ticks) mixes
    both within a step, and the joint-speed limit (the plant's qd_limit) holds in either."""
    native, sync = _pair("cobot7/TrackLine-v0", 3, plant="ideal", control=control, max_episode_steps=15,
                         joint_speed_limit=2.0, randomize={"torque_delay_ticks": (0, 2)})
    _same(native.reset(seed=5), sync.reset(seed=5), "reset")
    rng, stepped, mixed = np.random.default_rng(5), 0, 0
    for t in range(60):
        delays = [env.unwrapped.robot.torque_delay for env in native.envs]
        assert delays == [env.unwrapped.robot.torque_delay for env in sync.envs]
        due = native._autoreset_envs.copy()
        a = rng.uniform(-1.5, 1.5, native.action_space.shape).astype(np.float32)
        before = len(calls)
        _same(native.step(a), sync.step(a), f"step {t}")
        undelayed = sum(1 for d, r in zip(delays, due) if not r and d == 0)
        assert sum(calls[before:]) == undelayed  # the delayed arms were not in the call
        stepped += int(np.sum(~due))
        mixed += 0 < undelayed < int(np.sum(~due))
    assert mixed >= 5 and 0 < sum(calls) < stepped


@pytest.mark.slow  # every ID x mode (the mismatch on: off is the test above's): 12 pairs, ~1 s each
@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("control", ["torque", "residual", "task"])
def test_every_id_and_mode(calls, env_id, control):
    """The whole randomised mismatch, delay and speed limit included: some arms' steps in the C call,
    the delayed ones' in Python, the same bits."""
    native, sync = _pair(env_id, 3, plant="ideal", control=control, max_episode_steps=30, **MISMATCH_ALL)
    ends, stepped = _run(native, sync, 100, seed=11, scale=3.0)
    assert ends >= 6 and 0 < sum(calls) < stepped


def test_terminations_and_the_other_autoreset_modes(calls):
    """Full-scale torques end episodes on a joint limit (terminated) or a stop (enforce) early;
    SAME_STEP (final_obs, final_info) and NEXT_STEP alike."""
    for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        native, sync = _pair("cobot7/Reach-v0", 2, mode, plant="ideal", control="torque", max_episode_steps=80)
        assert native.metadata["autoreset_mode"] == mode
        _run(native, sync, 60, seed=2, scale=5.0)
    native, sync = _pair("cobot7/Reach-v0", 2, plant="ideal", control="torque", joint_limits="enforce")
    _run(native, sync, 40, seed=3, scale=5.0)


def test_the_disabled_autoreset_mode_with_a_reset_mask(calls):
    """DISABLED: the caller resets the ended envs (reset_mask); the others go on in the C call."""
    native, sync = _pair("cobot7/TrackLine-v0", 3, AutoresetMode.DISABLED, plant="ideal", control="residual",
                         max_episode_steps=7)
    _same(native.reset(seed=4), sync.reset(seed=4), "reset")
    rng, masked = np.random.default_rng(4), 0
    for t in range(40):
        a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
        out = native.step(a)
        _same(out, sync.step(a), f"step {t}")
        done = out[2] | out[3]
        if t == 2:  # env 0 started over early: from here the envs' episodes end at different steps
            done = np.array([True, False, False])
        if done.any():
            masked += int(0 < done.sum() < 3)
            # each its own options: SyncVectorEnv.reset pops reset_mask out of the dict
            _same(native.reset(seed=t, options={"reset_mask": done}),
                  sync.reset(seed=t, options={"reset_mask": done}), f"reset {t}")
    assert masked >= 5 and sum(calls) == 3 * 40 and native.metadata["autoreset_mode"] == AutoresetMode.DISABLED


def test_spaces_seeding_and_threads_match():
    native, sync = _pair("cobot7/Reach-v0", 4, plant="ideal", control="task")
    assert native.single_observation_space == sync.single_observation_space
    assert native.observation_space == batch_space(native.single_observation_space, 4) == sync.observation_space
    assert native.action_space == sync.action_space and native.num_envs == 4
    assert native.num_threads == 2 and vector.default_threads() >= 1
    # env i is seeded s + i: the native env's env 2 starts where a single env seeded 9 + 2 does
    obs, _ = native.reset(seed=9)
    single, _ = gym.make("cobot7/Reach-v0", plant="ideal", control="task").reset(seed=11)
    assert set(obs) == set(single) and all(obs[k][2].tobytes() == single[k].tobytes() for k in single)
    # one thread and eight: the same bits
    one = gym.make_vec("cobot7/TrackLine-v0", 5, vectorization_mode="vector_entry_point", plant="ideal",
                       control="residual", num_threads=1)
    many = gym.make_vec("cobot7/TrackLine-v0", 5, vectorization_mode="vector_entry_point", plant="ideal",
                        control="residual", num_threads=8)
    _run(one, many, 30)


def test_another_plant_steps_as_sync_does(calls):
    pytest.importorskip("pybullet")
    native, sync = _pair("cobot7/TrackLine-v0", 2, plant="pybullet", control="residual", max_episode_steps=10)
    _run(native, sync, 15)
    assert calls == []  # no arm on the ideal plant: no C call


def test_bad_input_is_refused_naming_it():
    with pytest.raises(Cobot7ValueError, match=r"num_threads: expected None or an int in \[1, 256\], got 0"):
        gym.make_vec("cobot7/Reach-v0", 2, vectorization_mode="vector_entry_point", num_threads=0)
    with pytest.raises(Cobot7TypeError, match=r"num_threads: .*got 2.0 \(float\)"):
        gym.make_vec("cobot7/Reach-v0", 2, vectorization_mode="vector_entry_point", num_threads=2.0)
    with pytest.raises(Cobot7ValueError, match=r"num_envs: expected an int >= 1, got 0"):
        vector.NativeVectorEnv("cobot7/Reach-v0", 0)
    with pytest.raises(Cobot7ValueError, match=r"autoreset_mode: expected an AutoresetMode or one of "
                                               r"\('NextStep', 'SameStep', 'Disabled'\), got 'bogus'"):
        gym.make_vec("cobot7/Reach-v0", 2, vectorization_mode="vector_entry_point", autoreset_mode="bogus")
    assert gym.make_vec("cobot7/Reach-v0", 1, vectorization_mode="vector_entry_point",
                        autoreset_mode="SameStep").autoreset_mode == AutoresetMode.SAME_STEP
    # a bad action of one env: refused before any arm moves, so the run goes on as sync's
    native, sync = _pair("cobot7/TrackLine-v0", 2, plant="ideal", control="residual")
    _same(native.reset(seed=1), sync.reset(seed=1), "reset")
    bad = np.zeros((2, 7), np.float32)
    bad[1, 3] = np.nan
    with pytest.raises(Cobot7ValueError, match=r"action has non-finite entries \(NaN or inf\) at indices \[3\]"):
        native.step(bad)
    a = np.full((2, 7), 0.3, np.float32)
    _same(native.step(a), sync.step(a), "after the refused step")


def test_the_binding_refuses_shared_buffers_and_bad_jobs():
    env = gym.make("cobot7/TrackLine-v0", plant="ideal", control="residual")
    env.reset(seed=0)
    arm = env.unwrapped.robot
    args = arm.stage(np.zeros(7))
    with pytest.raises(ValueError, match=r"jobs 0 and 1 write the same memory"):
        _c7.mode_ideal_step_many([args, args], 2)
    with pytest.raises(TypeError, match=r"jobs\[0\] must be a tuple of mode_ideal_step's 12 arguments, got list"):
        _c7.mode_ideal_step_many([list(args)], 1)
    with pytest.raises(ValueError, match=r"num_threads must be an int >= 1, got 0"):
        _c7.mode_ideal_step_many([args], 0)
    # the call itself: mode_ideal_step's result
    (done, _), = _c7.mode_ideal_step_many([args], 1)
    assert done == arm.n_ticks
    arm.staged(done, 0)
    with pytest.raises(Cobot7ValueError, match=r"action: not the action of this step's stage\(\)"):
        env.step(np.ones(7, np.float32))


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("control", ["torque", "residual"])
@pytest.mark.parametrize("mismatch", [False, True], ids=["nominal", "mismatch"])
def test_mujoco_arms_step_as_sync_does(calls, env_id, control, mismatch):
    """MuJoCo's arms are not batched (BENCHMARKS.md: its batched stepping would not pay): the
    native env steps them as SyncVectorEnv does, the same bits through terminations (full-scale
    torques reach a joint limit), truncations and NEXT_STEP's autoresets; with the whole mismatch a
    payload drawn per reset rebuilds the plant, the friction is MuJoCo's joint damping, a torque
    delay steps its ticks in Python and the joint-speed limit is held after each mj_step."""
    pytest.importorskip("mujoco")
    native, sync = _pair(env_id, 3, plant="mujoco", control=control, max_episode_steps=40,
                         **(MISMATCH_ALL if mismatch else {}))
    _same(native.reset(seed=13), sync.reset(seed=13), "reset")
    rng, ended = np.random.default_rng(13), np.zeros(2, int)
    scale = np.array([[3.0], [0.05], [0.05]])  # env 0's full-scale torques end its episodes early
    for t in range(150):
        a = (scale * rng.uniform(-1.0, 1.0, native.action_space.shape)).astype(np.float32)
        out = native.step(a)
        _same(out, sync.step(a), f"step {t}")
        ended += [int(out[2].sum()), int((out[3] & ~out[2]).sum())]
    assert calls == []  # no arm on the ideal plant: no C call
    # (terminated, truncated): truncations in every case; terminations on a joint limit too under
    # the nominal torque mode (the mismatch's joint-speed limit keeps its arms inside their stops)
    assert ended[1] >= 2 and (control != "torque" or mismatch or ended[0] >= 3), ended
    assert all(env.unwrapped.robot._plan is None for env in native.envs)  # nothing staged, nothing left
