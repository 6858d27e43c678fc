"""The generated MuJoCo model (export/mujoco.py): MuJoCo's mass matrix and bias forces are the
model's M and C qd + g, frames are DH frames, no contacts, damping, gravity and payload carried over."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError
from cobot7_env.export import mujoco as mjx
from cobot7_env.model import Model
from cobot7_env.model import dynamics as dyn
from cobot7_env.model import kinematics as kin

from ..conftest import random_q

mujoco = pytest.importorskip("mujoco")

PAYLOAD = dict(payload_mass=2.0, payload_offset=(0.03, -0.02, 0.06))  # off-axis: a full inertia


def _full_mass_matrix(m, d) -> np.ndarray:
    M = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, M)  # mujoco >= 3.4
    except TypeError:
        mujoco.mj_fullM(m, M, d.qM)  # 3.3
    return M


def _forward(mj_model, q, qd=None):
    d = mujoco.MjData(mj_model)
    d.qpos[:] = q
    d.qvel[:] = 0.0 if qd is None else qd
    mujoco.mj_forward(mj_model, d)
    return d


@pytest.mark.parametrize("variant", ["nominal", "payload", "lunar_gravity"])
def test_mass_matrix_and_bias_forces_are_the_model(model, variant):
    plant_model = {"nominal": model, "payload": model.replace(**PAYLOAD),
                   "lunar_gravity": model.replace(gravity=(0.0, 0.0, -1.62))}[variant]
    mj_model = mjx.mujoco_model(plant_model)
    rng = np.random.default_rng(3)
    for q in random_q(model, 50, seed=11):
        qd = rng.uniform(-2.0, 2.0, 7)
        d = _forward(mj_model, q, qd)
        np.testing.assert_allclose(_full_mass_matrix(mj_model, d), dyn.mass_matrix(plant_model, q), rtol=0, atol=1e-9)
        bias = dyn.compute_coriolis_matrix(plant_model, q, qd) @ qd + dyn.compute_gravity(plant_model, q)
        np.testing.assert_allclose(d.qfrc_bias, bias, rtol=0, atol=1e-9)


def test_the_payload_changes_what_mujoco_computes(model):
    """The comparison above can fail: the nominal MuJoCo model is not the payload model."""
    q = model.q_mid
    d = _forward(mjx.mujoco_model(model), q)
    assert np.abs(d.qfrc_bias - dyn.compute_gravity(model.replace(**PAYLOAD), q)).max() > 1.0


def test_bodies_are_the_dh_frames_and_the_payload_is_in_link_7(model):
    plant_model = model.replace(**PAYLOAD)
    mj_model = mjx.mujoco_model(plant_model)
    mass, com, _ = plant_model.body_inertials()
    np.testing.assert_allclose(mj_model.body_mass[1:], mass, rtol=0, atol=1e-12)
    assert mj_model.body_mass[-1] == pytest.approx(model.mass[6] + 2.0)
    for q in random_q(model, 10, seed=5):
        d = _forward(mj_model, q)
        T = kin.frames(model, q)
        for i, name in enumerate(mjx.BODY_NAMES):
            body = mj_model.body(name).id
            np.testing.assert_allclose(d.xpos[body], T[i + 1, :3, 3], atol=1e-12)
            np.testing.assert_allclose(d.xmat[body].reshape(3, 3), T[i + 1, :3, :3], atol=1e-12)
            R = T[i + 1, :3, :3]  # the centre of mass, COM in DH frame i
            np.testing.assert_allclose(d.xipos[body], T[i + 1, :3, 3] + R @ com[i], atol=1e-12)
        ee, payload = mj_model.site("ee").id, mj_model.site("payload").id
        np.testing.assert_allclose(d.site_xpos[ee], T[7, :3, 3], atol=1e-12)
        np.testing.assert_allclose(d.site_xpos[payload], T[7, :3, :3] @ PAYLOAD["payload_offset"] + T[7, :3, 3],
                                   atol=1e-12)


def test_damping_and_gravity_are_carried_over(model):
    b = np.linspace(0.1, 0.7, 7)
    plant_model = model.replace(damping=b, gravity=(0.5, 0.0, -9.0))
    mj_model = mjx.mujoco_model(plant_model)
    np.testing.assert_array_equal(mj_model.dof_damping, b)
    np.testing.assert_array_equal(mj_model.opt.gravity, [0.5, 0.0, -9.0])
    qd = np.linspace(-1.0, 1.0, 7)
    d = _forward(mj_model, model.q_mid, qd)
    np.testing.assert_allclose(d.qfrc_passive, -b * qd, rtol=0, atol=1e-15)
    assert not mj_model.dof_armature.any() and not mj_model.dof_frictionloss.any()


def test_torque_input_timestep_and_integrators(model):
    mj_model = mjx.mujoco_model(model)
    assert mj_model.opt.timestep == 1e-3
    assert mj_model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST == \
        {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}[mjx.DEFAULT_INTEGRATOR]
    assert mjx.mujoco_model(model, dt=5e-4, integrator="RK4").opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert mj_model.nu == 7 and not mj_model.actuator_ctrllimited.any() and not mj_model.actuator_forcelimited.any()
    np.testing.assert_array_equal(mj_model.actuator_trnid[:, 0], [mj_model.joint(n).id for n in mjx.JOINT_NAMES])
    d = mujoco.MjData(mj_model)
    d.qpos[:] = model.q_mid
    tau = np.linspace(-50.0, 50.0, 7)  # beyond tau_max on joints 5-7: not clamped by the plant
    d.ctrl[:] = tau
    mujoco.mj_forward(mj_model, d)
    np.testing.assert_array_equal(d.qfrc_actuator, tau)


def test_joint_limits_are_the_models_unless_the_stops_are_off(model):
    on, off = mjx.mujoco_model(model), mjx.mujoco_model(model, limit_stops=False)
    assert on.jnt_limited.all() and not off.jnt_limited.any()
    np.testing.assert_array_equal(on.jnt_range, np.column_stack([model.q_min, model.q_max]))
    np.testing.assert_array_equal(on.jnt_solref, np.tile(mjx.LIMIT_SOLREF, (7, 1)))


def _with_contacts(mj_model, raw: bool = False):
    """The model with collision detection on (the generator switches it off) and, if ``raw``,
    every geom colliding (as a URDF's collision cylinders, loaded as they are)."""
    mj_model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    if raw:
        for field in ("geom_contype", "geom_conaffinity", "body_contype", "body_conaffinity"):
            getattr(mj_model, field)[:] = 1
    return mj_model


def test_no_contacts_at_mid_range_and_random_poses(model):
    mj_model = mjx.mujoco_model(model)
    assert mj_model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not mj_model.geom_contype.any() and not mj_model.geom_conaffinity.any()
    checked = _with_contacts(mjx.mujoco_model(model))
    for q in [model.q_mid, *random_q(model, 50, seed=2)]:
        d = _forward(checked, q)
        assert d.ncon == 0 and d.nefc == 0
    # ... where the same cylinders, colliding, touch each other (so the test above can fail):
    # 20 contacts in mujoco 3.17, 5 in 3.3.7
    assert _forward(_with_contacts(mjx.mujoco_model(model), raw=True), model.q_mid).ncon >= 3


def test_geoms_carry_no_mass(model):
    mj_model = mjx.mujoco_model(model)
    assert mj_model.ngeom >= 15
    np.testing.assert_allclose(mj_model.body_mass[1:], model.mass, rtol=0, atol=1e-15)


def test_mjcf_text_loads_back(model):
    text = mjx.mjcf_string(model, integrator="RK4")
    assert "GENERATED" in text and 'integrator="RK4"' in text
    loaded, direct = mujoco.MjModel.from_xml_string(text), mjx.mujoco_model(model, integrator="RK4")
    assert (loaded.nbody, loaded.njnt, loaded.nu, loaded.ngeom) == (direct.nbody, direct.njnt, direct.nu, direct.ngeom)
    np.testing.assert_allclose(loaded.jnt_range, direct.jnt_range, atol=1e-5)  # 6 digits in the text


def test_an_unrealisable_inertia_is_a_model_error():
    with pytest.raises(Cobot7ValueError, match="model: MuJoCo cannot compile it: .*inertia"):
        mjx.mujoco_model(Model.load(variant="paper"))  # Table 3 breaks the triangle inequality


@pytest.mark.parametrize("kwargs, error, match", [
    ({"dt": 0.0}, Cobot7ValueError, r"dt: expected a finite step > 0 s, got 0.0"),
    ({"dt": "1e-3"}, Cobot7TypeError, r"dt: expected a real number"),
    ({"dt": float("nan")}, Cobot7ValueError, r"dt: "),
    ({"integrator": "Euler"}, Cobot7ValueError, r"integrator: expected one of \('implicitfast', 'RK4'\), got 'Euler'"),
    ({"limit_stops": "yes"}, Cobot7TypeError, r"limit_stops: expected True or False"),
])
def test_bad_arguments_name_themselves(model, kwargs, error, match):
    with pytest.raises(error, match=match):
        mjx.mujoco_spec(model, **kwargs)


def test_the_model_must_be_a_model():
    with pytest.raises(Cobot7TypeError, match="model: expected a cobot7_env.Model"):
        mjx.mujoco_spec("cobot7.toml")
