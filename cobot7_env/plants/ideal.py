"""``IdealPlant``: the model's own forward dynamics, integrated with RK4 (no second engine)."""
from __future__ import annotations

import numpy as np

from ..model import dynamics as dyn
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import PlantBase


class IdealPlant(PlantBase):
    """The model's dynamics eq. (20) (with its damping), RK4 at ``dt`` with the torque held
    (the :class:`~.base.Plant` protocol)."""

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
