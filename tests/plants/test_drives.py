"""The drive trains (docs/model.md#drives) on every plant that can represent them: the ideal
plant integrates the model's law, MuJoCo gets the armature and the damping exactly (its mass
matrix and bias forces are the model's) and its friction-loss constraint in place of the smooth
Coulomb law (the difference measured and bounded here); PyBullet refuses them."""

from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import Cobot7ValueError
from cobot7_env.model import Model
from cobot7_env.model import dynamics as dyn
from cobot7_env.model.modelfile import DRIVES_FILE
from cobot7_env.plants.base import make_plant
from cobot7_env.plants.ideal import IdealPlant

from ..conftest import random_q

Q0 = np.radians([10.0, 150.0, -20.0, 120.0, 15.0, 140.0, 5.0])  # inside every joint's limits
QD0 = np.array([0.2, -0.1, 0.3, 0.0, 0.1, -0.2, 0.4])


@pytest.fixture(scope="module")
def drives() -> Model:
    return Model.load(DRIVES_FILE)


def _run(plant, model: Model, seconds: float, amplitude: np.ndarray) -> np.ndarray:
    """Joint positions (n, 7) after every tick from rest at Q0 under the model's gravity torque
    plus ``amplitude`` sin(2 pi t + j) on joint j (1 Hz)."""
    plant.reset(Q0)
    out = []
    for i in range(int(round(seconds / plant.dt))):
        q, _ = plant.state()
        plant.step(dyn.compute_gravity(model, q) + amplitude * np.sin(2 * np.pi * i * plant.dt + np.arange(7)))
        out.append(plant.state()[0])
    plant.close()
    return np.array(out)


# --- the ideal plant --------------------------------------------------------------------------------
def test_the_ideal_plant_integrates_the_drives(drives):
    """The ideal plant's tick is the model's RK4 step with the viscous friction split off (as for
    the damping): without friction exactly dyn.rk4_step, with it within the splitting's error
    of the plain RK4 step of the whole law."""
    inert = drives.replace(gear_viscous=np.zeros(7), gear_coulomb=np.zeros(7))
    plant = IdealPlant(inert)
    plant.reset(Q0, QD0)
    q, qd, tau = Q0.copy(), QD0.copy(), np.full(7, 0.3)
    for _ in range(50):
        plant.step(tau)
        q, qd = dyn.rk4_step(inert, q, qd, tau, 1e-3)
    np.testing.assert_array_equal(plant.state()[0], q)
    plant = IdealPlant(drives)
    plant.reset(Q0, QD0)
    plant.step(tau)
    q1, qd1 = dyn.rk4_step(drives, Q0, QD0, tau, 1e-3)
    np.testing.assert_allclose(plant.state()[1], qd1, rtol=0, atol=1e-6)
    assert np.abs(plant.state()[1] - dyn.rk4_step(inert, Q0, QD0, tau, 1e-3)[1]).max() > 1e-3  # friction acts


def test_the_ideal_plant_falls_slower_with_the_rotors(model, drives):
    fall = [_run(IdealPlant(m), m.replace(gravity=(0.0, 0.0, 0.0)), 0.3, np.zeros(7)) for m in (model, drives)]
    assert np.abs(fall[1][-1] - Q0).max() < 0.5 * np.abs(fall[0][-1] - Q0).max()


# --- PyBullet ----------------------------------------------------------------------------------------
def test_pybullet_refuses_a_model_with_drives(drives):
    pytest.importorskip("pybullet")
    with pytest.raises(Cobot7ValueError, match=r"^model: the pybullet plant cannot represent .*drive trains.*\"mujoco\""):
        make_plant("pybullet", drives)


def test_pybullet_takes_a_drives_table_without_effect(model):
    pytest.importorskip("pybullet")
    ratios_only = model.replace(gear_ratio=np.full(7, 100.0))
    assert not ratios_only.has_drives
    make_plant("pybullet", ratios_only).close()


# --- MuJoCo ------------------------------------------------------------------------------------------
mujoco = pytest.importorskip("mujoco")
from cobot7_env.export import mujoco as mjx  # noqa: E402
from cobot7_env.plants.mujoco import MujocoPlant  # noqa: E402


def test_mujoco_has_the_armature_damping_and_friction_loss(drives):
    m = mjx.mujoco_model(drives)
    np.testing.assert_array_equal(m.dof_armature, drives.armature)
    np.testing.assert_array_equal(m.dof_damping, drives.joint_damping)
    np.testing.assert_array_equal(m.dof_frictionloss, drives.gear_coulomb)


def test_mass_matrix_and_bias_forces_with_drives_are_the_model(drives):
    mj_model = mjx.mujoco_model(drives)
    rng = np.random.default_rng(13)
    for q in random_q(drives, 30, seed=17):
        qd = rng.uniform(-2.0, 2.0, 7)
        d = mujoco.MjData(mj_model)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(mj_model, d)
        M = np.zeros((7, 7))
        try:
            mujoco.mj_fullM(mj_model, d, M)  # mujoco >= 3.4
        except TypeError:
            mujoco.mj_fullM(mj_model, M, d.qM)  # 3.3
        np.testing.assert_allclose(M, dyn.mass_matrix(drives, q), rtol=0, atol=1e-9)
        bias = dyn.compute_coriolis_matrix(drives, q, qd) @ qd + dyn.compute_gravity(drives, q)
        np.testing.assert_allclose(d.qfrc_bias, bias, rtol=0, atol=1e-9)
        # MuJoCo's passive force is the viscous part of the model's friction
        np.testing.assert_allclose(d.qfrc_passive, -drives.joint_damping * qd, rtol=0, atol=1e-12)


def test_without_coulomb_friction_mujoco_rk4_is_the_ideal_plant(drives):
    """Armature and viscous friction alone: MuJoCo's RK4 and the ideal plant integrate the same
    dynamics (1 s, measured 2.8e-7 rad: the ideal plant's split viscous step)."""
    m = drives.replace(gear_coulomb=np.zeros(7))
    amp = 3.0 * drives.gear_coulomb
    gap = np.abs(_run(IdealPlant(m), m, 1.0, amp) - _run(MujocoPlant(m, integrator="RK4", limit_stops=False), m, 1.0, amp))
    assert gap.max() <= 1e-6


def test_mujoco_friction_loss_against_the_smooth_coulomb_law(drives):
    """The bound of docs/model.md#drives. 1 s from rest at Q0 under gravity compensation plus a
    1 Hz sine of 3 tau_c per joint (the joints slide: 0.03 .. 0.29 rad of travel), the ideal plant
    (tau_c tanh(qd / v_eps)) against MuJoCo (frictionloss tau_c, its soft friction constraint)
    under RK4: measured 9.8e-3 rad (joint 6), about 3 % of the travel; the two differ most where
    a joint turns (the constraint holds it longer than the smooth law). The bound can fail:
    MuJoCo without the friction loss gets 0.44 rad away."""
    amp = 3.0 * drives.gear_coulomb
    ideal = _run(IdealPlant(drives), drives, 1.0, amp)
    mj = _run(MujocoPlant(drives, integrator="RK4", limit_stops=False), drives, 1.0, amp)
    assert np.abs(ideal - mj).max() <= 0.015
    assert np.abs(ideal - Q0).max() > 0.2  # the joints did slide
    frictionless = drives.replace(gear_coulomb=np.zeros(7))
    mj0 = _run(MujocoPlant(frictionless, integrator="RK4", limit_stops=False), drives, 1.0, amp)
    assert np.abs(ideal - mj0).max() > 0.1
