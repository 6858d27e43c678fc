"""The PyBullet plant, the only module that touches PyBullet: one private DIRECT (or GUI) client
per instance (``PyBulletSim``, with markers and TinyRenderer images), and ``PyBulletPlant``, the
:class:`~cobot7_env.plants.base.Plant` over it."""
from __future__ import annotations

import contextlib
import functools
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..export.urdf import REPO_URDF, REVOLUTE_JOINT_INDEX, urdf_string
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import PlantBase


@contextlib.contextmanager
def _quiet_stdout():
    """Silence the C-level stdout for a moment: PyBullet prints "argv[0]=" on every connect."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real fd 1 (embedded interpreters): leave it alone
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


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

        self._pb = pybullet
        mode = pybullet.GUI if gui else pybullet.DIRECT
        with _quiet_stdout():
            self.client = bullet_client.BulletClient(connection_mode=mode)
        self.model = model
        self.dt = float(dt)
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
        c.setJointMotorControlArray(self.body, self.joints, pybullet.VELOCITY_CONTROL,
                                    forces=[0.0] * N_JOINTS)

    def reset(self, q, qd=None) -> None:
        qd = np.zeros(N_JOINTS) if qd is None else qd
        for j, qi, vi in zip(self.joints, q, qd):
            self.client.resetJointState(self.body, j, float(qi), float(vi))

    def step(self, tau: np.ndarray) -> None:
        self.client.setJointMotorControlArray(self.body, self.joints, self._pb.TORQUE_CONTROL,
                                              forces=[float(x) for x in tau])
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
        return self.client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape,
                                           basePosition=[float(x) for x in position])

    def render(self, width: int = 480, height: int = 360, target=(0.1, -0.15, 0.32),
               distance: float = 1.2, yaw: float = -30.0, pitch: float = -20.0) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from PyBullet's TinyRenderer (works in DIRECT)."""
        c = self.client
        view = c.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0.0, 2)
        proj = c.computeProjectionMatrixFOV(45.0, width / height, 0.05, 10.0)
        _, _, rgba, _, _ = c.getCameraImage(width, height, view, proj, renderer=self._pb.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]

    def close(self) -> None:
        if self.client is not None:
            try:
                self.client.disconnect()
            except Exception:  # already disconnected (e.g. the GUI window was closed)
                pass
            self.client = None

    def __del__(self):
        self.close()


class PyBulletPlant(PlantBase):
    """The generated URDF in PyBullet, torque-driven every tick (the :class:`~.base.Plant` protocol);
    viscous damping -b qd of the plant's model is added to the applied torque explicitly
    (PyBullet's joint damping is off).

    Args:
        model: the plant's model (payload included). dt: the tick, s.
        gui: open the PyBullet GUI instead of DIRECT (needs a display).
    """

    def __init__(self, model: Model, dt: float = 1e-3, gui: bool = False):
        self.model, self.dt = model, float(dt)
        self.sim = PyBulletSim(model, dt, gui=gui)
        self._b = np.array(model.damping) if np.any(model.damping) else None
        # Bound once: ``BulletClient.__getattr__`` builds a partial on every attribute access
        # (~3 us, against ~30 us per tick of the environments' torque mode).
        client, pb = self.sim.client, self.sim._pb
        self._set_torque = functools.partial(client.setJointMotorControlArray, self.sim.body,
                                             self.sim.joints, pb.TORQUE_CONTROL)
        self._step_simulation = client.stepSimulation
        self._joint_states = functools.partial(client.getJointStates, self.sim.body, self.sim.joints)

    @property
    def renderer(self) -> PyBulletSim:
        """The client's markers and camera (``add_marker``, ``move_body``, ``render``)."""
        return self.sim

    def reset(self, q0, qd0=None) -> None:
        self.sim.reset(check_q(q0, "q0"), None if qd0 is None else check_q(qd0, "qd0"))

    def step(self, tau) -> None:
        if self._b is not None:
            tau = np.asarray(tau, dtype=np.float64) - self._b * self.state()[1]
        # PyBullet clears the motor torques after every stepSimulation: set them at each tick.
        self._set_torque(forces=tau if isinstance(tau, list) else np.asarray(tau, dtype=np.float64).tolist())
        self._step_simulation()

    def step_many(self, tau, n: int) -> None:
        if self._b is not None:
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
