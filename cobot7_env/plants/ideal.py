"""``IdealPlant``: the model's own forward dynamics, integrated with RK4 (no second engine)."""
from __future__ import annotations

import numpy as np

from ..model import dynamics as dyn
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import PlantBase
from .stops import LimitStops, check_limit_stops


class IdealPlant(PlantBase):
    """The model's dynamics eq. (20) (with its damping), RK4 at ``dt`` with the torque held
    (the :class:`~.base.Plant` protocol).

    Args:
        model: the plant's model. dt: the tick, s.
        limit_stops: False (default): the joints are free, as the model is; True: rigid,
            inelastic stops at the model's joint limits after every tick
            (:class:`~cobot7_env.plants.stops.LimitStops`: the joints never end a tick outside them).
    """

    def __init__(self, model: Model, dt: float = 1e-3, limit_stops: bool = False):
        self.limit_stops = check_limit_stops(limit_stops)
        self.model, self.dt = model, float(dt)
        self._stops = LimitStops(model) if self.limit_stops else None
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)

    def reset(self, q0, qd0=None) -> None:
        self.q = check_q(q0, "q0").copy()
        self.qd = np.zeros(N_JOINTS) if qd0 is None else check_q(qd0, "qd0").copy()

    def step(self, tau) -> None:
        self.q, self.qd = dyn.rk4_step(self.model, self.q, self.qd, tau, self.dt)
        if self._stops is not None:
            self._stops.apply(self.q, self.qd)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qd.copy()

    def close(self) -> None:
        pass
