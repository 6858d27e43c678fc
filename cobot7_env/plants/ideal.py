"""``IdealPlant``: the model's own forward dynamics, integrated with RK4 (no second engine)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import Cobot7ValueError, PhysicsOverflowError
from ..model import dynamics as dyn
from ..model._core import _c7
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import PlantBase, check_damping
from .stops import LimitStops, check_limit_stops


class IdealPlant(PlantBase):
    """The model's dynamics eq. (20), RK4 at ``dt`` with the torque held (the
    :class:`~.base.Plant` protocol). Viscous damping (the model's, or :meth:`set_damping`'s) is
    integrated exactly (``c7_damp_exact``: M frozen over half a tick) half a tick before and half
    a tick after the undamped RK4 step (Strang splitting), so that it is stable for any damping;
    without damping the RK4 step alone. Each tick ends with the model's ``qd_limit`` (none by
    default) held, as on every plant (:func:`~.base.hold_speed_limit`).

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
        self._params = model.c_params().copy()  # set_damping writes its damping
        self.damping = np.array(model.joint_damping, dtype=np.float64)  # the joints' and the gears'
        self._bounds = np.concatenate([model.q_min, model.q_max]).astype(np.float64)
        self._qd_limit = np.array(model.qd_limit, dtype=np.float64)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)

    def reset(self, q0, qd0=None) -> None:
        self.q = check_q(q0, "q0").copy()
        self.qd = np.zeros(N_JOINTS) if qd0 is None else check_q(qd0, "qd0").copy()

    def set_damping(self, b) -> None:
        """The joints' viscous damping b (7,), N m s/rad (>= 0), from the next tick on."""
        self.damping = check_damping(b)
        self._params[_c7.P_DAMPING : _c7.P_DAMPING + N_JOINTS] = self.damping

    def step(self, tau) -> None:
        self.step_many(tau, 1)

    def step_many(self, tau, n: int) -> None:
        """``n`` ticks under ``tau`` in one compiled call (csrc/c7plant.c: the C core's RK4, then
        the stops): the same bits as ``n`` calls of the RK4 step and the stops' ``apply``."""
        tau = dyn._vec(tau, "tau")
        # a Python sum is the cheaper finiteness test (a false alarm, a finite sum overflowing, is
        # cleared by the exact one); a non-finite tau gets dyn.rk4_step's error, naming tau
        if not math.isfinite(sum(tau.tolist())) and not np.isfinite(tau).all():
            dyn.rk4_step(self.model, self.q, self.qd, tau, self.dt)
        stops = self._stops
        done, contacts = _c7.ideal_run(
            self._params, self._bounds, self._qd_limit, tau, self.q, self.qd, self.dt, int(n), stops is not None
        )
        if stops is not None and n > 0:
            stops.contacts = contacts
        if done < n:  # tick ``done`` overflowed: dyn.rk4_step raises its PhysicsOverflowError
            plain = self.model.replace(damping=self.damping, gear_viscous=np.zeros(N_JOINTS))
            dyn.rk4_step(plain, self.q, self.qd, tau, self.dt)
            raise PhysicsOverflowError(  # the split step overflowed where the plain one does not
                f"the ideal plant's tick from q = {self.q.tolist()}, qd = {self.qd.tolist()} under "
                f"tau = {tau.tolist()} overflowed float64 (damping {self.damping.tolist()})"
            )

    def step_mode(self, cfg: np.ndarray, st: np.ndarray, ref, tick: int, noise: np.ndarray | None) -> int:
        """An env step's ticks under a control mode in one C call (``_c7.mode_ideal_step``, the
        envs' :class:`~cobot7_env.envs.arm.Arm`): each tick the mode's torque (c7mode.h's ``cfg``,
        its state ``st``, the joint reference rows ``ref``, from reference tick ``tick``), plus that
        tick's row of ``noise``, saturated, then :meth:`step`'s tick on it. Returns the ticks done:
        fewer than the step's where a tick needs the Python path (its errors, an overflow); that
        tick and the state are left at its start."""
        done, contacts = _c7.mode_ideal_step(*self.mode_args(cfg, st, ref, tick, noise))
        self.mode_done(done, contacts)
        return done

    def mode_args(self, cfg: np.ndarray, st: np.ndarray, ref, tick: int, noise: np.ndarray | None) -> tuple:
        """:meth:`step_mode`'s call in two halves, for a caller that runs many arms' steps in one
        C call (``_c7.mode_ideal_step_many``, :mod:`cobot7_env.envs.vector`): the arguments of
        ``_c7.mode_ideal_step``, then :meth:`mode_done` with its result."""
        if cfg[_c7.MODE_DT] != self.dt:
            raise Cobot7ValueError(
                f"cfg: its tick {float(cfg[_c7.MODE_DT])!r} s is not this plant's dt = {self.dt!r} s"
            )
        stops = self._stops is not None
        return (cfg, st, ref, tick, 0, noise, self._params, self._bounds, self._qd_limit, stops, self.q, self.qd)

    def mode_done(self, done: int, contacts: int) -> None:
        if self._stops is not None and done > 0:
            self._stops.contacts = contacts

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q.copy(), self.qd.copy()

    def close(self) -> None:
        pass
