"""Generate the MuJoCo model of the arm from the one model, through ``mujoco.MjSpec`` (never
hand-written MJCF): :func:`mujoco_spec` builds the spec, :func:`mujoco_model` compiles it and
:func:`mjcf_string` writes it out as MJCF (e.g. to open it in MuJoCo's viewer). Needs the
``mujoco`` extra (``pip install 'cobot7-env[mujoco]'``).

Frames. MuJoCo places a hinge anywhere in its body (``pos`` and ``axis`` in the body's frame), so
every body frame here *is* DH frame i, link 6 included (the URDF needs the extra link
``link6_dh`` for a_6 != 0; MuJoCo does not): body i sits at D_i = Tz(d_i) Tx(a_i) Rx(alpha_i) in
body i-1 (``pos`` (a_i, 0, d_i), ``quat`` of Rx(alpha_i)), and its hinge turns about z_{i-1} as
frame i sees it at q = 0, through O_{i-1} = D_i^-1 0 = (-a_i, -d_i sin alpha_i, -d_i cos alpha_i)
with axis (0, sin alpha_i, cos alpha_i), so that T_i = T_{i-1} Rz(q_i) D_i as in eq. (1).

What is carried over from the model (``Model``), and the choices made here:

* inertials: ``model.body_inertials()`` (mass, COM and inertia about the COM in DH frame i, the
  payload point mass merged into link 7), given as each body's explicit ``fullinertia``; the
  geoms carry no mass (``inertiafromgeom`` false);
* gravity ``model.gravity``; viscous damping ``model.joint_damping`` (the joint's and the gear's)
  as MuJoCo's joint damping (integrated by the engine: explicitly under RK4, implicitly under
  implicitfast); the drives' armature ``model.armature`` as MuJoCo's ``armature`` (the same
  M + diag(a)); their Coulomb friction as ``frictionloss``, MuJoCo's friction-loss constraint,
  which holds a joint at rest below tau_c where the model's smooth law tau_c tanh(qd / v_eps)
  creeps (docs/model.md#drives; ``tests/plants/test_drives.py`` measures the difference);
* torque input: one ``motor`` actuator per joint (gear 1, ``ctrl`` = joint torque, N m), with no
  control or force limit, like PyBullet's TORQUE_CONTROL: saturation at tau_max is the
  controller's (the envs' ``Arm``), not the plant's;
* time step ``dt`` (1 ms, docs/model.md#gains) and ``integrator``: "implicitfast" (default) or "RK4".
  implicitfast is MuJoCo's recommended integrator: one dynamics evaluation per tick (RK4 needs
  four, ~2.5x the time), stable for any damping and stiff limit stops, first order in dt like
  PyBullet's semi-implicit Euler, and an integration of the engine's own rather than the
  model's RK4 (the point of a second engine). "RK4" holds the torque over the tick as the
  model's own RK4 (``IdealPlant``, the FMU) does and agrees with it to ~1e-9 rad after a 1 s
  fall (``tests/plants/test_mujoco.py``);
* joint limits: with ``limit_stops`` (default) each hinge is limited to [q_min, q_max] by MuJoCo's
  soft limit constraint, time constant :data:`LIMIT_SOLREF` (2 ms, critically damped), as
  PyBullet holds the URDF's limits (it overshoots a limit by ~1 mrad at 1 rad/s and relaxes back
  in a few ms); a joint still gets past its limit, so the envs' v0 termination on q outside the
  limits is the same on both engines. ``limit_stops=False`` frees the joints (the ideal plant and
  the FMU have no limits);
* collisions: none. The geoms (the URDF's cylinders, :data:`LINK_RADIUS`) are visual only
  (``contype`` = ``conaffinity`` = 0): the overlapping link cylinders would otherwise touch
  (~20 self-contacts at mid-range), the PyBullet plant loads its URDF without self-collision and
  there is nothing else in the scene; with no contact the constraint solver has nothing to do.
  Collision detection is switched off too (``disableflags`` contact).

:func:`mjcf_string` is MuJoCo's writer's text, numbers rounded to 6 significant digits (a joint
limit moves by up to ~4e-6 rad); the plant compiles the spec itself, at full precision.
"""

from __future__ import annotations

import ctypes.util
import numbers
import os
import sys

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, require, require_one_of
from ..model.params import N_JOINTS, Model
from .urdf import COLORS, LINK_RADIUS

#: The integrators offered, MJCF names; the first is the default (see the module docstring).
INTEGRATORS = ("implicitfast", "RK4")
DEFAULT_INTEGRATOR = INTEGRATORS[0]
#: MuJoCo's solref of the joint-limit constraint: (time constant s, damping ratio). 2 ms: two
#: ticks at 1 ms, the stiffest stop MuJoCo integrates stably (its "refsafe" floor of 2 time steps
#: raises it at a larger dt); with it a joint at a speed limit passes its stop by at most one tick
#: of travel (tests/envs/test_arm.py), as on PyBullet.
LIMIT_SOLREF = (0.002, 1.0)
#: Names in the generated model: joint i (1..7) ``joint{i}``, its actuator ``motor{i}``, body ``link{i}``.
JOINT_NAMES = tuple(f"joint{i + 1}" for i in range(N_JOINTS))
ACTUATOR_NAMES = tuple(f"motor{i + 1}" for i in range(N_JOINTS))
BODY_NAMES = tuple(f"link{i + 1}" for i in range(N_JOINTS))


def import_mujoco():
    """The ``mujoco`` module, or MissingExtraError naming ``pip install 'cobot7-env[mujoco]'``
    (on a headless Linux machine with ``MUJOCO_GL`` unset, :func:`headless_gl` first)."""
    headless_gl()
    return require("mujoco", "mujoco")


def headless_gl() -> str | None:
    """``MUJOCO_GL`` for MuJoCo's renderer on Linux without a display, if unset and before
    ``mujoco`` is first imported (it reads the variable then): ``egl`` where libEGL is installed,
    else ``osmesa`` where libOSMesa is (mujoco's default, GLFW, needs a display). Returns what it
    set, or None."""
    if (
        not sys.platform.startswith("linux")
        or "mujoco" in sys.modules
        or os.environ.get("MUJOCO_GL")
        or os.environ.get("DISPLAY")
        or os.environ.get("WAYLAND_DISPLAY")
    ):
        return None
    for value, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = value
            return value
    return None


def _rgba(name: str) -> list[float]:
    return [float(x) for x in COLORS[name].split()]


def check_dt(dt) -> float:
    """The tick ``dt`` as a float: a real number of seconds, finite and > 0."""
    if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, numbers.Real):
        raise Cobot7TypeError(f"dt: expected a real number of seconds, got {dt!r} ({type(dt).__name__})")
    dt = float(dt)
    if not 0.0 < dt < float("inf"):
        raise Cobot7ValueError(f"dt: expected a finite step > 0 s, got {dt!r}")
    return dt


def check_integrator(integrator) -> str:
    return require_one_of("integrator", integrator, INTEGRATORS)


def _cylinder(mj, body, p0, p1, radius: float, color: str, name: str) -> None:
    """A visual-only cylinder from ``p0`` to ``p1`` in ``body``'s frame (none if they coincide)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    if np.linalg.norm(p1 - p0) < 1e-9:
        return
    body.add_geom(
        name=name,
        type=mj.mjtGeom.mjGEOM_CYLINDER,
        fromto=[*p0, *p1],
        size=[radius, 0, 0],
        rgba=_rgba(color),
        contype=0,
        conaffinity=0,
        mass=0.0,
    )


def _arm_body(mj, parent, model: Model, i: int, mass, com, inertia, limit_stops: bool):
    """Body i+1 (DH frame i+1) with its hinge, inertial and visual geoms."""
    d, a, alpha = float(model.d[i]), float(model.a[i]), float(model.alpha[i])
    ca, sa = np.cos(alpha), np.sin(alpha)
    body = parent.add_body(name=BODY_NAMES[i], pos=[a, 0.0, d], quat=[np.cos(alpha / 2), np.sin(alpha / 2), 0.0, 0.0])
    body.mass = float(mass[i])
    body.ipos = [float(x) for x in com[i]]
    I = inertia[i]  # noqa: E741  (the link's inertia tensor, as the paper writes it)
    body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    body.explicitinertial = True
    o_prev, z_prev = np.array([-a, -d * sa, -d * ca]), np.array([0.0, sa, ca])
    joint = body.add_joint(
        name=JOINT_NAMES[i],
        type=mj.mjtJoint.mjJNT_HINGE,
        pos=list(o_prev),
        axis=list(z_prev),
        damping=float(model.joint_damping[i]),
        armature=float(model.armature[i]),
        frictionloss=float(model.gear_coulomb[i]),
    )
    if limit_stops:
        joint.limited = mj.mjtLimited.mjLIMITED_TRUE
        joint.range = [float(model.q_min[i]), float(model.q_max[i])]
        joint.solref_limit = list(LIMIT_SOLREF)
    else:
        joint.limited = mj.mjtLimited.mjLIMITED_FALSE
    r = LINK_RADIUS[i]
    # As the URDF: the joint housing along z_{i-1} at O_{i-1}, the link from O_{i-1} to O_i (d_i
    # along z_{i-1}, then a_i along x_i).
    _cylinder(
        mj, body, o_prev - 0.6 * r * z_prev, o_prev + 0.6 * r * z_prev, 1.15 * r, "joint", f"joint{i + 1}_housing"
    )
    elbow = o_prev + d * z_prev
    _cylinder(mj, body, o_prev, elbow, r, "link", f"link{i + 1}_d")
    _cylinder(mj, body, elbow, np.zeros(3), r, "link", f"link{i + 1}_a")
    return body


def mujoco_spec(model: Model, dt: float = 1e-3, integrator: str = DEFAULT_INTEGRATOR, limit_stops: bool = True):
    """A new ``mujoco.MjSpec`` of ``model`` (see the module docstring for every choice).

    Args:
        model: the model (payload and damping included). dt: the time step, s.
        integrator: "implicitfast" (default) or "RK4". limit_stops: MuJoCo's soft joint limits on.
    """
    mj = import_mujoco()
    if not isinstance(model, Model):
        raise Cobot7TypeError(f"model: expected a cobot7_env.Model, got {type(model).__name__}")
    dt, integrator = check_dt(dt), check_integrator(integrator)
    if not isinstance(limit_stops, (bool, np.bool_)):
        raise Cobot7TypeError(f"limit_stops: expected True or False, got {limit_stops!r}")
    spec = mj.MjSpec()
    spec.modelname = model.name
    spec.comment = "GENERATED by cobot7_env.export.mujoco from cobot7_env/data/cobot7.toml: do not edit."
    spec.compiler.degree = False
    spec.compiler.autolimits = False
    spec.compiler.inertiafromgeom = mj.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = dt
    spec.option.gravity = [float(x) for x in model.gravity]
    spec.option.integrator = {"RK4": mj.mjtIntegrator.mjINT_RK4, "implicitfast": mj.mjtIntegrator.mjINT_IMPLICITFAST}[
        integrator
    ]
    # No geom collides (module docstring); skipping collision detection altogether saves ~5 %
    # of an implicitfast tick and ~10 % of an RK4 one. Clear the flag to add colliding bodies.
    spec.option.disableflags |= mj.mjtDisableBit.mjDSBL_CONTACT
    world = spec.worldbody
    _cylinder(mj, world, (0, 0, 0), (0, 0, 0.06), 0.08, "base", "pedestal")
    mass, com, inertia = model.body_inertials()
    parent = world
    for i in range(N_JOINTS):
        parent = _arm_body(mj, parent, model, i, mass, com, inertia, bool(limit_stops))
    _cylinder(mj, parent, (0, 0, -0.02), (0, 0, 0.0), 0.8 * LINK_RADIUS[-1], "tool", "flange")
    parent.add_site(name="ee", pos=[0.0, 0.0, 0.0])  # the end effector E, frame 7's origin
    if model.payload_mass > 0:  # where the payload's mass (merged into link 7) sits
        parent.add_site(name="payload", pos=[float(x) for x in model.payload_offset])
    for i in range(N_JOINTS):
        spec.add_actuator(
            name=ACTUATOR_NAMES[i],
            target=JOINT_NAMES[i],
            trntype=mj.mjtTrn.mjTRN_JOINT,
            gear=[1.0, 0, 0, 0, 0, 0],
            ctrllimited=mj.mjtLimited.mjLIMITED_FALSE,
            forcelimited=mj.mjtLimited.mjLIMITED_FALSE,
        )
    return spec


def _compile(spec):
    try:
        return spec.compile()
    except ValueError as exc:  # e.g. an inertia that breaks the triangle inequality
        raise Cobot7ValueError(f"model: MuJoCo cannot compile it: {exc}") from None


def mujoco_model(model: Model, dt: float = 1e-3, integrator: str = DEFAULT_INTEGRATOR, limit_stops: bool = True):
    """The compiled ``mujoco.MjModel`` of :func:`mujoco_spec` (same arguments)."""
    return _compile(mujoco_spec(model, dt, integrator, limit_stops))


def mjcf_string(model: Model, dt: float = 1e-3, integrator: str = DEFAULT_INTEGRATOR, limit_stops: bool = True) -> str:
    """The generated model as MJCF text (``mujoco.MjModel.from_xml_string`` loads it back)."""
    spec = mujoco_spec(model, dt, integrator, limit_stops)
    _compile(spec)
    return spec.to_xml()
