"""MujocoPlant (plants/mujoco.py): the protocol, a 1 s free fall equal to the model's RK4, limit stops,
divergence, copies, the expert on TrackLine-v0, `cobot7 reproduce --plant mujoco` and a missing extra."""
from __future__ import annotations

import copy
import json
import pickle
import sys

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError, MissingExtraError
from cobot7_env.model import dynamics as dyn
from cobot7_env.plants.base import Plant, make_plant, plant_factory
from cobot7_env.plants.ideal import IdealPlant

pytest.importorskip("mujoco")
from cobot7_env.plants.mujoco import MujocoPlant  # noqa: E402

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])  # inside every joint's limits
QD0 = np.array([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.4])


def _fall(plant, t: float, q0=Q0, qd0=QD0) -> np.ndarray:
    """Joint positions (n, 7) after every tick of a torque-free fall of ``t`` s."""
    plant.reset(q0, qd0)
    out = []
    for _ in range(int(round(t / plant.dt))):
        plant.step(np.zeros(7))
        out.append(plant.state()[0])
    return np.array(out)


def test_registered_and_satisfies_the_protocol(model):
    assert plant_factory("mujoco") is MujocoPlant
    with make_plant("mujoco", model, dt=1e-3) as plant:
        assert isinstance(plant, Plant) and plant.dt == 1e-3
        plant.reset(Q0, QD0)
        q, qd = plant.state()
        np.testing.assert_array_equal(q, Q0)
        np.testing.assert_array_equal(qd, QD0)
        q[:] = 0.0  # fresh arrays: changing them changes nothing
        np.testing.assert_array_equal(plant.state()[0], Q0)
        plant.step(np.ones(7))
        assert plant.time == pytest.approx(1e-3) and not np.array_equal(plant.state()[0], Q0)
        plant.reset(Q0)  # at rest, time 0
        np.testing.assert_array_equal(plant.state()[1], np.zeros(7))
        assert plant.time == 0.0 and plant.mj_data.time == 0.0
    plant.close()  # idempotent
    with pytest.raises(RuntimeError, match="MujocoPlant: closed"):
        plant.state()
    with pytest.raises(RuntimeError, match="closed"):
        plant.step(np.zeros(7))


def test_each_instance_has_its_own_engine(model):
    a, b = MujocoPlant(model), MujocoPlant(model)
    assert a.mj_model is not b.mj_model and a.mj_data is not b.mj_data
    a.reset(Q0)
    b.reset(Q0)
    a.step_many(np.full(7, 5.0), 20)
    np.testing.assert_array_equal(b.state()[0], Q0)


def test_free_fall_under_rk4_is_the_models_rk4(model):
    """1 s at 1 ms, undamped: MuJoCo's RK4 and the model's RK4 (IdealPlant) integrate the same
    dynamics the same way. The fall leaves the joint limits (every random start tried does within
    1 s), which only the ideal plant ignores: the stops are off here."""
    q_mj = _fall(MujocoPlant(model, integrator="RK4", limit_stops=False), 1.0)
    q_rk = _fall(IdealPlant(model), 1.0)
    assert np.abs(q_mj - q_rk).max() <= 1e-6
    assert np.abs(q_rk[-1] - Q0).max() > 1.0  # and it did fall


def test_a_damped_fall_under_both_schemes_is_within_their_error_of_a_fine_step(model):
    """Damped (b = 0.3 N m s/rad), 0.2 s: MuJoCo's RK4 takes the damping explicitly, the ideal
    plant splits it off (its exact flow either side of the RK4 step); both end within their
    integration error of the ideal plant at a 100x finer tick (measured: 4e-7 and 7.2e-5 rad)."""
    m = model.replace(damping=np.full(7, 0.3))
    fine = _fall(IdealPlant(m, dt=1e-5), 0.2)[99::100]
    assert np.abs(_fall(MujocoPlant(m, integrator="RK4", limit_stops=False), 0.2) - fine).max() <= 2e-6
    assert np.abs(_fall(IdealPlant(m), 0.2) - fine).max() <= 1.5e-4


def test_the_integrators_differ_by_their_integration_error(model):
    """implicitfast is first order: its error against RK4 halves with the step (0.2 s fall)."""
    reference = _fall(IdealPlant(model, dt=1e-4), 0.2)[-1]
    errors = [np.abs(_fall(MujocoPlant(model, dt=dt), 0.2)[-1] - reference).max() for dt in (1e-3, 5e-4)]
    assert 1e-6 < errors[0] < 1e-2
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.2)
    assert np.abs(_fall(MujocoPlant(model, integrator="RK4"), 0.2)[-1] - reference).max() < 1e-9


def test_limit_stops_change_nothing_inside_the_limits(model):
    on, off = _fall(MujocoPlant(model), 0.2), _fall(MujocoPlant(model, limit_stops=False), 0.2)
    assert np.all((on >= model.q_min) & (on <= model.q_max))
    np.testing.assert_array_equal(on, off)


def test_limit_stops_hold_a_joint_pushed_into_its_limit(model):
    q0 = model.q_mid.copy()
    q0[3] = model.q_max[3] - 0.02

    def push(plant) -> np.ndarray:
        plant.reset(q0)
        for _ in range(300):
            tau = dyn.compute_gravity(model, plant.state()[0])
            tau[3] += 10.0
            plant.step(tau)
        return plant.state()[0]

    held, free = push(MujocoPlant(model)), push(MujocoPlant(model, limit_stops=False))
    assert model.q_max[3] < held[3] < model.q_max[3] + 2e-3  # a soft stop: a little past the limit
    assert free[3] > model.q_max[3] + 0.1


def test_step_many_equals_repeated_steps(model):
    a, b = MujocoPlant(model), MujocoPlant(model)
    for p in (a, b):
        p.reset(Q0, QD0)
    tau = [1.0, 2.0, 0.5, 0.5, 0.1, 0.1, 0.0]  # a list is fine too
    a.step_many(tau, 10)
    for _ in range(10):
        b.step(tau)
    for x, y in zip(a.state(), b.state()):
        np.testing.assert_array_equal(x, y)
    assert a.time == b.time == pytest.approx(1e-2)


@pytest.mark.parametrize("tau, error, match", [
    (np.full(6, 1.0), Cobot7ValueError, r"tau: expected shape \(7,\)"),
    (np.array([0, 0, 0, np.nan, 0, 0, 0.0]), Cobot7ValueError, r"tau: expected finite values"),
    (["a"] * 7, Cobot7TypeError, r"tau: expected real numbers"),
    (3.0, Cobot7ValueError, r"tau: expected shape \(7,\)"),  # numpy would broadcast a scalar
    (np.full(7, 1e10), Cobot7ValueError, r"tau: expected \|tau\| < 1e\+10 N m \(MuJoCo ignores"),
])
def test_a_bad_torque_changes_nothing(model, tau, error, match):
    plant = MujocoPlant(model)
    plant.reset(Q0)
    for step in (plant.step, lambda t: plant.step_many(t, 5)):
        with pytest.raises(error, match=match):
            step(tau)
    np.testing.assert_array_equal(plant.state()[0], Q0)
    assert plant.time == 0.0


def test_bad_tick_counts_and_arguments(model):
    plant = MujocoPlant(model)
    plant.reset(Q0)
    with pytest.raises(Cobot7ValueError, match="n: expected a number of ticks >= 0, got -1"):
        plant.step_many(np.zeros(7), -1)
    with pytest.raises(Cobot7TypeError, match="n: expected an int"):
        plant.step_many(np.zeros(7), 2.0)
    plant.step_many(np.zeros(7), 0)
    np.testing.assert_array_equal(plant.state()[0], Q0)
    with pytest.raises(Cobot7ValueError, match="dt: expected a finite step > 0 s"):
        MujocoPlant(model, dt=-1e-3)
    with pytest.raises(Cobot7ValueError, match="integrator: expected one of"):
        MujocoPlant(model, integrator="rk4")
    with pytest.raises(ValueError, match="q0"):
        plant.reset(np.zeros(5))


def test_divergence_is_a_nan_state_not_a_silent_reset(model, tmp_path, monkeypatch):
    """MuJoCo resets its data (to q = 0) on a runaway acceleration; the plant reports NaN instead,
    which the envs end as a non-finite state, until the next reset."""
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to ./MUJOCO_LOG.TXT
    plant = MujocoPlant(model)
    plant.reset(Q0)
    plant.step(np.full(7, 1e9))  # qacc > 1e10 on the light distal joints, on the first tick
    q, qd = plant.state()
    assert np.isnan(q).all() and np.isnan(qd).all()
    plant.step(np.zeros(7))
    assert np.isnan(plant.state()[0]).all()
    plant.reset(Q0)
    np.testing.assert_array_equal(plant.state()[0], Q0)
    plant.step_many(np.full(7, 1e9), 10)
    assert np.isnan(plant.state()[0]).all()
    assert "QACC" in (tmp_path / "MUJOCO_LOG.TXT").read_text()


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copy_has_its_own_engine_and_continues_bit_for_bit(model, how):
    a = MujocoPlant(model.replace(damping=np.full(7, 0.2)))
    a.reset(Q0)
    rng = np.random.default_rng(0)
    q0 = model.q_max.copy()
    q0[1:] = model.q_mid[1:]
    a.reset(q0 - 1e-3, np.r_[1.0, np.zeros(6)])  # into joint 1's stop: the solver's warm start matters
    for _ in range(50):
        a.step(rng.uniform(-20.0, 20.0, 7))
    b = pickle.loads(pickle.dumps(a)) if how == "pickle" else copy.deepcopy(a)
    assert b.mj_data is not a.mj_data and b.time == a.time
    for tau in rng.uniform(-20.0, 20.0, (200, 7)):
        a.step(tau)
        b.step(tau)
    for x, y in zip(a.state(), b.state()):
        np.testing.assert_array_equal(x, y, strict=True)
    a.close()
    closed = copy.deepcopy(a)  # a closed plant copies as closed
    with pytest.raises(RuntimeError, match="closed"):
        closed.state()


def test_expert_tracks_trackline_in_residual_mode_with_zero_residual():
    """As tests/envs/test_expert.py does on PyBullet: the expert is the paper's controller, i.e. the
    residual mode's computed torque with a zero residual."""
    from ..envs._util import expert_episode, make

    env = make("cobot7/TrackLine-v0", control="residual", plant="mujoco")
    assert isinstance(env.unwrapped.robot.plant, type(None))
    worst, terminated, info = expert_episode(env, 0)
    assert isinstance(env.unwrapped.robot.plant, MujocoPlant)
    env.close()
    assert not terminated and info["time_s"] == pytest.approx(3.0)
    assert worst <= 1e-4, worst


def test_env_plant_argument_is_checked_and_copies_continue():
    """``plant=`` through gym.make: an unknown name or a non-rendering plant with a render mode is
    refused at construction, naming it; an env on MuJoCo copies (pickle) and continues bit for bit."""
    import gymnasium as gym

    from ..envs._util import make

    with pytest.raises(Cobot7ValueError, match=r"plant: unknown name 'bullet'; expected one of \("):
        make("cobot7/Reach-v0", plant="bullet")
    with pytest.raises(Cobot7TypeError, match=r"plant: expected a plant name \(str\)"):
        make("cobot7/TrackCircle-v0", plant=MujocoPlant)
    with pytest.raises(Cobot7ValueError,
                       match=r"render_mode='human' needs a plant with a GUI .* got plant 'mujoco'"):
        make("cobot7/TrackRandom-v0", plant="mujoco", render_mode="human")
    env = make("cobot7/TrackRandom-v0", control="residual", plant="mujoco")
    env.reset(seed=3)
    for _ in range(3):
        env.step(np.full(7, 0.1))
    twin = pickle.loads(pickle.dumps(env))
    assert isinstance(twin.unwrapped.robot.plant, MujocoPlant)
    assert twin.unwrapped.robot.plant.mj_data is not env.unwrapped.robot.plant.mj_data
    for action in np.random.default_rng(3).uniform(-0.2, 0.2, (5, 7)):
        a, b = env.step(action), twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert not a[2]
    assert isinstance(gym.make("cobot7/TrackLine-v0", plant="mujoco").unwrapped.robot.plant_name, str)
    env.close()
    twin.close()


def _stub_obstacle(model):
    """obstacle_experiment's entries without its 8 s of CLIK: the plant never enters it."""
    from cobot7_env.experiments.reproduce import OBSTACLE_SERIES

    return {"center_m": [0.0, 0.0, 0.0], "radius_m": 0.05, "min_clearance_without_m": 0.0,
            "min_clearance_with_m": 0.0, "max_position_error_m_with": 0.0,
            **{key: np.zeros(1) for key in OBSTACLE_SERIES}}


def _fields(d: dict, prefix: str = "") -> set:
    out = set()
    for key, value in d.items():
        out.add(prefix + key)
        if isinstance(value, dict):
            out |= _fields(value, f"{prefix}{key}.")
    return out


@pytest.mark.slow  # a few seconds: out of the fast lane (issue 22 item 9)
def test_reproduce_on_mujoco_writes_the_default_summary_fields(tmp_path, monkeypatch):
    from cobot7_env.cli import main
    from cobot7_env.experiments import reproduce

    monkeypatch.setattr(reproduce, "obstacle_experiment", _stub_obstacle)
    summaries = {}
    for plant in ("pybullet", "mujoco"):
        args = ["reproduce", "--out", str(tmp_path / plant), "--no-figures"]
        assert main(args + (["--plant", plant] if plant != "pybullet" else [])) == 0
        summaries[plant] = json.loads((tmp_path / plant / "summary.json").read_text())
    default, mj = summaries["pybullet"], summaries["mujoco"]
    assert _fields(mj) == _fields(default)
    assert default["meta"]["plant"] == "pybullet" and mj["meta"]["plant"] == "mujoco"
    for case in ("circle", "line"):
        assert mj[case]["dynamic"]["max_position_error_m"] <= 1e-4
        assert mj[case]["dynamic_ideal"] == default[case]["dynamic_ideal"]  # that stage stays as it is
    assert "`dynamic` is the MuJoCo plant" in (tmp_path / "mujoco" / "report.md").read_text()


def test_reproduce_rejects_an_unknown_plant(capsys):
    from cobot7_env.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["reproduce", "--plant", "bullet", "--no-figures"])
    assert exit_.value.code == 2
    assert "invalid choice: 'bullet'" in capsys.readouterr().err


def test_a_missing_mujoco_is_the_one_line_error_with_the_pip_command(model, monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # as if the extra were not installed
    with pytest.raises(MissingExtraError, match=r"^needs the mujoco extra \(mujoco is not installed\): "
                       r"pip install 'cobot7-env\[mujoco\]'$"):
        MujocoPlant(model)
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    assert main(["reproduce", "--plant", "mujoco", "--no-figures", "--out", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err == ("cobot7 reproduce: error: needs the mujoco extra (mujoco is not "
                                       "installed): pip install 'cobot7-env[mujoco]'\n")
    assert not (tmp_path / "r" / "summary.json").exists()
