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


@pytest.mark.parametrize("plant", ["ideal", "mujoco"])
def test_a_diverging_plant_ends_the_episode_as_every_plant_does(plant):
    """Friction far beyond what an explicit tick damps: the state runs away; every engine's is
    reported by the one test (plants.base.runaway) as a non-finite state, not an engine's error."""
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    env = make("cobot7/TrackLine-v0", plant=plant, control="residual", joint_friction=1e4)
    env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(np.zeros(7, np.float32))
    assert terminated and info["termination_reason"] == "non_finite_state"
    assert np.isfinite(obs).all() and np.isfinite(reward)
    env.close()


def test_pybullet_holds_its_joint_speeds_so_its_state_stays_finite():
    """PyBullet caps joint speeds at 100 rad/s, below the runaway bounds: the same friction runs
    on, bounded, with finite observations and rewards."""
    env = make("cobot7/TrackLine-v0", plant="pybullet", control="residual", joint_friction=1e4,
               joint_limits="enforce")
    env.reset(seed=0)
    for _ in range(5):
        obs, reward, terminated, _, _ = env.step(np.zeros(7, np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward) and not terminated
    assert np.abs(env.unwrapped.robot.qd).max() <= 100.0 + 1e-9
    env.close()


@pytest.mark.parametrize("control", ["torque", "residual"])
def test_an_engine_s_overflow_ends_the_episode_too(control):
    """The model's plausible damping of 1e4 N m s/rad is far beyond what the ideal plant's explicit
    RK4 at 1 ms damps: its RK4 overflows within the step (PhysicsOverflowError inside the plant);
    the env ends the episode as for any runaway state, with finite numbers."""
    model = Model.default().replace(damping=np.full(7, 1e4))
    env = make("cobot7/TrackLine-v0", plant="ideal", model=model, control=control)
    env.reset(seed=0)
    obs, reward, terminated, _, info = env.step(np.zeros(7, np.float32))
    assert terminated and info["termination_reason"] == "non_finite_state"
    assert np.isfinite(obs).all() and np.isfinite(reward)
    env.close()
