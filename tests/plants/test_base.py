"""The plant protocol and registry (plants/base.py): every registered plant satisfies it, a free
fall agrees between the engines to their integration error, the records carry what help texts
and logs name a plant by, and another distribution's plant comes in through the cobot7.plants
entry points (a .dist-info written into a temporary path)."""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError, PluginError
from cobot7_env.plants import base
from cobot7_env.plants.base import (BUILTIN, Plant, PlantInfo, listing, make_plant, plant_factory, plant_info,
                                    plant_names, register_plant)
from cobot7_env.plants.ideal import IdealPlant

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])  # inside every joint's limits
QD0 = np.array([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.4])
METHODS = ("reset", "step", "step_many", "state", "close")


def test_builtin_names():
    assert {"pybullet", "ideal", "fmu", "mujoco"} <= set(plant_names())


@pytest.mark.parametrize("name", [p.name for p in BUILTIN])
def test_registered_factories_have_the_protocol(name):
    if name == "fmu":
        pytest.importorskip("fmpy")
    cls = plant_factory(name)
    for method in METHODS:
        assert callable(getattr(cls, method, None)), (name, method)


@pytest.mark.parametrize("name", [p.name for p in BUILTIN if p.name != "fmu"])  # fmu: tests/plants/test_fmu.py
def test_instances_satisfy_the_protocol(model, name):
    if name == "mujoco":
        pytest.importorskip("mujoco")
    with make_plant(name, model, dt=1e-3) as plant:
        assert isinstance(plant, Plant) and plant.dt == 1e-3
        plant.reset(Q0, QD0)
        q, qd = plant.state()
        np.testing.assert_allclose(q, Q0, atol=1e-12)
        np.testing.assert_allclose(qd, QD0, atol=1e-12)
        q[:] = 0.0  # fresh arrays: changing them changes nothing
        np.testing.assert_allclose(plant.state()[0], Q0, atol=1e-12)
    plant.close()  # idempotent


def test_unknown_and_bad_registrations(model):
    with pytest.raises(ValueError, match="unknown"):
        make_plant("no_such_engine", model)
    with pytest.raises(TypeError):
        register_plant("", IdealPlant)
    with pytest.raises(TypeError):
        register_plant("x", 42)


def test_a_new_engine_is_one_registration(model, monkeypatch):
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    made = []

    def factory(m, *, dt, **opts):
        made.append(opts)
        return IdealPlant(m, dt)

    register_plant("counting", factory)
    from cobot7_env.envs.arm import Arm
    from cobot7_env.envs.core import Cobot7Env
    from cobot7_env.tasks.track import TrackTask

    arm = Arm(model, plant="counting", plant_options={"tag": 1})
    env = Cobot7Env(arm, TrackTask(model, "line", arm.dt))
    env.reset(seed=0)
    env.step(np.zeros(7))
    env.close()
    assert made == [{"tag": 1}]


def _fall(name, model, dt, t=0.2):
    with make_plant(name, model, dt=dt) as plant:
        plant.reset(Q0, QD0)
        plant.step_many(np.zeros(7), int(round(t / dt)))
        return plant.state()


def test_free_fall_agrees_to_the_integration_error(model):
    # PyBullet integrates with semi-implicit Euler (first order): its error e(dt) ~ c dt, so
    # e(dt) ~ 2 |x(dt) - x(dt/2)| (Richardson). The ideal plant's RK4 is fourth order: its own
    # error is |x(dt) - x(dt/2)| * 16/15, negligible here. If both integrate the same rigid-body
    # model, PyBullet - RK4 must be PyBullet's Richardson estimate, to its next-order terms (10 %).
    dt = 1e-3
    q_rk, qd_rk = _fall("ideal", model, dt)
    q_rk2, _ = _fall("ideal", model, dt / 2)
    q_pb, qd_pb = _fall("pybullet", model, dt)
    q_pb2, qd_pb2 = _fall("pybullet", model, dt / 2)
    rk4_error = np.abs(q_rk - q_rk2).max() * 16 / 15
    assert rk4_error < 1e-8
    est_q, est_qd = 2 * np.abs(q_pb - q_pb2).max(), 2 * np.abs(qd_pb - qd_pb2).max()
    assert np.abs(q_pb - q_rk).max() == pytest.approx(est_q, rel=0.1, abs=rk4_error)
    assert np.abs(qd_pb - qd_rk).max() == pytest.approx(est_qd, rel=0.1)
    assert est_q < 1e-2  # and the fall did move: 0.2 s from QD0 under gravity
    assert np.abs(q_rk - Q0).max() > 0.1


def test_the_builtin_records_name_each_plant_once_in_the_help_texts_order():
    assert plant_names()[:4] == ("pybullet", "mujoco", "ideal", "fmu") == tuple(p.name for p in BUILTIN)
    assert [plant_info(n).label for n in plant_names()[:4]] == ["PyBullet", "MuJoCo", "ideal", "FMU"]
    assert plant_info("mujoco").extra == plant_info("mujoco").module == "mujoco"
    assert plant_info("mujoco").note == "the mujoco extra"  # from its extra
    assert plant_names(bench=True)[:3] == ("pybullet", "mujoco", "ideal") and "fmu" not in plant_names(bench=True)
    assert listing(["pybullet", "ideal"], quote=True) == '"pybullet" or "ideal" (the model\'s own RK4)'
    assert listing(["fmu"]) == "fmu (the FMU via FMPy)" and listing([]) == ""
    assert listing(["pybullet", "mujoco", "ideal"], last=", ") == ("pybullet, mujoco (the mujoco extra), "
                                                                    "ideal (the model's own RK4)")


def test_a_record_checks_its_fields_and_fills_its_defaults():
    info = PlantInfo("x", "pkg.mod:Cls")
    assert (info.label, info.description, info.note, info.extra, info.module, info.bench) == \
        ("x", "x", "", None, None, True)
    assert PlantInfo("x", IdealPlant, label="X").description == "X"
    assert PlantInfo("x", IdealPlant, extra="ray", module="ray.util").module == "ray.util"
    for kwargs, match in (({"label": 3}, "label of 'x' must be a str, got 3"),
                          ({"extra": ""}, "extra of 'x' must be None or a non-empty str, got ''"),
                          ({"bench": 1}, "bench of 'x' must be a bool, got 1")):
        with pytest.raises(Cobot7TypeError, match=f"^PlantInfo: {match}$"):
            PlantInfo("x", IdealPlant, **kwargs)
    with pytest.raises(Cobot7TypeError, match="^PlantInfo: factory for 'x' must be callable or 'module:attribute', "
                       "got 'a:b:c'$"):
        PlantInfo("x", "a:b:c")


def test_register_plant_takes_the_record_fields(monkeypatch):
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    info = register_plant("slow", "cobot7_env.plants.ideal:IdealPlant", label="Slow", description="the ideal "
                          "plant, again", note="a copy", bench=False)
    assert plant_info("slow") == info and plant_names()[-1] == "slow" and "slow" not in plant_names(bench=True)
    assert listing(["slow"]) == "slow (a copy)"
    assert plant_factory("slow") is IdealPlant and plant_info("slow").factory is IdealPlant  # imported once


# A distribution as pip would install it: its .dist-info (METADATA, entry_points.txt) and modules.
TOY_REGISTRATION = """
from cobot7_env.plants.base import PlantInfo

PLANT = PlantInfo("toy", "toyplant_engine:ToyPlant", label="Toy", description="the ideal plant, counting its ticks",
                  note="a test's")
WRONG_NAME = PlantInfo("other", "toyplant_engine:ToyPlant")
NOT_A_FACTORY = 42
BAD_FACTORY = PlantInfo("bad_factory", "toyplant_engine:Missing")
"""
TOY_ENGINE = """
from cobot7_env.plants.ideal import IdealPlant

TICKS = [0]


class ToyPlant(IdealPlant):
    def step(self, tau):
        TICKS[0] += 1
        super().step(tau)

    def step_many(self, tau, n):
        TICKS[0] += n
        super().step_many(tau, n)
"""
ENTRY_POINTS = {"toy": "toyplant:PLANT", "bare": "toyplant_engine:ToyPlant", "missing": "no_such_toy_module:PLANT",
                "wrong_name": "toyplant:WRONG_NAME", "not_a_factory": "toyplant:NOT_A_FACTORY",
                "bad_factory": "toyplant:BAD_FACTORY", "pybullet": "toyplant:PLANT"}


def _install_toy(path):
    info = path / "toyplant-0.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: toyplant\nVersion: 0.0\n")
    (info / "entry_points.txt").write_text(f"[{base.ENTRY_POINT_GROUP}]\n"
                                           + "".join(f"{k} = {v}\n" for k, v in ENTRY_POINTS.items()))
    (path / "toyplant.py").write_text(TOY_REGISTRATION)
    (path / "toyplant_engine.py").write_text(TOY_ENGINE)
    return path


@pytest.fixture
def toy(tmp_path, monkeypatch):
    """The toy distribution on sys.path of this process, the registry's entry points read afresh."""
    monkeypatch.syspath_prepend(str(_install_toy(tmp_path)))
    monkeypatch.setattr(base, "_ENTRY_POINTS", None)
    monkeypatch.setattr(base, "_LOADED", {})
    yield
    for module in ("toyplant", "toyplant_engine"):
        sys.modules.pop(module, None)


def test_installed_plants_are_listed_without_importing_them(toy):
    names = plant_names()
    assert names[:4] == tuple(p.name for p in BUILTIN) and names.count("pybullet") == 1  # a built-in wins
    assert set(names[4:]) >= {"toy", "bare", "missing", "wrong_name", "not_a_factory", "bad_factory"}
    assert "toy (a test's)" not in listing() and ", toy, " in listing()  # not loaded: by its name
    assert "toyplant" not in sys.modules and "toyplant_engine" not in sys.modules
    assert plant_info("toy").label == "Toy" and "toyplant_engine" not in sys.modules  # the record only
    assert "toy (a test's)" in listing()
    assert plant_factory("toy").__name__ == "ToyPlant" and plant_info("toy").factory is plant_factory("toy")
    assert plant_info("bare") == PlantInfo("bare", plant_factory("toy"))  # a bare factory: defaults


WHERE = "plant '{0}': entry point '{0} = {1}' (group cobot7.plants) of distribution toyplant 0.0"


BROKEN = {
    "missing": " does not load: ModuleNotFoundError: No module named 'no_such_toy_module'",
    "wrong_name": " gives the plant 'other', not 'wrong_name'",
    "not_a_factory": " gives 42 (int), neither a PlantInfo nor a plant factory",
    "bad_factory": (": its factory 'toyplant_engine:Missing' does not load: AttributeError: module "
                    "'toyplant_engine' has no attribute 'Missing'"),
}


@pytest.mark.parametrize("name", BROKEN)
def test_a_broken_entry_point_is_one_line_naming_it_and_its_distribution(toy, model, name):
    with pytest.raises(PluginError) as exc:
        make_plant(name, model)
    assert str(exc.value) == WHERE.format(name, ENTRY_POINTS[name]) + BROKEN[name]
    assert name in plant_names() and make_plant("toy", model).dt == 1e-3  # the others still work


_IN_SUBPROCESS = """
import json, sys
import gymnasium as gym
import numpy as np
import cobot7_env

from cobot7_env.plants.base import listing, plant_names

plant_names(), listing()
out = {"imported_to_list": sorted({"toyplant", "toyplant_engine", "mujoco", "pybullet"} & set(sys.modules))}
env = gym.make("cobot7/TrackLine-v0", plant="toy", control="torque")
obs, _ = env.reset(seed=0)
twin = gym.make("cobot7/TrackLine-v0", plant="ideal", control="torque")
twin_obs, _ = twin.reset(seed=0)
action = np.full(7, 0.05, dtype=np.float32)
import toyplant_engine
ticks = toyplant_engine.TICKS[0]
for _ in range(3):
    obs = env.step(action)[0]
    twin_obs = twin.step(action)[0]
out.update(plant=type(env.unwrapped.robot.plant).__name__, ticks=toyplant_engine.TICKS[0] - ticks,
           same_as_ideal=bool(np.array_equal(obs, twin_obs)))
try:
    gym.make("cobot7/TrackLine-v0", plant="missing").reset(seed=0)
except cobot7_env.errors.PluginError as exc:
    out["missing"] = str(exc)
print(json.dumps(out))
"""


def test_an_installed_plant_reaches_gym_make_and_the_cli(tmp_path):
    """The toy distribution on PYTHONPATH of a fresh process: gym.make(..., plant="toy") steps
    its plant (the ideal one, counting its ticks), and `cobot7 reproduce --help` offers it."""
    import os

    env = {**os.environ, "PYTHONPATH": str(_install_toy(tmp_path))}
    run = subprocess.run([sys.executable, "-c", _IN_SUBPROCESS], capture_output=True, text=True, env=env,
                         cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.splitlines()[-1])
    assert out["plant"] == "ToyPlant" and out["same_as_ideal"] and out["imported_to_list"] == []
    assert out["ticks"] == 3 * 10  # 3 steps of 10 ticks at the default 100 Hz action rate
    assert out["missing"] == WHERE.format("missing", ENTRY_POINTS["missing"]) + BROKEN["missing"]
    run = subprocess.run([sys.executable, "-m", "cobot7_env.cli", "reproduce", "--help"], capture_output=True,
                         text=True, env={**env, "COLUMNS": "1000"}, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr  # the broken entry points break no listing
    installed = [n for n in ENTRY_POINTS if n != "pybullet"]  # a built-in's name is the built-in's
    assert f"--plant {{{','.join([p.name for p in BUILTIN] + installed)}}}" in run.stdout
    assert (f"the plant of the dynamic stage: pybullet, mujoco (the mujoco extra), ideal (the model's own RK4), "
            f"fmu (the FMU via FMPy), {', '.join(installed[:-1])} or {installed[-1]};") in run.stdout


def test_runaway_is_the_one_test_of_a_diverged_state():
    from cobot7_env.export.fmu_variables import RUNAWAY_Q, RUNAWAY_QD
    from cobot7_env.plants.base import runaway

    q, qd = np.zeros(7), np.zeros(7)
    assert not runaway(q, qd) and not runaway(qd)
    for bad_q, bad_qd in [(np.r_[np.nan, np.zeros(6)], qd), (q, np.r_[np.zeros(6), -np.inf]),
                          (np.full(7, 1.01 * RUNAWAY_Q), qd), (q, np.r_[np.zeros(3), 1.01 * RUNAWAY_QD, np.zeros(3)]),
                          (np.r_[1e308, -1e308, np.zeros(5)], qd)]:
        assert runaway(bad_q, bad_qd)
    assert not runaway(np.full(7, 0.99 * RUNAWAY_Q), np.full(7, -0.99 * RUNAWAY_QD))
    assert runaway(np.r_[np.zeros(6), 2 * RUNAWAY_QD])  # the per-tick test of a speed alone


# --- viscous damping inside the physics (set_damping; issue 24, item 1) ------------------------
ENGINES = ("pybullet", "mujoco", "ideal", "fmu")
#: The engines that claim the exact update of the linear damping over a tick (their classes say how).
EXACT = ("pybullet", "ideal", "fmu")
DAMPINGS = (0.01, 0.1, 1.0, 3.0, 10.0)
Q_MID = np.radians([0.0, 180.0, 0.0, 180.0, 0.0, 180.0, 0.0])  # far from every joint limit


@pytest.fixture(scope="module")
def weightless(model_module):
    """The model without gravity, and one plant of it per engine (the FMU built once)."""
    m = model_module.replace(gravity=np.zeros(3))
    plants = {name: make_plant(name, m) for name in ENGINES}
    yield m, plants
    for p in plants.values():
        p.close()


@pytest.fixture(scope="module")
def model_module():
    from cobot7_env.model import Model

    return Model.default()


def _released(plant, joint: int, b, ticks: int) -> np.ndarray:
    """The velocity of ``joint`` after each of ``ticks`` torque-free ticks, released at 1 rad/s
    from Q_MID with every other joint at rest, under damping b."""
    plant.set_damping(b)
    qd0 = np.zeros(7)
    qd0[joint] = 1.0
    plant.reset(Q_MID, qd0)
    out = []
    for _ in range(ticks):
        plant.step(np.zeros(7))
        out.append(plant.state()[1][joint])
    return np.array(out)


@pytest.mark.parametrize("name", ENGINES)
def test_damping_never_reverses_a_released_joint(weightless, name):
    """Every joint, released alone at 1 rad/s without gravity, under b = 0.01-10 N m s/rad on every
    joint: its velocity never changes sign over 0.3 s (an explicit -b qd held over the 1 ms tick
    alternates from b dt / I = 2 on, b = 1 on joint 7)."""
    _, plants = weightless
    for joint in range(7):
        for b in DAMPINGS:
            v = _released(plants[name], joint, np.full(7, b), 300)
            assert np.all(v > 0), (joint, b, v[v <= 0][:5])


@pytest.mark.parametrize("name", EXACT)
def test_exact_damping_decays_as_exp_of_the_joints_inertia(weightless, name):
    """b on the released joint only: over the first 5 ticks its velocity is exp(-b t / I) within 2 %,
    I = 1 / (M^-1)_jj (the inertia it sees with the other joints free), to b dt / I = 20 (joint 7,
    b = 10; an explicit update's factor 1 - b dt / I would be -19 there). Where the exponential is
    below 1e-3, the other joints' motion (which the damping's impulse starts) feeds back into the
    joint by ~3e-6 rad/s (~1e-5 on PyBullet, whose inertias are its reading of the URDF's): 3e-5
    rad/s of the 1 rad/s start is allowed on top."""
    from cobot7_env.model import dynamics as dyn

    m, plants = weightless
    minv = np.linalg.inv(dyn.mass_matrix(m, Q_MID))
    for joint in range(7):
        for b in DAMPINGS:
            bb = np.zeros(7)
            bb[joint] = b
            v = _released(plants[name], joint, bb, 5)
            ref = np.exp(-b * minv[joint, joint] * 1e-3 * np.arange(1, 6))
            np.testing.assert_allclose(v, ref, rtol=0.02, atol=3e-5, err_msg=f"joint {joint + 1}, b = {b}")


@pytest.mark.parametrize("name", ("ideal", "fmu"))
def test_damped_free_motion_never_gains_kinetic_energy(weightless, name):
    """Without gravity or torque the kinetic energy 1/2 qd^T M qd of a damped arm can only fall
    (the undamped RK4 step keeps it to ~1e-12): every tick, from random velocities."""
    from cobot7_env.model import dynamics as dyn

    m, plants = weightless
    rng = np.random.default_rng(7)
    for b in DAMPINGS:
        plant = plants[name]
        plant.set_damping(np.full(7, b))
        plant.reset(Q_MID, rng.normal(0.0, 1.0, 7))
        energies = []
        for _ in range(100):
            plant.step(np.zeros(7))
            q, qd = plant.state()
            energies.append(0.5 * qd @ dyn.mass_matrix(m, q) @ qd)
        assert np.all(np.diff(energies) <= 1e-12 * energies[0]), b


def test_the_fmu_and_the_ideal_plant_agree_to_the_bit_under_damping(weightless):
    """Both split the damping the same way (csrc/c7plant.c, fmu/src/solver.c): the same bits."""
    _, plants = weightless
    b = np.array([0.5, 2.0, 0.0, 1.0, 3.0, 0.2, 1.0])
    for name in ("ideal", "fmu"):
        plants[name].set_damping(b)
        plants[name].reset(Q0, QD0)
        for k in range(200):
            plants[name].step(np.full(7, 0.5 * np.sin(k / 20)))
    np.testing.assert_array_equal(plants["ideal"].state()[0], plants["fmu"].state()[0])
    np.testing.assert_array_equal(plants["ideal"].state()[1], plants["fmu"].state()[1])


@pytest.mark.parametrize("bad, kind, words", [
    (np.full(6, 1.0), Cobot7ValueError, "expected shape (7,), got (6,)"),
    (np.full(7, -0.1), Cobot7ValueError, "expected values in [0, 10000]"),
    (np.full(7, np.nan), Cobot7ValueError, "expected finite values, got nan"),
    (np.full(7, 2e4), Cobot7ValueError, "expected values in [0, 10000]"),
    (["a"] * 7, Cobot7TypeError, "expected real numbers"),
    ([True] * 7, Cobot7TypeError, "expected real numbers"),
])
def test_bad_damping_is_refused_naming_it(bad, kind, words):
    with pytest.raises(kind, match=r"^damping: ") as exc:
        base.check_damping(bad)
    assert words in str(exc.value)


@pytest.mark.parametrize("name", ("pybullet", "mujoco", "ideal"))
def test_a_copy_keeps_its_damping_and_steps_to_the_same_bits(weightless, name):
    import copy

    m, _ = weightless
    with make_plant(name, m) as plant:
        plant.set_damping(np.full(7, 2.0))
        plant.reset(Q0, QD0)
        plant.step(np.zeros(7))
        twin = copy.deepcopy(plant)
        try:
            np.testing.assert_array_equal(twin.damping, np.full(7, 2.0))
            for p in (plant, twin):
                p.step_many(np.full(7, 0.3), 20)
            np.testing.assert_array_equal(plant.state()[1], twin.state()[1])
        finally:
            twin.close()
