"""Computed-torque tracking control, the paper's eq. (24)-(25) (robosuite-style controller object).

With e = q_d - q:  y = qdd_d + Kd (qd_d - qd) + Kp (q_d - q),  u = M(q) y + C(q, qd) qd + g(q)  (eq. 25),
so that e'' + Kd e' + Kp e = 0 (eq. 24, docs/model.md#equations). The model's viscous damping b qd is part of
inverse dynamics and is compensated too. One RNEA call evaluates M y + C qd + g + b qd exactly.
"""

from __future__ import annotations

import numpy as np

from ..errors import Cobot7ValueError
from ..model import dynamics as dyn
from ..model.params import N_JOINTS, Model
from ..model.spec import SPEC

KP_DEFAULT = SPEC.kp  # docs/model.md#gains: critically damped at 20 rad/s (data/cobot7.toml [control])
KD_DEFAULT = SPEC.kd


def computed_torque(model: Model, q, qd, q_d, qd_d, qdd_d, kp=KP_DEFAULT, kd=KD_DEFAULT) -> np.ndarray:
    """u of eq. (25), unsaturated (7,), N m."""
    y = np.asarray(qdd_d, float) + kd * (np.asarray(qd_d, float) - qd) + kp * (np.asarray(q_d, float) - q)
    return dyn.rnea(model, q, qd, y)


class ComputedTorqueController:
    """The paper's controller as an object an environment and an expert share.

    ``set_goal(q_d, qd_d, qdd_d)`` sets the desired joint state; ``run_controller(q, qd)`` returns
    the torque, saturated at the model's limits; ``saturated`` says whether the last call clipped.
    """

    def __init__(self, model: Model, kp=KP_DEFAULT, kd=KD_DEFAULT, saturate: bool = True):
        self.model = model
        self.kp = np.broadcast_to(np.asarray(kp, float), (N_JOINTS,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, float), (N_JOINTS,)).copy()
        if not (
            np.isfinite(self.kp).all() and np.isfinite(self.kd).all() and (self.kp >= 0).all() and (self.kd >= 0).all()
        ):
            raise Cobot7ValueError(f"gains must be finite and >= 0, got kp={kp}, kd={kd}")
        self.saturate = saturate
        self.saturated = False
        self.goal: tuple[np.ndarray, ...] = (np.zeros(N_JOINTS), np.zeros(N_JOINTS), np.zeros(N_JOINTS))

    def set_goal(self, q_d, qd_d=None, qdd_d=None) -> None:
        z = np.zeros(N_JOINTS)
        self.goal = tuple(np.array(x if x is not None else z, dtype=float) for x in (q_d, qd_d, qdd_d))

    def run_controller(self, q, qd) -> np.ndarray:
        q_d, qd_d, qdd_d = self.goal
        u = computed_torque(self.model, q, qd, q_d, qd_d, qdd_d, self.kp, self.kd)
        if self.saturate:
            lim = self.model.tau_max
            self.saturated = bool(np.any(np.abs(u) > lim))
            if self.saturated:
                u = np.clip(u, -lim, lim)
        return u
