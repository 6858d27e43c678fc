"""The PyBullet plant, the only module that touches PyBullet: one private DIRECT (or GUI) client
per instance (``PyBulletSim``), and ``PyBulletPlant``, the plant interface over it."""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..export.urdf import PYBULLET_LINK_INDEX, REPO_URDF, REVOLUTE_JOINT_INDEX, urdf_string
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model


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

    def fast_io(self):
        """(step(tau), state()) equal to ``step`` and ``state`` minus the ~3 us per call that
        ``BulletClient.__getattr__`` spends building a partial on every attribute access (the
        environments' torque mode has ~30 us per physics tick). Bound to this instance's client."""
        import functools

        client = self.client
        set_torque = functools.partial(client.setJointMotorControlArray, self.body, self.joints,
                                       self._pb.TORQUE_CONTROL)
        step_simulation, joint_states = client.stepSimulation, client.getJointStates
        body, joints = self.body, self.joints

        def step(tau) -> None:
            set_torque(forces=tau if isinstance(tau, list) else tau.tolist())
            step_simulation()

        def state() -> tuple[np.ndarray, np.ndarray]:
            states = joint_states(body, joints)
            return np.array([x[0] for x in states]), np.array([x[1] for x in states])

        return step, state

    def move_body(self, body: int, position) -> None:
        """Move a marker body (e.g. from ``add_marker``) to ``position`` (3,), m, identity orientation."""
        self.client.resetBasePositionAndOrientation(body, [float(x) for x in position], [0.0, 0.0, 0.0, 1.0])

    def link_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of a URDF link, base frame."""
        s = self.client.getLinkState(self.body, PYBULLET_LINK_INDEX[name], computeForwardKinematics=True)
        return np.array(s[4]), np.reshape(self.client.getMatrixFromQuaternion(s[5]), (3, 3))

    def add_marker(self, position, radius: float = 0.01, rgba=(1.0, 0.2, 0.2, 0.8)) -> int:
        """A visual-only sphere (no collision, no mass), e.g. an obstacle or a path point."""
        shape = self.client.createVisualShape(self._pb.GEOM_SPHERE, radius=radius, rgbaColor=list(rgba))
        return self.client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape,
                                           basePosition=[float(x) for x in position])

    def add_polyline(self, points, rgb=(1.0, 0.5, 0.0), width: float = 2.0) -> None:
        for a, b in zip(points[:-1], points[1:]):
            self.client.addUserDebugLine(list(a), list(b), list(rgb), width)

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


class PyBulletPlant:
    """The generated URDF in PyBullet, torque-driven every tick; viscous damping -b qd of the
    plant's model is added to the applied torque explicitly (PyBullet's joint damping is off)."""

    def __init__(self, model: Model, dt: float = 1e-3):
        self.model, self.dt = model, float(dt)
        self.sim = PyBulletSim(model, dt)
        self._b = np.array(model.damping)

    def reset(self, q0, qd0=None) -> None:
        self.sim.reset(check_q(q0, "q0"), None if qd0 is None else check_q(qd0, "qd0"))

    def step(self, tau) -> None:
        tau = np.asarray(tau, dtype=np.float64)
        if self._b.any():
            tau = tau - self._b * self.sim.state()[1]
        self.sim.step(tau)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.sim.state()

    def close(self) -> None:
        self.sim.close()
