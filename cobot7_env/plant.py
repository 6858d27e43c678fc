"""Plants the controller drives at 1 kHz, behind one interface:

    plant.dt; plant.reset(q0, qd0=None); plant.step(tau); plant.state() -> (q, qd); plant.close()

``IdealPlant`` integrates the model's own forward dynamics with RK4; ``PyBulletPlant`` is the
generated URDF in PyBullet (its own client). Both may carry a model the controller does not know
(payload, damping), which is how model mismatch is set up.
"""
from __future__ import annotations

import numpy as np

from . import dynamics as dyn
from .kinematics import check_q
from .model import N_JOINTS, Model
from .sim import PyBulletSim


class IdealPlant:
    """The model's dynamics eq. (20) (with its damping), RK4 at ``dt`` with the torque held."""

    def __init__(self, model: Model, dt: float = 1e-3):
        self.model, self.dt = model, float(dt)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)

    def reset(self, q0, qd0=None) -> None:
        self.q = check_q(q0, "q0").copy()
        self.qd = np.zeros(N_JOINTS) if qd0 is None else check_q(qd0, "qd0").copy()

    def step(self, tau) -> None:
        self.q, self.qd = dyn.rk4_step(self.model, self.q, self.qd, tau, self.dt)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qd.copy()

    def close(self) -> None:
        pass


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
