"""Arm (envs/arm.py): configuration, action validation, the plant protocol and its fast path."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.envs.arm import Arm, ArmConfig
from cobot7_env.envs.mismatch import PlantMismatch
from cobot7_env.model import Model
from cobot7_env.plants.base import Plant
from cobot7_env.tasks.track import TrackTask

from ._util import MODES, make


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("bad, word", [("nan", "non-finite"), ("inf", "non-finite"),
                                       ("long", "shape"), ("batch", "shape")])
def test_bad_action_raises(mode, bad, word):
    env = make("cobot7/TrackLine-v0", control=mode)
    env.reset(seed=0)
    robot = env.unwrapped.robot
    n = robot.action_size
    action = {"nan": np.r_[np.nan, np.zeros(n - 1)], "inf": np.r_[np.zeros(n - 1), np.inf],
              "long": np.zeros(n + 1), "batch": np.zeros((1, n))}[bad]
    q_before, tick = robot.plant.state()[0], robot.tick
    with pytest.raises(ValueError, match=word):
        env.step(action)
    assert robot.tick == tick
    np.testing.assert_array_equal(robot.plant.state()[0], q_before)  # nothing reached the plant
    env.close()


def test_action_outside_box_is_clipped():
    a, b = make("cobot7/TrackLine-v0"), make("cobot7/TrackLine-v0")
    a.reset(seed=0)
    b.reset(seed=0)
    oa = a.step(np.full(7, 5.0))[0]
    ob = b.step(np.ones(7))[0]
    np.testing.assert_array_equal(oa, ob)
    a.close()
    b.close()


@pytest.mark.parametrize("kwargs, word", [({"control": "velocity"}, "control"),
                                          ({"action_rate_hz": 300.0}, "action_rate_hz"),
                                          ({"action_rate_hz": 0.0}, "action_rate_hz"),
                                          ({"residual_fraction": -0.1}, "residual_fraction"),
                                          ({"max_linear_speed": np.inf}, "max_linear_speed")])
def test_arm_config_rejects_bad_values(kwargs, word):
    with pytest.raises(ValueError, match=word):
        ArmConfig(**kwargs)
    with pytest.raises(ValueError, match=word):  # the env's keyword reaches the same check
        make("cobot7/TrackLine-v0", **kwargs)


@pytest.mark.parametrize("bad", [[0.1] * 6, [0.0] * 7, [0.1] * 6 + [-0.1], [0.1] * 6 + [np.nan],
                                 [0.1] * 6 + [True], [0.1] * 6 + ["a"], [[0.1] * 7]])
def test_a_per_joint_residual_fraction_rejects_bad_values(bad):
    with pytest.raises(ValueError, match=r"residual_fraction: expected one number > 0 or 7 numbers >= 0"):
        ArmConfig(control="residual", residual_fraction=bad)


@pytest.mark.parametrize("plant", ["ideal", "pybullet"])
def test_a_per_joint_residual_fraction_scales_each_joint_and_zero_leaves_it_to_the_computed_torque(plant):
    """Seven equal fractions step to the scalar's bits; a zero fraction makes that joint's action
    count for nothing (the other joints' residuals still act: the trajectories differ from the expert's)."""
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (10, 7))  # small: no joint reaches its limit
    per = [0.2, 0.2, 0.1, 0.1, 0.05, 0.05, 0.0]

    def states(fraction, acts):
        env = make("cobot7/TrackLine-v0", plant=plant, control="residual", residual_fraction=fraction)
        env.reset(seed=0)
        out = [env.step(a)[0] for a in acts]
        env.close()
        return np.array(out)

    np.testing.assert_array_equal(states(0.2, actions), states([0.2] * 7, actions))
    flipped = actions.copy()
    flipped[:, 6] = -flipped[:, 6]
    a, b = states(per, actions), states(per, flipped)
    np.testing.assert_array_equal(a, b)  # joint 7's action reaches nothing
    assert not np.array_equal(a, states(per, np.zeros_like(actions)))  # the others' do
    assert not np.array_equal(states(0.2, actions), states(0.2, flipped))  # with a scalar fraction it counts


def test_arm_config_ticks():
    assert (ArmConfig().n_ticks, ArmConfig().dt) == (10, 1e-3)
    assert ArmConfig(action_rate_hz=50.0).n_ticks == 20


def test_plant_is_a_plant_and_rebuilt_only_for_a_new_payload():
    model = Model.default()
    arm = Arm(model, mismatch=PlantMismatch(randomize={"joint_friction": (0.0, 0.1)}))
    task = TrackTask(model)
    rng = np.random.default_rng(0)
    arm.reset(task.reset(rng), task.reference, rng)
    first = arm.plant
    assert isinstance(first, Plant)
    arm.reset(task.reset(rng), task.reference, rng)  # friction changes, the payload does not
    assert arm.plant is first
    arm.mismatch = PlantMismatch(payload_mass=1.0)
    arm.reset(task.reset(rng), task.reference, rng)
    assert arm.plant is not first and arm.plant.model.payload_mass == 1.0 and arm.model.payload_mass == 0.0
    arm.close()


def test_torque_fast_path_equals_tick_by_tick():
    # The fast path (one step_many) and the general loop (friction 0 through the loop) must agree
    # bit for bit: a zero friction vector sends the same torque through the per-tick path.
    model = Model.default()
    results = []
    for per_tick in (False, True):
        arm = Arm(model)
        task = TrackTask(model)
        rng = np.random.default_rng(1)
        arm.reset(task.reset(rng), task.reference, rng)
        if per_tick:
            arm.friction = np.zeros(7)
        for a in np.random.default_rng(2).uniform(-0.3, 0.3, (5, 7)):
            arm.set_action(a)
        results.append((arm.q.copy(), arm.qd.copy(), arm.tick, arm.effort))
        arm.close()
    (qa, qda, ta, ea), (qb, qdb, tb, eb) = results
    np.testing.assert_array_equal(qa, qb)
    np.testing.assert_array_equal(qda, qdb)
    assert ta == tb == 50 and ea == pytest.approx(eb, rel=1e-12)


@pytest.mark.parametrize("name, value", [("residual_fraction", "abc"), ("action_rate_hz", True),
                                         ("max_linear_speed", None)])
def test_a_non_number_is_named_before_anything_is_built(name, value):
    from cobot7_env.envs.arm import ArmConfig
    from cobot7_env.errors import Cobot7TypeError

    with pytest.raises(Cobot7TypeError, match=f"{name}: expected a number, got {value!r}"):
        ArmConfig(**{name: value})


# --- sizes and divergence (issue 23 items 6 and 7) -----------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    ({"action_rate_hz": 1e-6}, "action_rate_hz = 1e-06 Hz: 10^9 physics ticks per step at physics_hz = 1000 Hz; "
                                "expected at most 10000 ticks per step (action_rate_hz >= 0.1 Hz)"),
    ({"physics_hz": 1e9, "action_rate_hz": 1e7}, "physics_hz: expected a rate in (0, 100000] Hz"),
])
def test_ticks_per_step_and_the_physics_rate_are_bounded_with_their_cost(kwargs, message):
    with pytest.raises(ValueError) as err:
        ArmConfig(**kwargs)
    assert message in str(err.value)
    assert ArmConfig(action_rate_hz=0.1).n_ticks == 10_000  # the bound itself is accepted


@pytest.mark.parametrize("kwargs, message", [
    ({"payload_mass": 5000.0}, "payload_mass: payload_mass = 5000 kg: expected a plausible value <= 1000 kg"),
    ({"payload_offset": (50.0, 0.0, 0.0)}, "payload_offset: payload_offset[0] = 50 m: expected a plausible value"),
    ({"randomize": {"payload_mass": (0.0, 5000.0)}}, "randomize['payload_mass'] high: payload_mass = 5000 kg"),
    ({"randomize": {"payload_offset": (-50.0, 0.0)}}, "randomize['payload_offset'] low: payload_offset[0] = -50 m"),
])
def test_a_payload_the_model_refuses_is_refused_at_make_not_at_a_reset(kwargs, message):
    from cobot7_env.errors import ModelError

    with pytest.raises(ModelError) as err:
        make("cobot7/Reach-v0", plant="ideal", **kwargs)
    assert message in str(err.value)


def _feather_wrist() -> Model:
    """The model with link 7 1e5 times lighter (mass and inertia): full torque drives the wrist
    past the runaway speed within a tick (the plants damp any friction stably now, so friction no
    longer makes a plant diverge)."""
    m = Model.default()
    inertia, mass = m.inertia.copy(), m.mass.copy()
    inertia[6] *= 1e-5
    mass[6] *= 1e-5
    return m.replace(inertia=inertia, mass=mass)


@pytest.mark.parametrize("control", ["torque", "residual"])
@pytest.mark.parametrize("plant", ["ideal", "mujoco", "fmu"])
def test_a_diverging_plant_ends_the_episode_as_every_plant_does(plant, control, tmp_path, monkeypatch):
    """The state runs away (the ideal plant's RK4 overflows or leaves the runaway bounds, MuJoCo's
    and the FMU's solvers refuse it): every engine's is reported by the one test
    (plants.base.runaway) as a non-finite state, with finite numbers, not an engine's error."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    env = make("cobot7/TrackLine-v0", plant=plant, model=_feather_wrist(), control=control)
    if plant == "mujoco":  # without its limit stops, as the ideal plant and the FMU (its stop holds the wrist)
        env.unwrapped.robot.plant_options["limit_stops"] = False
    env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(np.ones(7, np.float32))
    assert terminated and info["termination_reason"] == "non_finite_state"
    assert np.isfinite(obs).all() and np.isfinite(reward)
    env.close()


def test_pybullet_under_the_largest_friction_stays_finite():
    """The largest friction the mismatch takes (1e4 N m s/rad, b dt / I ~ 2e4 on joint 7) runs on
    PyBullet with finite observations and rewards and at rest (the exact damping flow; PyBullet has
    no hidden speed cap to hold it now)."""
    env = make("cobot7/TrackLine-v0", plant="pybullet", control="residual", joint_friction=1e4,
               joint_limits="enforce")
    env.reset(seed=0)
    for _ in range(5):
        obs, reward, terminated, _, _ = env.step(np.ones(7, np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward) and not terminated
    assert np.abs(env.unwrapped.robot.qd).max() < 1.0
    env.close()


class _NoDampingPlant:
    """The ideal plant without ``set_damping``: what a third-party plant may be."""

    def __init__(self, model, dt=1e-3, **opts):
        from cobot7_env.plants.ideal import IdealPlant

        self._p = IdealPlant(model, dt, **opts)
        self.dt = self._p.dt

    def reset(self, q0, qd0=None):
        self._p.reset(q0, qd0)

    def step(self, tau):
        self._p.step(tau)

    def step_many(self, tau, n):
        self._p.step_many(tau, n)

    def state(self):
        return self._p.state()

    def close(self):
        self._p.close()


def _pulse(plant: str, b: float) -> np.ndarray:
    """Joint 7's velocity over the 10 ticks after a one-tick full residual pulse on it, at one tick
    a step (action_rate_hz = physics_hz), under the mismatch's joint friction b."""
    env = make("cobot7/TrackLine-v0", plant=plant, control="residual", action_rate_hz=1000, joint_friction=b)
    env.reset(seed=0)
    pulse = np.zeros(7, np.float32)
    pulse[6] = 1.0
    env.step(pulse)
    out = []
    for _ in range(10):
        env.step(np.zeros(7, np.float32))
        out.append(env.unwrapped.robot.qd[6])
    env.close()
    return np.array(out)


@pytest.mark.parametrize("b", [1.0, 3.0])
@pytest.mark.parametrize("plant", ["pybullet", "mujoco", "ideal", "fmu"])
def test_the_mismatch_friction_damps_a_pulse_on_every_plant(plant, b):
    """Issue 24's case: the friction inside each plant's physics lets the pulse die out (explicit, it
    flipped joint 7's velocity every tick, -1.87, 1.82, -1.76 rad/s at b = 1, and b = 3 diverged):
    above the path's own joint speed (~1e-3 rad/s), at most one sign change (the expert's own
    correction), and back below 0.01 rad/s within 10 ticks."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    v = _pulse(plant, b)
    fast = v[np.abs(v) >= 0.01]
    assert np.sum(np.diff(np.sign(fast)) != 0) <= 1, v
    assert np.abs(v[-1]) <= 0.01, v


def test_a_plant_without_set_damping_gets_the_friction_as_an_explicit_torque():
    """The fallback (a plant that takes no damping): -b qd of each tick's start velocity, with its
    explicit instability, which the same physics with set_damping does not have."""
    from cobot7_env.plants import base

    base.register_plant("ideal_no_damping", _NoDampingPlant)
    try:
        explicit = _pulse("ideal_no_damping", 1.0)
    finally:
        del base._REGISTRY["ideal_no_damping"]
    assert np.all(np.diff(np.sign(explicit)) != 0) and np.abs(explicit[0]) > 1.0, explicit  # flips every tick
    inside = _pulse("ideal", 1.0)
    assert np.abs(inside[0]) < 0.2 and np.abs(inside[-1]) < 1e-3, inside


def test_a_randomised_payload_on_the_fmu_plant_keeps_its_fmu_and_gives_the_ideal_plants_motion():
    """The FMU plant takes each episode's payload as its parameters (one FMU, one plant, for the
    env's life); its episodes are those of the ideal plant, which builds the payload in."""
    pytest.importorskip("fmpy")
    kwargs = dict(control="residual", randomize={"payload_mass": (0.0, 3.0), "payload_offset": (-0.05, 0.05)})
    fmu, ideal = (make("cobot7/TrackLine-v0", plant=p, **kwargs) for p in ("fmu", "ideal"))
    plants = []
    try:
        for seed in (0, 1, 2):
            obs = [env.reset(seed=seed)[0] for env in (fmu, ideal)]
            plants.append(fmu.unwrapped.robot.plant)
            assert fmu.unwrapped.robot.plant.payload[0] == ideal.unwrapped.robot.plant.model.payload_mass > 0
            for _ in range(3):
                obs = [env.step(np.full(7, 0.2, np.float32))[0] for env in (fmu, ideal)]
            np.testing.assert_array_equal(*obs)
        assert all(p is plants[0] for p in plants)
    finally:
        fmu.close()
        ideal.close()


@pytest.mark.parametrize("plant", ["pybullet", "mujoco", "ideal", "fmu"])
def test_under_random_full_torques_no_plant_lets_a_joint_past_its_limit_by_more_than_a_tick(plant, tmp_path,
                                                                                            monkeypatch):
    """joint_limits="enforce" with a joint-speed limit of 10 rad/s: random full torques (1 kHz
    actions, a new direction every 0.1 s, 1.5 s) drive the joints onto their stops again and again,
    and no tick ends with a joint beyond a limit by more than one tick's travel at that speed
    (10 mrad)."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)  # MuJoCo logs a divergence to ./MUJOCO_LOG.TXT
    limit, dt = 10.0, 1e-3
    model = Model.default().replace(qd_limit=np.full(7, limit))
    env = make("cobot7/Reach-v0", plant=plant, model=model, control="torque", joint_limits="enforce",
               action_rate_hz=1000.0, max_episode_steps=500)
    rng = np.random.default_rng(5)
    env.reset(seed=5)
    worst, speed, contacts = -np.inf, 0.0, 0
    for k in range(1500):
        if k % 100 == 0:  # a new full-torque direction every 0.1 s: the joints run onto their stops
            action = rng.choice([-1.0, 1.0], 7).astype(np.float32)
        _, _, terminated, truncated, info = env.step(action)
        contacts += info["limit_contacts"]
        q, qd = env.unwrapped.robot.q, env.unwrapped.robot.qd
        worst = max(worst, float(np.max(np.maximum(model.q_min - q, q - model.q_max))))
        speed = max(speed, float(np.abs(qd).max()))
        assert not terminated
        if truncated:
            env.reset()
    env.close()
    assert speed == pytest.approx(limit) and contacts > 100  # the speed limit reached, the stops hit
    assert worst <= limit * dt, worst


def _applied_torques(delay: int, plant: str = "ideal", control: str = "torque"):
    """The torques each tick hands the plant over five steps of seeded actions, and the end state."""
    model = Model.default()
    arm = Arm(model, ArmConfig(control=control), PlantMismatch(torque_delay_ticks=delay), plant=plant)
    task = TrackTask(model)
    rng = np.random.default_rng(1)
    arm.reset(task.reset(rng), task.reference, rng)
    sent, step_many = [], arm.plant.step_many

    def record(tau):  # the per-tick path (the ideal plant's step is its step_many of one tick)
        sent.append(np.array(tau, copy=True))
        step_many(tau, 1)

    def record_many(tau, n):  # the undelayed torque mode's fast path: one torque for the whole step
        sent.extend(np.array(tau, copy=True) for _ in range(n))
        step_many(tau, n)

    arm.plant.step, arm.plant.step_many = record, record_many
    for a in np.random.default_rng(2).uniform(-0.3, 0.3, (5, 7)):
        arm.set_action(a)
    out = np.array(sent), arm.q.copy(), arm.qd.copy()
    arm.close()
    return out


@pytest.mark.parametrize("delay", [1, 2, 7])
def test_a_torque_delay_hands_the_plant_each_ticks_torque_that_many_ticks_late(delay):
    # Torque mode commands a torque that does not depend on the state, so the delayed run's torques
    # are the undelayed run's shifted by `delay` ticks, the first one repeated to fill the line.
    on_time, _, _ = _applied_torques(0)
    late, q, qd = _applied_torques(delay)
    assert len(late) == len(on_time) == 50
    np.testing.assert_array_equal(late[:delay], np.repeat(on_time[:1], delay, axis=0))
    np.testing.assert_array_equal(late[delay:], on_time[:-delay])
    # The oracle: an undelayed arm's own plant, reset alike and stepped by hand with the shifted
    # torques, ends in the same state.
    model = Model.default()
    arm = Arm(model, ArmConfig(control="torque"), plant="ideal")
    rng = np.random.default_rng(1)
    task = TrackTask(model)
    arm.reset(task.reset(rng), task.reference, rng)
    for tau in late:
        arm.plant.step(tau)
    state = arm.plant.state()
    arm.close()
    np.testing.assert_array_equal(state[0], q)
    np.testing.assert_array_equal(state[1], qd)


def test_a_torque_delay_holds_across_steps_in_the_residual_mode_too():
    # The expert's torque depends on the state: what is checked is that nothing is lost or repeated
    # but the first torque (the line is one queue through the episode, not refilled per step).
    late, _, _ = _applied_torques(2, control="residual")
    assert len(late) == 50 and np.isfinite(late).all()
    np.testing.assert_array_equal(late[0], late[1])  # ticks 0, 1 and 2 all get tick 0's torque
    np.testing.assert_array_equal(late[1], late[2])
    assert not np.array_equal(late[2], late[3])


@pytest.mark.parametrize("value, word", [(1.5, "whole number"), (-1, "whole number"), (11, "at most 10"),
                                         (True, "real numbers")])
def test_a_torque_delay_that_is_not_a_tick_count_is_refused(value, word):
    with pytest.raises((ValueError, TypeError), match=word):
        PlantMismatch(torque_delay_ticks=value)
    with pytest.raises((ValueError, TypeError), match="torque_delay_ticks"):
        make("cobot7/TrackLine-v0", randomize={"torque_delay_ticks": (0, value if value != -1 else -2)})


def test_a_randomised_torque_delay_draws_whole_ticks_in_its_range_per_reset():
    env = make("cobot7/TrackLine-v0", plant="ideal", randomize={"torque_delay_ticks": (0, 2)})
    robot, seen = env.unwrapped.robot, set()
    env.reset(seed=0)
    for _ in range(30):
        seen.add(robot.torque_delay)
        env.reset()
    env.close()
    assert seen == {0, 1, 2}


def _full_torque_speeds(plant: str, **kwargs) -> np.ndarray:
    """The joint speeds after each of 20 steps of full torque in torque mode."""
    env = make("cobot7/TrackLine-v0", plant=plant, control="torque", joint_limits="enforce", **kwargs)
    env.reset(seed=3)
    speeds = []
    for _ in range(20):
        env.step(np.ones(7))
        speeds.append(env.unwrapped.robot.qd.copy())
    env.close()
    return np.array(speeds)


@pytest.mark.parametrize("plant", ["ideal", "pybullet", "mujoco", "fmu"])
def test_a_mismatch_speed_limit_is_the_models_qd_limit_on_every_plant(plant, monkeypatch):
    # The oracle: the same plant built from a model whose qd_limit is the limit (the model file's
    # way, held by every plant); the mismatch's limit must give the same motion to the bit.
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    free = _full_torque_speeds(plant)
    assert np.abs(free).max() > 1.5  # full torque outruns the limit below
    limited = _full_torque_speeds(plant, joint_speed_limit=1.5)
    assert np.abs(limited).max() <= 1.5
    model = Model.default().replace(qd_limit=np.full(7, 1.5))
    np.testing.assert_array_equal(limited, _full_torque_speeds(plant, model=model))


def test_the_smaller_of_the_models_and_the_mismatchs_speed_limits_holds():
    model = Model.default().replace(qd_limit=np.full(7, 1.0))
    np.testing.assert_array_equal(_full_torque_speeds("ideal", model=model, joint_speed_limit=2.0),
                                  _full_torque_speeds("ideal", model=model))


def test_a_randomised_speed_limit_is_drawn_per_reset_and_rebuilds_even_the_fmu_plant():
    env = make("cobot7/TrackLine-v0", plant="fmu", randomize={"joint_speed_limit": (1.0, 3.0)})
    robot = env.unwrapped.robot
    env.reset(seed=0)
    first, plant = robot.plant_values["joint_speed_limit"], robot.plant
    env.reset()
    second = robot.plant_values["joint_speed_limit"]
    env.close()
    assert first.shape == (7,) and ((1.0 <= first) & (first <= 3.0)).all() and not np.array_equal(first, second)
    assert robot.plant is not plant  # the FMU takes its payload as a parameter, not its speed limit


@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, "fast", (1.0, 2.0)])
def test_a_speed_limit_that_is_not_positive_is_refused(value):
    with pytest.raises((ValueError, TypeError), match="joint_speed_limit"):
        PlantMismatch(joint_speed_limit=value)


def test_a_randomised_speed_limit_needs_finite_ends():
    with pytest.raises(ValueError, match="joint_speed_limit"):
        PlantMismatch(randomize={"joint_speed_limit": (1.0, np.inf)})
    assert PlantMismatch(joint_speed_limit=np.inf).values()["joint_speed_limit"].tolist() == [np.inf] * 7
