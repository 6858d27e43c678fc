"""``MujocoPlant``: the arm in MuJoCo, generated from the same model (:mod:`cobot7_env.export.mujoco`),
torque-driven at every tick (the :class:`~cobot7_env.plants.base.Plant` protocol). Needs the
``mujoco`` extra (``pip install 'cobot7-env[mujoco]'``); a missing one is a MissingExtraError
naming that command.

Each instance compiles its own ``MjModel`` and owns its ``MjData`` (no global state; ~1 ms to
build). The joint torque goes to the actuators' ``ctrl`` (motors, gear 1, not clamped) and is held
over the tick; damping, gravity, the payload, the integrator and the limit stops are the generated
model's (see :mod:`cobot7_env.export.mujoco`). The model's hard joint-speed limit ``qd_limit``
(none by default; MuJoCo has no such limit of its own) is held after every tick, as every plant
holds it (:func:`~cobot7_env.plants.base.hold_speed_limit` on MuJoCo's qpos and qvel).

Divergence. MuJoCo resets its data to q = 0 (and prints a warning, which its default handler
also appends to ``./MUJOCO_LOG.TXT``) when a position, velocity or
acceleration grows past 1e10 (``mjMAXVAL``) or turns NaN, and carries on; a silent jump would look
like a valid state. The plant reads MuJoCo's warning counters after each step and reports a NaN
state from then on, so that the envs end the episode as a non-finite state, until the next
``reset``. A torque MuJoCo would ignore (NaN, inf, or |tau| >= 1e10 N m: it zeroes such a ``ctrl``)
is refused before the step, naming ``tau``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, PlantClosedError
from ..export import mujoco as mjx
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import PlantBase, check_damping, hold_speed_limit, speed_limit

_F64, _SHAPE = np.dtype(np.float64), (N_JOINTS,)
#: MuJoCo's mjMAXVAL: a larger ctrl, position, velocity or acceleration counts as diverged.
MAX_VALUE = 1e10


class MujocoPlant(PlantBase):
    """The generated MuJoCo model, one ``MjModel``/``MjData`` per instance.

    Args:
        model: the plant's model (payload and damping included). dt: the tick and MuJoCo's
            time step, s.
        integrator: "implicitfast" (default: MuJoCo's recommended, one dynamics evaluation per
            tick) or "RK4" (the model's own integration scheme, torque held over the tick).
        limit_stops: hold the joints at their limits with MuJoCo's soft limit constraint, as
            PyBullet holds the URDF's (default); False leaves them free, as the ideal plant
            and the FMU are by default. The soft stop lets a joint past its limit by about its
            speed times the stop's 2 ms time constant: ~1 mrad at 1 rad/s, up to ~0.3 rad at
            the ~400 rad/s that random full torques reach on the light wrist joints.
    """

    def __init__(
        self, model: Model, dt: float = 1e-3, integrator: str = mjx.DEFAULT_INTEGRATOR, limit_stops: bool = True
    ):
        # MjModel and MjData; None once closed. Set first: close() works on a half-built object.
        self._m: Any = None
        self._d: Any = None
        self._scene: Any = None  # the renderer, built on first use
        self.model, self.dt = model, mjx.check_dt(dt)
        self.integrator, self.limit_stops = integrator, limit_stops
        self._mj = mjx.import_mujoco()
        self._m = mjx.mujoco_model(model, self.dt, integrator, limit_stops)
        self._d = self._mj.MjData(self._m)
        self._step = self._mj.mj_step
        self._ctrl, self._qpos, self._qvel = self._d.ctrl, self._d.qpos, self._d.qvel
        # Live views of MuJoCo's warning counters: those of the checks that reset the data.
        warn = self._mj.mjtWarning
        self._warnings = self._d.warning.number
        self._bad = tuple(int(w) for w in (warn.mjWARN_BADQPOS, warn.mjWARN_BADQVEL, warn.mjWARN_BADQACC))
        self._steps, self._diverged = 0, False
        self.damping = np.array(model.joint_damping, dtype=np.float64)
        self._qd_limit = speed_limit(model)  # held after each mj_step: MuJoCo has no such limit

    def reset(self, q0, qd0=None) -> None:
        q0 = check_q(q0, "q0")
        qd0 = None if qd0 is None else check_q(qd0, "qd0")
        m, d = self._require()
        self._mj.mj_resetData(m, d)  # time 0, ctrl 0, no warm start: every episode starts alike
        d.qpos[:] = q0
        d.qvel[:] = 0.0 if qd0 is None else qd0
        self._steps, self._diverged = 0, False

    @staticmethod
    def _torque(tau) -> np.ndarray:
        """``tau`` as float64 (7,), finite and below :data:`MAX_VALUE`: the cheap test first (its
        norm, which NaN and inf fail too), :func:`check_q`'s exact one and its message otherwise."""
        if (
            type(tau) is np.ndarray
            and tau.dtype is _F64
            and tau.shape == _SHAPE
            and tau.dot(tau) < MAX_VALUE * MAX_VALUE
        ):
            return tau
        tau = check_q(tau, "tau")
        if np.abs(tau).max() >= MAX_VALUE:
            raise Cobot7ValueError(
                f"tau: expected |tau| < {MAX_VALUE:g} N m (MuJoCo ignores a larger control), got {tau.tolist()}"
            )
        return tau

    def _check_divergence(self) -> None:
        w, (i, j, k) = self._warnings, self._bad
        if w[i] or w[j] or w[k]:  # MuJoCo reset its data during the step (module docstring)
            self._diverged = True

    def step(self, tau) -> None:
        tau = self._torque(tau)
        d = self._d
        if d is None:
            self._require()
        if self._diverged:
            return
        self._ctrl[:] = tau
        limit = self._qd_limit
        if limit is None:
            self._step(self._m, d)
        else:
            self._limited_step(limit)
        self._steps += 1
        self._check_divergence()

    def step_many(self, tau, n: int) -> None:
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)):
            raise Cobot7TypeError(f"n: expected an int number of ticks, got {n!r} ({type(n).__name__})")
        if n < 0:
            raise Cobot7ValueError(f"n: expected a number of ticks >= 0, got {n}")
        tau = self._torque(tau)
        if self._d is None:
            self._require()
        if self._diverged or n == 0:
            return
        self._ctrl[:] = tau
        limit = self._qd_limit
        if limit is None:
            self._step(self._m, self._d, int(n))
        else:
            for _ in range(int(n)):
                self._limited_step(limit)
        self._steps += int(n)
        self._check_divergence()

    def _limited_step(self, limit: np.ndarray) -> None:
        """One mj_step, then the speed limit held (on MuJoCo's qpos and qvel: it has no such limit)."""
        start = self._qpos.copy()
        self._step(self._m, self._d)
        hold_speed_limit(limit, self.dt, start, self._qpos, self._qvel)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        if self._d is None:
            self._require()
        if self._diverged:
            return np.full(N_JOINTS, np.nan), np.full(N_JOINTS, np.nan)
        return self._qpos.copy(), self._qvel.copy()

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s (from the step count, as the FMU's)."""
        return self._steps * self.dt

    @property
    def mj_model(self):
        """The compiled ``mujoco.MjModel`` (read it; changing it changes the plant)."""
        return self._require()[0]

    @property
    def mj_data(self):
        """The ``mujoco.MjData`` the plant steps."""
        return self._require()[1]

    #: MuJoCo's renderer draws depth (:mod:`cobot7_env.plants.mujoco_render`).
    renders_depth = True

    @property
    def renderer(self):
        """MuJoCo's own renderer of this plant's arm (markers, cameras; headless through EGL or
        OSMesa: :mod:`cobot7_env.plants.mujoco_render`)."""
        if self._scene is None:
            from .mujoco_render import MujocoScene

            self._require()
            self._scene = MujocoScene(self)
        return self._scene

    def set_damping(self, b) -> None:
        """The joints' viscous damping b (7,), N m s/rad (>= 0), from the next tick on: MuJoCo's
        joint damping, which implicitfast integrates implicitly (stable for any b; RK4 does not)."""
        b = check_damping(b)
        m, _ = self._require()
        m.dof_damping[:] = b
        self.damping = b

    def close(self) -> None:
        scene, self._scene = getattr(self, "_scene", None), None
        if scene is not None:
            scene.close()
        self._m = self._d = self._ctrl = self._qpos = self._qvel = self._warnings = None

    def _require(self):
        if self._d is None:
            raise PlantClosedError("MujocoPlant: closed")
        return self._m, self._d

    # --- pickling (and copy.deepcopy): rebuilt from the constructor's arguments ---------------
    def __getstate__(self) -> dict:
        """The constructor's arguments and the engine's state (None once closed): a copy compiles
        its own model and continues bit for bit (time, ctrl and the solver's warm start too)."""
        state = {
            "model": self.model,
            "dt": self.dt,
            "integrator": self.integrator,
            "limit_stops": self.limit_stops,
            "damping": self.damping,
            "engine": None,
        }
        if self._d is not None:
            d = self._d
            state["engine"] = {
                "qpos": d.qpos.copy(),
                "qvel": d.qvel.copy(),
                "ctrl": d.ctrl.copy(),
                "qacc_warmstart": d.qacc_warmstart.copy(),
                "time": float(d.time),
                "steps": self._steps,
                "diverged": self._diverged,
            }
        return state

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["model"], state["dt"], state["integrator"], state["limit_stops"])  # type: ignore[misc]  # how the copy rebuilds its engine
        engine = state["engine"]
        if engine is None:
            self.close()
            self.damping = state["damping"]
            return
        self.set_damping(state["damping"])
        d = self._d
        d.qpos[:], d.qvel[:], d.ctrl[:] = engine["qpos"], engine["qvel"], engine["ctrl"]
        d.qacc_warmstart[:], d.time = engine["qacc_warmstart"], engine["time"]
        self._steps, self._diverged = engine["steps"], engine["diverged"]
