"""Joint-limit stops for the plants whose engine has none: the ideal plant (the model's RK4) and
the FMU (``limit_stops=True`` of :class:`~cobot7_env.plants.ideal.IdealPlant` and
:class:`~cobot7_env.plants.fmu.FmuPlant`). PyBullet and MuJoCo hold the limits with their own
constraints and do not use this module.

The stop is rigid and perfectly inelastic, applied after every tick (a time-stepping contact, as
Moreau's scheme treats one):

* position: a joint the free tick carried past q_min or q_max is put back on that limit;
* velocity: each joint on a limit and moving outward is stopped by an impulse of its own stop,
  which acts on that joint only (a torque impulse ``p = lambda_j e_j``, as a real end stop pushes
  on its own joint), so every joint's velocity changes by ``M(q)^-1 p``: the arm's momentum is
  kept and the kinetic energy never grows. Several joints on their stops at once solve a small
  linear complementarity problem (inward impulses >= 0, outward velocities <= 0, one of the two
  zero per joint; Murty's least-index pivoting, exact for M's positive definite blocks).

Under a torque that keeps pushing, each tick's free motion past the limit is undone and the stop
carries the torque: the joint rests on its limit. The joints never end a tick outside
[q_min, q_max] (tolerance 0: the limit is assigned). Zeroing only the outward velocity of the joint
would be simpler but is not an impact: it can add kinetic energy (a joint's generalized momentum
need not have the sign of its velocity). A stiff spring-damper stop was the alternative: its
stiffness is bounded by the explicit RK4's stability at 1 ms on the lightest joint, and it lets a
joint hitting its stop at the speeds random torques reach (hundreds of rad/s) travel far past it.
"""

from __future__ import annotations

import numpy as np

from ..errors import Cobot7TypeError
from ..model import dynamics as dyn
from ..model._core import _c7
from ..model.params import Model

#: Outward velocities below this count as at rest on the stop (rad/s): the pivoting's round-off.
VELOCITY_TOL = 1e-12


def check_limit_stops(value) -> bool:
    """``limit_stops``: True or False (numpy bools too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise Cobot7TypeError(f"limit_stops: expected True or False, got {value!r} ({type(value).__name__})")
    return bool(value)


class LimitStops:
    """The rigid, inelastic stops of ``model``'s joint limits (the module docstring).

    ``apply(q, qd)`` corrects one tick's end state in place and returns whether it changed it;
    ``contacts`` counts the joints the last ``apply`` found on a stop (at or past a limit).
    """

    def __init__(self, model: Model):
        self.model = model
        self.q_min, self.q_max = np.array(model.q_min, dtype=np.float64), np.array(model.q_max, dtype=np.float64)
        self.bounds = np.concatenate([self.q_min, self.q_max])  # the compiled stops' (14,)
        self._params = model.c_params()
        self.contacts = 0

    def apply(self, q: np.ndarray, qd: np.ndarray) -> bool:
        """Put the joints back inside their limits and stop the outward motion on them, in place
        (``q``, ``qd``: C-contiguous float64 (7,), rad and rad/s). A NaN state is left as it is
        (the envs end the episode on it). Compiled (csrc/c7plant.c); :meth:`apply_ref` is the
        numpy version (equal to rounding: numpy's inverse there, a Cholesky solve here)."""
        changed, self.contacts = _c7.limit_stops(self._params, self.bounds, q, qd)
        return changed

    def apply_ref(self, q: np.ndarray, qd: np.ndarray) -> bool:
        """:meth:`apply` in numpy (the specification the compiled stops are tested against)."""
        high = q >= self.q_max
        hit = high | (q <= self.q_min)
        if not hit.any():
            self.contacts = 0
            return False
        on = np.flatnonzero(hit)
        self.contacts = n = len(on)
        past = bool(np.any((q[on] > self.q_max[on]) | (q[on] < self.q_min[on])))
        if past:
            np.clip(q, self.q_min, self.q_max, out=q)
        if n == 1:  # the usual case, in scalars: that joint's outward velocity to zero
            j = int(on[0])
            if (qd[j] if high[j] else -qd[j]) <= VELOCITY_TOL:
                return past
            minv = np.linalg.inv(dyn.mass_matrix(self.model, q))[:, j]  # M^-1 e_j
            qd -= minv * (qd[j] / minv[j])
            return True
        side = np.where(high[on], 1.0, -1.0)  # +1 on the upper stop, -1 on the lower one
        b = side * qd[on]  # outward velocities of the joints on a stop
        if b.max() <= VELOCITY_TOL:
            return past
        minv = np.linalg.inv(dyn.mass_matrix(self.model, q))[:, on]  # M^-1 columns of those joints
        mu = _lcp(side[:, None] * minv[on] * side[None, :], b)
        qd -= minv @ (side * mu)  # the stops' impulses lambda = -side * mu (inward)
        return True


def _lcp(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """mu >= 0 with w = a mu - b >= 0 and mu_j w_j = 0 (a: symmetric positive definite, the
    outward inverse inertia of the joints on a stop; b: their outward velocities; w: their
    velocities away from the stop afterwards). Murty's least-index principal pivoting, which ends for
    a P-matrix from any start; it starts from the joints moving outward, most often the answer."""
    n = len(b)
    active = b > VELOCITY_TOL
    mu = np.zeros(n)
    for _ in range(2**n + n):  # there are 2^n bases
        mu[:] = 0.0
        idx = np.flatnonzero(active)
        if idx.size:
            mu[idx] = np.linalg.solve(a[np.ix_(idx, idx)], b[idx])
        w = a @ mu - b
        bad = np.flatnonzero((active & (mu < 0.0)) | (~active & (w < -VELOCITY_TOL)))
        if not bad.size:
            return mu
        active[bad[0]] = ~active[bad[0]]
    # Not reached for a positive definite a; if round-off ever cycles, stop each joint alone.
    return np.maximum(b, 0.0) / np.diag(a)
