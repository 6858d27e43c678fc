"""`Robot`: the public face of the model and its algorithms (kinematics, dynamics).

A thin object over the constant :class:`~cobot7_env.model.Model` and the free functions of
``kinematics`` and ``dynamics``; it adds nothing to the physics, only a convenient place to call it.
"""

from __future__ import annotations

import numpy as np

from ..errors import Cobot7TypeError
from . import dynamics as dyn
from . import kinematics as kin
from .params import Model

__all__ = ["Robot"]


class Robot:
    """The default robot (or any checked model). All arrays are float64, radians, metres, base frame.

    Example:
        >>> robot = Robot.default()
        >>> robot.fk(robot.q_mid)[:3, 3]  # straight-up pose: the arm's full height
    """

    def __init__(self, model: Model):
        if not isinstance(model, Model):
            raise Cobot7TypeError(f"model: expected a cobot7_env.Model, got {type(model).__name__}")
        self.model = model

    @classmethod
    def default(cls, variant: str = "default") -> Robot:
        """The default robot (docs/model.md#robot); ``variant="paper"`` uses Table 3's inertias as printed."""
        return cls(Model.load(variant=variant))

    def with_model(self, **changes) -> Robot:
        """A robot on a changed model, e.g. ``robot.with_model(payload_mass=2.0)``."""
        return Robot(self.model.replace(**changes))

    # --- limits ---------------------------------------------------------------------------
    @property
    def q_min(self) -> np.ndarray:
        return self.model.q_min

    @property
    def q_max(self) -> np.ndarray:
        return self.model.q_max

    @property
    def q_mid(self) -> np.ndarray:
        return self.model.q_mid

    @property
    def tau_max(self) -> np.ndarray:
        return self.model.tau_max

    def limit_margin(self, q) -> np.ndarray:
        """Normalised distance to the nearer limit per joint: 0 at a limit, 0.5 at mid-range."""
        return kin.limit_margin(self.model, kin.check_q(q, batch=True))

    # --- kinematics, eq. (1)-(10) --------------------------------------------------------------
    def fk(self, q) -> np.ndarray:
        """Pose T_7^0 of frame 7 (4, 4); for q of shape (N, 7), (N, 4, 4)."""
        q = kin.check_q(q, batch=True, finite=False)  # fk_fast's C core / fk check finiteness
        if q.ndim == 1:
            return kin.fk_fast(self.model, q)
        return kin.fk(self.model, q)

    def frames(self, q) -> np.ndarray:
        """T_k^0 for k = 0..7 (8, 4, 4) (T_0 = I); batched (N, 8, 4, 4)."""
        return kin.frames(self.model, q)

    def jacobian(self, q) -> np.ndarray:
        """Geometric Jacobian [J_T; J_R] of the end effector (6, 7), eq. (6)-(7)."""
        return kin.jacobian_fast(self.model, q)

    def analytic_jacobian(self, q) -> np.ndarray:
        """J(eta_2, q) = [J_T; Q^{-1}(eta_2) J_R], eq. (10); SingularOrientationError at theta = +-pi/2."""
        q = kin.check_q(q, finite=False)
        return kin._analytic_jacobian_from(kin.fk_fast(self.model, q), kin.jacobian_fast(self.model, q))[0]

    def pose(self, q) -> np.ndarray:
        """eta = [x, y, z, psi, theta, phi] of the end effector (Z-Y-X angles, docs/model.md#equations)."""
        return kin._pose_vector(self.fk(q))  # a checked, finite pose: no second check

    def manipulability(self, q) -> float:
        """sqrt(det(J J^T)) of the geometric Jacobian (Yoshikawa)."""
        return kin._manipulability(self.jacobian(q))

    # --- dynamics, eq. (20)-(23) -----------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (7, 7), eq. (21)."""
        return dyn.mass_matrix(self.model, q)

    def coriolis_matrix(self, q, qd) -> np.ndarray:
        """C(q, qd) (7, 7) from the Christoffel symbols, eq. (23)."""
        return dyn.compute_coriolis_matrix(self.model, q, qd)

    def gravity(self, q) -> np.ndarray:
        """g(q) (7,), eq. (22), N m."""
        return dyn.compute_gravity(self.model, q)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = M qdd + C qd + g + b qd (7,), N m (recursive Newton-Euler)."""
        return dyn.rnea(self.model, q, qd, qdd)

    def forward_dynamics(self, q, qd, tau) -> np.ndarray:
        """qdd = M^{-1} (tau - C qd - g - b qd) (7,), rad/s^2 (Cholesky solve)."""
        return dyn.forward_dynamics(self.model, q, qd, tau)

    def kinetic_energy(self, q, qd) -> float:
        return dyn.kinetic_energy(self.model, q, qd)

    def potential_energy(self, q) -> float:
        return dyn.potential_energy(self.model, q)

    def __repr__(self) -> str:
        return f"Robot({self.model!r})"
