"""The PyBullet plant, the only module that touches PyBullet: one private DIRECT (or GUI) client
per instance (``PyBulletSim``, with markers and TinyRenderer images), and ``PyBulletPlant``, the
:class:`~cobot7_env.plants.base.Plant` over it."""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import Cobot7ValueError, EngineConnectionError
from ..export.fmu_variables import RUNAWAY_QD
from ..export.urdf import REPO_URDF, REVOLUTE_JOINT_INDEX, urdf_string
from ..model._core import _c7
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import MAX_IMAGE_SIZE, PlantBase, check_damping, check_image_size, hold_speed_limit, speed_limit  # noqa: F401  (MAX_IMAGE_SIZE: render()'s limit)
from .cameras import FLOOR_CENTRE, FLOOR_HALF_EXTENTS, FLOOR_RGBA
from .floor_layer import FloorLayer
from .quiet import quiet_fds
from .stops import check_limit_stops

#: PyBullet's own joint-speed cap (btMultiBody's maxCoordinateVelocity, 100 rad/s by default),
#: lifted above the runaway bound (plants.base.runaway): the model's ``qd_limit`` is the one limit,
#: and a diverging PyBullet state is seen as every other engine's.
LIFTED_SPEED_CAP = 10 * RUNAWAY_QD


@functools.cache
def _client_class(bullet_client):
    class Client(bullet_client.BulletClient):
        # BulletClient.__del__ reads _client, which a failed connect never sets (a second GUI).
        _client = -1

    return Client


class PyBulletSim:
    """The arm in its own PyBullet client: fixed base, URDF inertias, velocity motors off.

    Args:
        model: the model the URDF is generated from (payload included); damping is applied by
            the plant as an explicit torque, so PyBullet's own joint damping is set to 0.
        dt: physics time step, s.
        gui: open the PyBullet GUI instead of DIRECT (needs a display).
    """

    def __init__(self, model: Model, dt: float = 1e-3, gui: bool = False):
        import pybullet
        from pybullet_utils import bullet_client

        # A BulletClient (pybullet is untyped), None once closed. Set first: close() and __del__
        # work on a half-built object.
        self.client: Any = None
        self._pb = pybullet
        self.model, self.dt, self.gui = model, float(dt), bool(gui)
        mode = pybullet.GUI if gui else pybullet.DIRECT
        try:
            with quiet_fds(1):  # PyBullet prints "argv[0]=" on every connect
                client = _client_class(bullet_client)(connection_mode=mode)
        except pybullet.error as exc:  # e.g. a second GUI in one process
            raise EngineConnectionError(
                f"cannot connect to PyBullet in {'GUI' if gui else 'DIRECT'} mode: {exc}"
            ) from None
        self.client = client
        self.floor_layers = {}
        c = self.client
        c.setTimeStep(self.dt)
        c.setGravity(*model.gravity)
        # PyBullet's default of 0 substeps and no contacts: a pure articulated-body integrator.
        c.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1)
        text = urdf_string(model)
        if REPO_URDF.exists() and REPO_URDF.read_text() == text:
            path = str(REPO_URDF)
            self.body = c.loadURDF(path, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                path = os.path.join(tmp, "cobot7.urdf")
                Path(path).write_text(text)
                self.body = c.loadURDF(path, useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        self.joints = list(REVOLUTE_JOINT_INDEX)
        for link in range(-1, c.getNumJoints(self.body)):
            c.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        c.changeDynamics(self.body, -1, maxJointVelocity=LIFTED_SPEED_CAP)  # one cap for the whole body
        c.setJointMotorControlArray(self.body, self.joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * N_JOINTS)

    def reset(self, q, qd=None) -> None:
        qd = np.zeros(N_JOINTS) if qd is None else qd
        for j, qi, vi in zip(self.joints, q, qd):
            self.client.resetJointState(self.body, j, float(qi), float(vi))

    def step(self, tau: np.ndarray) -> None:
        self.client.setJointMotorControlArray(
            self.body, self.joints, self._pb.TORQUE_CONTROL, forces=[float(x) for x in tau]
        )
        self.client.stepSimulation()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self.client.getJointStates(self.body, self.joints)
        return (np.array([s[0] for s in states]), np.array([s[1] for s in states]))

    def move_body(self, body: int, position) -> None:
        """Move a marker body (e.g. from ``add_marker``) to ``position`` (3,), m, identity orientation."""
        self.client.resetBasePositionAndOrientation(body, [float(x) for x in position], [0.0, 0.0, 0.0, 1.0])

    def add_marker(self, position, radius: float = 0.01, rgba=(1.0, 0.2, 0.2, 0.8)) -> int:
        """A visual-only sphere (no collision, no mass), e.g. an obstacle or a path point."""
        shape = self.client.createVisualShape(self._pb.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba))
        return self.client.createMultiBody(
            baseMass=0.0, baseVisualShapeIndex=shape, basePosition=[float(x) for x in position]
        )

    def set_camera(
        self, target=(0.1, -0.15, 0.32), distance: float = 1.2, yaw: float = -30.0, pitch: float = -20.0
    ) -> None:
        """Point the GUI's camera (``render``'s arguments); nothing to see in DIRECT mode."""
        self.client.resetDebugVisualizerCamera(distance, yaw, pitch, [float(x) for x in target])

    def render(
        self,
        width: int = 480,
        height: int = 360,
        target=(0.1, -0.15, 0.32),
        distance: float = 1.2,
        yaw: float = -30.0,
        pitch: float = -20.0,
    ) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from PyBullet's TinyRenderer (works in DIRECT);
        ``width`` and ``height`` are ints in [1, MAX_IMAGE_SIZE] (checked: PyBullet would abort)."""
        width, height = check_image_size("width", width), check_image_size("height", height)
        c = self.client
        view = c.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0.0, 2)
        proj = c.computeProjectionMatrixFOV(45.0, width / height, 0.05, 10.0)
        return self._picture(width, height, view, proj, floor=True)[0][..., :3]

    #: TinyRenderer gives a depth buffer with every picture.
    renders_depth = True
    _floor: int | None = None
    _floor_hidden = False  # the floor's alpha set to 0 (TinyRenderer skips it) for a floor layer
    #: This sim's floor layers (read-only arrays, no simulator state) by camera and size, set in
    #: __init__: an env whose plant is rebuilt (a new payload) hands them to the new sim.
    floor_layers: dict

    def _picture(self, width: int, height: int, view, proj, floor: bool) -> tuple[np.ndarray, np.ndarray]:
        """TinyRenderer's (rgba (height, width, 4) uint8, OpenGL depth z (height, width) float32)
        of PyBullet's view and projection matrices, with or without the floor."""
        c = self.client
        if self._floor is None:  # before the first picture (a copy adds its own)
            self._floor = _add_floor(c)
        if self._floor_hidden == floor:
            c.changeVisualShape(self._floor, -1, rgbaColor=list(FLOOR_RGBA) if floor else [0.0] * 4)
            self._floor_hidden = not floor
        # no segmentation mask: nothing reads it (it costs a pass over the pixels and a copy)
        _, _, rgba, zbuf, _ = c.getCameraImage(
            width, height, view, proj, renderer=self._pb.ER_TINY_RENDERER, flags=self._pb.ER_NO_SEGMENTATION_MASK
        )
        return (np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4),
                np.asarray(zbuf, dtype=np.float32).reshape(height, width))  # fmt: skip

    def camera_image(self, view, width: int, height: int, depth: bool = False):
        """(rgb (height, width, 3) uint8, depth (height, width) float32 m or None) of ``view`` (a
        :class:`~cobot7_env.plants.cameras.View`) from TinyRenderer (works in DIRECT). A fixed
        view's floor is drawn once (:mod:`~cobot7_env.plants.floor_layer`), except in the GUI,
        which shows what the client holds."""
        c = self.client
        matrix = c.computeViewMatrix(
            [float(x) for x in view.eye], [float(x) for x in view.target], [float(x) for x in view.up]
        )
        proj = c.computeProjectionMatrixFOV(float(view.fovy), width / height, float(view.near), float(view.far))
        drawn = None
        if view.fixed and not self.gui:
            key = (tuple(matrix), tuple(proj), width, height)
            layer = self.floor_layers.get(key)
            if layer is None:
                layer = self.floor_layers[key] = floor_layer(*key)
            drawn = layer.composite(*self._picture(width, height, matrix, proj, floor=False), with_depth=depth)
        if drawn is None:  # a moving camera, or a surface too close to the floor to lay it in
            rgba, z = self._picture(width, height, matrix, proj, floor=True)
            drawn = rgba[..., :3], z
        rgb, z = drawn
        if not depth or z is None:
            return rgb, None
        # OpenGL's depth buffer z in [0, 1] back to the distance along the view axis, m
        near, far = float(view.near), float(view.far)
        return rgb, (far * near / (far - (far - near) * z)).astype(np.float32)

    def close(self) -> None:
        client = getattr(self, "client", None)  # None too on an object __init__ did not finish
        if client is not None:
            self.client = None
            with contextlib.suppress(Exception):  # already disconnected (e.g. the GUI window was closed)
                client.disconnect()

    def __del__(self):
        self.close()

    # --- pickling: a copy gets its own client, built anew, at the same joint state ------------
    def __getstate__(self) -> dict:
        q, qd = self.state() if self.client is not None else (None, None)
        return {"model": self.model, "dt": self.dt, "gui": self.gui, "q": q, "qd": qd}

    def __setstate__(self, state: dict) -> None:
        # A closed sim copies as closed; markers and other bodies added later are not carried.
        if state["q"] is None:
            self.client, self.model, self.dt, self.gui = None, state["model"], state["dt"], state["gui"]
            self.floor_layers = {}
            return
        self.__init__(state["model"], state["dt"], gui=state["gui"])  # type: ignore[misc]  # how the copy rebuilds its engine
        self.reset(state["q"], state["qd"])


def _add_floor(client) -> int:
    """The cameras' floor (:data:`~cobot7_env.plants.cameras.FLOOR_HALF_EXTENTS`), visual only, in
    ``client`` (a BulletClient): its body."""
    import pybullet

    half, rgba = list(FLOOR_HALF_EXTENTS), list(FLOOR_RGBA)
    shape = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=rgba)
    return client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape, basePosition=list(FLOOR_CENTRE))


def floor_layer(view: tuple, proj: tuple, width: int, height: int) -> FloorLayer:
    """The floor alone in TinyRenderer's picture of PyBullet's ``view`` and ``proj`` matrices,
    drawn in a client of its own holding only the floor, disconnected before it returns (each
    PyBulletSim keeps its own layers: no state outside a sim's own client and its arrays)."""
    import pybullet
    from pybullet_utils import bullet_client

    with quiet_fds(1):
        client = _client_class(bullet_client)(connection_mode=pybullet.DIRECT)
    try:
        _add_floor(client)
        _, _, rgba, zbuf, seg = client.getCameraImage(width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER)
    finally:
        client.disconnect()
    shape = (height, width)
    return FloorLayer(np.asarray(rgba, dtype=np.uint8).reshape(*shape, 4), np.asarray(zbuf).reshape(shape),
                      np.asarray(seg).reshape(shape))  # fmt: skip


def render_scene(model: Model) -> PyBulletSim:
    """A DIRECT client kept only for drawing the arm of a plant that cannot draw itself (the ideal
    plant, the FMU): posed with ``reset(q)`` before each picture, never stepped."""
    return PyBulletSim(model)


class PyBulletPlant(PlantBase):
    """The generated URDF in PyBullet, torque-driven every tick (the :class:`~.base.Plant` protocol).

    Viscous damping b (the model's, or :meth:`set_damping`'s; PyBullet's own joint damping is off)
    is applied as an extra torque (``_c7.damping_torque``, M and the bias c = C qd + g from the
    model the URDF is generated from): PyBullet's semi-implicit Euler step adds ``dt M^-1 (tau -
    c)`` to the velocities, and the extra torque makes that the exact solution over the tick of
    ``M qdd = tau - c - B qd`` with M and c frozen, ``expm(-A dt) qd + A^-1 (I - expm(-A dt))
    M^-1 (tau - c)``, A = M^-1 B: stable for any b (PyBullet's joint damping, like an explicit
    ``-b qd``, is applied from the tick's start velocity and oscillates, then diverges, once
    ``b dt / I`` passes 2), and the torque's own increment is damped within the tick too (a flow
    of the start velocity alone leaves it undamped: joint 7 under b = 1 then settles at 2.35x the
    speed tau / b). Its cost: one ``getJointStates`` and one C call (M, c, a Cholesky, a 7x7
    eigensolve) a tick, only while b > 0.

    Joint limits: PyBullet holds the URDF's revolute limits [q_min, q_max] with its own limit
    constraint, always (``limit_stops`` is True and only True: the URDF is the export layer's).
    A joint driven into a limit passes it by about one tick of its travel and is pushed back
    onto it (~0.5 mrad at 1 rad/s), then rests on it while pushed.

    Joint speeds: PyBullet's own cap (100 rad/s by default, for the whole body) is lifted
    (:data:`LIFTED_SPEED_CAP`); the model's ``qd_limit`` (none by default) is held as on every
    plant (:func:`~.base.hold_speed_limit` after every tick: ``getJointStates`` before and after
    it, and ``resetJointState`` for a joint that outran it; a cost only where a limit is set).

    Drive trains: PyBullet has no armature, so a model with drives (``model.has_drives``) is
    refused (the other plants represent them).

    Args:
        model: the plant's model (payload included; no drives). dt: the tick, s.
        gui: open the PyBullet GUI instead of DIRECT (needs a display).
        limit_stops: True (the only value): the URDF's joint limits are held.
    """

    def __init__(self, model: Model, dt: float = 1e-3, gui: bool = False, limit_stops: bool = True):
        if not check_limit_stops(limit_stops):
            raise Cobot7ValueError(
                "limit_stops: PyBullet always holds the URDF's joint limits, expected "
                "True, got False (the ideal plant and the FMU run without stops)"
            )
        if model.has_drives:  # before any state: no client is connected
            raise Cobot7ValueError(
                "model: the pybullet plant cannot represent the model's drive trains ([drives]: PyBullet "
                'has no armature); use plant="mujoco", "ideal" or "fmu", or a model without [drives]'
            )
        self.model, self.dt, self.gui = model, float(dt), bool(gui)
        self.limit_stops = True
        self.sim = PyBulletSim(model, dt, gui=gui)
        self._params = model.c_params()
        self.damping = np.array(model.damping, dtype=np.float64)
        self._b = self.damping if self.damping.any() else None
        self._tau_f = np.empty(N_JOINTS)
        self._qd_limit = speed_limit(model)
        # Bound once: ``BulletClient.__getattr__`` builds a partial on every attribute access
        # (~3 us, against ~30 us per tick of the environments' torque mode).
        client, pb = self.sim.client, self.sim._pb
        self._set_torque = functools.partial(
            client.setJointMotorControlArray, self.sim.body, self.sim.joints, pb.TORQUE_CONTROL
        )
        self._step_simulation = client.stepSimulation
        self._joint_states = functools.partial(client.getJointStates, self.sim.body, self.sim.joints)

    renders_depth = True  # TinyRenderer's depth buffer

    @property
    def renderer(self) -> PyBulletSim:
        """The client's markers and camera (``add_marker``, ``move_body``, ``render``)."""
        return self.sim

    def reset(self, q0, qd0=None) -> None:
        self.sim.reset(check_q(q0, "q0"), None if qd0 is None else check_q(qd0, "qd0"))

    def set_damping(self, b) -> None:
        """The joints' viscous damping b (7,), N m s/rad (>= 0), from the next tick on."""
        self.damping = check_damping(b)
        self._b = self.damping if self.damping.any() else None

    def step(self, tau) -> None:
        b, limit = self._b, self._qd_limit
        if b is None and limit is None:
            self._set_torque(forces=tau if isinstance(tau, list) else np.asarray(tau, dtype=np.float64).tolist())
            self._step_simulation()  # PyBullet clears the motor torques after every step: set at each tick
            return
        start, qd = self.state()
        tau = np.asarray(tau, dtype=np.float64)
        if b is not None:
            tau = tau + _c7.damping_torque(self._params, start, qd, tau, b, self.dt, self._tau_f)
        self._set_torque(forces=tau.tolist())
        self._step_simulation()
        if limit is not None:
            self._hold_speed_limit(limit, start)

    def _hold_speed_limit(self, limit: np.ndarray, start: np.ndarray) -> None:
        """The joints that outran ``limit`` over the tick set back (``hold_speed_limit``)."""
        q, qd = self.state()
        for i in np.flatnonzero(hold_speed_limit(limit, self.dt, start, q, qd)):
            self.sim.client.resetJointState(self.sim.body, self.sim.joints[i], float(q[i]), float(qd[i]))

    def step_many(self, tau, n: int) -> None:
        if self._b is not None or self._qd_limit is not None:
            return super().step_many(tau, n)
        forces = tau if isinstance(tau, list) else np.asarray(tau, dtype=np.float64).tolist()
        set_torque, step_simulation = self._set_torque, self._step_simulation
        for _ in range(n):
            set_torque(forces=forces)
            step_simulation()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        states = self._joint_states()
        return np.array([x[0] for x in states]), np.array([x[1] for x in states])

    def close(self) -> None:
        self.sim.close()

    # --- pickling (and copy.deepcopy): the engine's state is the joint state --------------------
    def __getstate__(self) -> dict:
        """What a copy needs: the constructor's arguments and the joint state (None once closed).
        The copy opens its own client (a GUI one if this one is: PyBullet allows one per process)."""
        closed = self.sim.client is None
        q, qd = (None, None) if closed else self.state()
        return {"model": self.model, "dt": self.dt, "gui": self.gui, "q": q, "qd": qd, "damping": self.damping}

    def __setstate__(self, state: dict) -> None:
        if state["q"] is None:  # a closed plant copies as closed: no client to open
            self.model, self.dt, self.gui = state["model"], state["dt"], state["gui"]
            self.damping = state["damping"]
            self.sim = PyBulletSim.__new__(PyBulletSim)
            self.sim.__setstate__(state)
            return
        self.__init__(state["model"], state["dt"], gui=state["gui"])  # type: ignore[misc]  # how the copy rebuilds its engine
        self.set_damping(state["damping"])
        self.sim.reset(state["q"], state["qd"])
