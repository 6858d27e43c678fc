"""The control modes' per-tick work in C (csrc/c7mode.c, envs/arm.py's compiled path) against the
numpy modes (``Arm.compiled = False``, the oracle): the same bytes of the state, observations,
rewards and infos over whole episodes, and clear errors from the bindings."""
from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from cobot7_env.envs.arm import Arm, ArmConfig
from cobot7_env.envs.modes import TaskMode
from cobot7_env.model import Model
from cobot7_env.model import kinematics as kin
from cobot7_env.model._core import _c7
from cobot7_env.plants import base as plants_base
from cobot7_env.plants.base import PlantBase, PlantInfo
from cobot7_env.plants.ideal import IdealPlant
from cobot7_env.tasks.track import TrackTask

from ._util import MODES, make

IDS = ("cobot7/TrackLine-v0", "cobot7/TrackCircle-v0", "cobot7/TrackRandom-v0", "cobot7/Reach-v0")
MISMATCH = {"payload_mass": 1.5, "joint_friction": 0.5, "torque_noise_std": 0.05}


def _episodes(env_id: str, compiled: bool, steps: int, seed: int, scale: float, declined: int = 0,
              plant_options=None, **kwargs) -> list:
    """Every step's bytes (q, qd, observation, reward, info, ends) under seeded random actions up to
    ``scale`` (beyond 1: clipped, saturating), resetting at the episode ends. Compiled, the numpy
    torque runs for at most ``declined`` ticks (the C path is the one measured)."""
    env = make(env_id, **kwargs)
    robot = env.unwrapped.robot
    robot.compiled = compiled
    robot.plant_options.update(plant_options or {})
    numpy_ticks = []
    if compiled and not (robot.mode.constant and not kwargs.get("torque_noise_std")):  # else one torque a step
        torque = robot.mode.torque
        robot.mode.torque = lambda *args: numpy_ticks.append(1) or torque(*args)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [pickle.dumps((obs, info))]
    for _ in range(steps):
        a = (rng.uniform(-scale, scale, env.action_space.shape)).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(a)
        out.append(pickle.dumps((robot.q, robot.qd, robot.tick, obs, reward, info, terminated, truncated)))
        if terminated or truncated:
            obs, info = env.reset()
            out.append(pickle.dumps((obs, info)))
    env.close()
    assert len(numpy_ticks) <= declined, f"{len(numpy_ticks)} ticks ran in numpy"
    return out


def _same(env_id: str, steps: int, seed: int = 0, scale: float = 1.5, **kwargs) -> None:
    fast, oracle = (_episodes(env_id, c, steps, seed, scale, **kwargs) for c in (True, False))
    assert len(fast) == len(oracle)
    for i, (x, y) in enumerate(zip(fast, oracle)):
        assert x == y, f"{env_id} {kwargs}: record {i} differs"


@pytest.mark.parametrize("control", MODES)
@pytest.mark.parametrize("plant", ["pybullet", "mujoco", "ideal"])
def test_episodes_are_the_oracles_bytes(plant, control, tmp_path, monkeypatch):
    """Every ID once per (plant, mode), the mismatch on for two of them, joint limits enforced for
    two: saturating random actions (terminations and resets included) give the numpy path's bytes."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
        monkeypatch.chdir(tmp_path)
    for i, env_id in enumerate(IDS):
        extra = {**(MISMATCH if i % 2 else {}), "joint_limits": "enforce" if i >= 2 else "terminate"}
        _same(env_id, 40, seed=i, plant=plant, control=control, **extra)


def test_fmu_episode_is_the_oracles_bytes(tmp_path, monkeypatch):
    pytest.importorskip("fmpy")
    _same("cobot7/TrackLine-v0", 8, plant="fmu", control="residual", **MISMATCH)


@pytest.mark.parametrize("control", ["torque", "residual", "task"])
def test_noise_and_a_faster_action_rate(control):
    """Torque noise at 10 ticks a step and at 1 (the ramp's k = 0 only), in-range actions."""
    for rate in (100.0, 1000.0):
        _same("cobot7/TrackRandom-v0", 30, scale=1.0, plant="ideal", control=control, action_rate_hz=rate,
              torque_noise_std=0.2, randomize={"payload_mass": (0.0, 2.0)})


@pytest.mark.parametrize("control", ["torque", "residual"])
@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_runaway_is_the_oracles(plant, control, tmp_path, monkeypatch):
    """The state runs away within a step (test_arm's feather wrist): the C ticks hand the tick
    that overflows (or is not finite) to Python, which ends the episode as before."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
        monkeypatch.chdir(tmp_path)
    m = Model.default()
    inertia, mass = m.inertia.copy(), m.mass.copy()
    inertia[6] *= 1e-5
    mass[6] *= 1e-5
    opts = {"limit_stops": False} if plant == "mujoco" else None
    records = [_episodes("cobot7/TrackLine-v0", c, 3, 0, 1.0, declined=1, plant=plant, control=control,
                         torque_noise_std=0.01, model=m.replace(inertia=inertia, mass=mass),
                         plant_options=opts) for c in (True, False)]
    assert records[0] == records[1]
    assert pickle.loads(records[0][1])[5]["termination_reason"] == "non_finite_state"


def _singular_q() -> np.ndarray:
    """A configuration whose end-effector pitch is 90 deg to rounding (Newton on joint 2)."""
    model = Model.default()
    q = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])
    for _ in range(60):
        def r20(x):
            return kin.fk_fast(model, x)[2, 0]
        h = 1e-7
        qh = q.copy()
        qh[5] += h
        f = r20(q) + 1.0  # R[2, 0] = -sin(theta) = -1 at theta = 90 deg
        q[5] -= f / ((r20(qh) + 1.0 - f) / h)
    return q


def test_singular_pitch_holds_the_reference_in_c_as_in_numpy():
    """q_r at pitch 90 deg: CLIK refuses it, and both paths hold the reference for that tick."""
    model = Model.default()
    arm = Arm(model, ArmConfig(control="task"), plant="ideal")
    task = TrackTask(model)
    arm.reset(task.reset(np.random.default_rng(0)), task.reference, np.random.default_rng(0))
    mode = arm.mode
    assert isinstance(mode, TaskMode)
    q_sing = _singular_q()
    with pytest.raises(kin.SingularOrientationError):
        from cobot7_env.motion import clik as ik
        ik.clik_rate(model, q_sing, mode.eta_c.copy(), np.zeros(6), mode.clik_config)
    mode.q_r, mode.qd_r = q_sing, np.full(7, 0.3)
    a = np.array([0.2, -0.1, 0.3, 0.1, -0.2, 0.1])
    state = mode.state.copy()
    _c7.mode_begin(mode.cfg, mode.state, a)
    u = np.empty(7)
    assert _c7.mode_tick(mode.cfg, mode.state, None, 0, 0, arm.q, arm.qd, None, u)
    fast = mode.state.copy()
    mode.state[:] = state
    mode.begin(a)
    tau_max = model.tau_max
    expected = mode.torque(0, 0, arm.q, arm.qd)
    if np.any(np.abs(expected) > tau_max):  # as Arm._run_ticks saturates
        expected = np.clip(expected, -tau_max, tau_max)
    np.testing.assert_array_equal(mode.qd_r, np.zeros(7))  # held
    assert u.tobytes() == expected.tobytes()
    assert fast[: _c7.MODE_SAT].tobytes() == mode.state[: _c7.MODE_SAT].tobytes()


def test_a_declined_tick_leaves_the_state():
    """A non-finite measured state: C declines the tick (False) and leaves st as it was."""
    arm = Arm(Model.default(), ArmConfig(control="task"), plant="ideal")
    task = TrackTask(arm.model)
    arm.reset(task.reset(np.random.default_rng(1)), task.reference, np.random.default_rng(1))
    mode = arm.mode
    _c7.mode_begin(mode.cfg, mode.state, np.full(6, 0.5))
    before = mode.state.copy()
    assert not _c7.mode_tick(mode.cfg, mode.state, None, 0, 0, np.full(7, np.nan), arm.qd, None, np.empty(7))
    assert mode.state.tobytes() == before.tobytes()


def _residual():
    arm = Arm(Model.default(), ArmConfig(control="residual"), plant="ideal")
    task = TrackTask(arm.model)
    arm.reset(task.reset(np.random.default_rng(0)), task.reference, np.random.default_rng(0))
    return arm, arm.mode


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        (lambda a: a.update(cfg=np.zeros(3)), ValueError, r"cfg must hold 256 float64 values, got 3"),
        (lambda a: a.update(st=np.zeros(47, np.float32)), TypeError, r"st must have dtype float64"),
        (lambda a: a.update(ref=None), ValueError, r"ref must be the joint reference .* residual mode, got None"),
        (lambda a: a.update(ref=[1, 2, 3]), TypeError, r"ref must be None or a tuple"),
        (lambda a: a.update(ref=(np.zeros(5), np.zeros(5), np.zeros(5))), ValueError, r"ref\[0\] \(q\) must hold"),
        (lambda a: a.update(ref=(np.zeros(14), np.zeros(7), np.zeros(14))), ValueError,
         r"ref\[1\] \(qd\) must hold 14"),
        (lambda a: a.update(tick=-1), ValueError, r"tick must be in \[0, \d+\], got -1"),
        (lambda a: a.update(k=10), ValueError, r"k must be in \[0, 9\], got 10"),
        (lambda a: a.update(noise=np.zeros(7)), ValueError, r"noise must hold 70 float64 values, got 7"),
        (lambda a: a.update(u=np.zeros(7)[::-1]), TypeError, r"u must be a writable C-contiguous"),
        (lambda a: a["cfg"].__setitem__(_c7.MODE_KIND, 5.0), ValueError, r"cfg\[0\] \(the mode\) must be 0"),
        (lambda a: a["cfg"].__setitem__(_c7.MODE_NTICKS, 0.5), ValueError, r"ticks per step"),
        (lambda a: a["cfg"].__setitem__(_c7.MODE_TAU_MAX + 3, 0.0), ValueError, r"tau_max .* finite and > 0"),
    ],
)
def test_mode_tick_refuses_bad_input(change, error, match):
    arm, mode = _residual()
    args = {"cfg": mode.cfg.copy(), "st": mode.state.copy(), "ref": mode.compiled_reference(), "tick": 0,
            "k": 0, "q": arm.q, "qd": arm.qd, "noise": None, "u": np.empty(7)}
    change(args)
    with pytest.raises(error, match=match):
        _c7.mode_tick(*args.values())


def test_the_other_bindings_refuse_bad_input():
    arm, mode = _residual()
    plant = arm.plant
    with pytest.raises(TypeError, match=r"mode_tick\(\) takes exactly 9 arguments \(2 given\)"):
        _c7.mode_tick(mode.cfg, mode.state)
    with pytest.raises(ValueError, match=r"mode_begin\(\): a must hold 7 float64 values, got 6"):
        _c7.mode_begin(mode.cfg, mode.state, np.zeros(6))
    with pytest.raises(ValueError, match=r"mode_begin\(\): a\[2\] is not finite \(nan\)"):
        _c7.mode_begin(mode.cfg, mode.state, np.array([0, 0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(TypeError, match=r"mode_end\(\) takes exactly 2 arguments"):
        _c7.mode_end(mode.cfg)
    good = [mode.cfg, mode.state, mode.compiled_reference(), 0, 0, None, plant._params, plant._bounds,
            plant._qd_limit, False, plant.q, plant.qd]
    for at, value, match in [(4, 11, r"k0 must be in \[0, 10\], got 11"), (7, np.zeros(7), r"bounds must hold 14"),
                             (10, np.zeros(7)[::2], r"q must be a writable C-contiguous"),
                             (5, np.zeros((9, 7)), r"noise must hold 70 float64 values, got 63")]:
        args = list(good)
        args[at] = value
        with pytest.raises((TypeError, ValueError), match=match):
            _c7.mode_ideal_step(*args)
    assert _c7.mode_ideal_step(*good) == (10, 0)  # the good arguments run the step


class _Undamped(PlantBase):
    """The ideal plant without set_damping or step_mode: the arm applies the mismatch's friction as
    the explicit torque -b qd, tick by tick."""

    def __init__(self, model, dt=1e-3):
        self._plant, self.dt = IdealPlant(model, dt=dt), dt

    def reset(self, q0, qd0=None):
        self._plant.reset(q0, qd0)

    def step(self, tau):
        self._plant.step(tau)

    def state(self):
        return self._plant.state()

    def close(self):
        pass


@pytest.mark.parametrize("control", MODES)
def test_explicit_friction_is_the_oracles(control, monkeypatch):
    monkeypatch.setitem(plants_base._REGISTRY, "undamped", PlantInfo("undamped", _Undamped))
    _same("cobot7/TrackLine-v0", 30, plant="undamped", control=control, **MISMATCH)


def test_a_copy_keeps_its_own_state():
    """A deep copy of a task-mode env mid-episode: its mode's views are of its own state, and the
    copy and the original go on alike."""
    env = make("cobot7/Reach-v0", plant="ideal", control="task")
    env.reset(seed=3)
    a = np.full(6, 0.4, np.float32)
    env.step(a)
    twin = copy.deepcopy(env)
    mode, twin_mode = env.unwrapped.robot.mode, twin.unwrapped.robot.mode
    assert np.shares_memory(twin_mode.eta_c, twin_mode.state) and not np.shares_memory(twin_mode.state, mode.state)
    for _ in range(3):
        assert pickle.dumps(env.step(a)) == pickle.dumps(twin.step(a))
    assert twin_mode.state.tobytes() == mode.state.tobytes()
