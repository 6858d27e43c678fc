"""The control modes of the environments, one class each: action space, action -> torque per tick,
per-episode state, and the expert's action (what :class:`~cobot7_env.envs.expert.Expert` returns).

- ``torque``: tau = action * tau_max, held over the env step (zero-order hold).
- ``residual``: tau = computed torque (eq. 25, nominal model) tracking the task's joint reference,
  evaluated at every physics tick on the measured state, + action * ``residual_fraction`` * tau_max.
- ``task``: action = end-effector pose rate eta_dot = [x', y', z' (m/s), psi', theta', phi' (rad/s,
  Z-Y-X angle rates, the paper's eta of eq. 10)] scaled by ``max_linear_speed`` and
  ``max_angular_speed``. At every tick the command (ramped linearly from the previous one over the
  step, so the joint reference stays smooth) moves a commanded pose eta_c; CLIK (eq. 19 with the
  null-space joint-midrange term, ``clik.clik_rate``) integrates the joint reference q_r with explicit
  Euler at the tick (K dt = 0.1), and computed torque tracks q_r. Commanded pitch is clipped to
  +-80 deg, away from the Z-Y-X singularity, and the commanded position to ``TASK_BOX`` (the tasks'
  regions with a 5 cm margin), where the command's velocity along a clipped axis becomes 0: a
  saturated command cannot wind the reference up into the joint limits.

The computed-torque controller (its gains) is one object per arm, shared by the modes and the expert.

Each mode's per-tick work also runs in C (csrc/c7mode.c, the same bits): a mode packs its constants
into ``cfg`` at construction (the controller's gains as they are then) and keeps its per-episode
state in ``state`` (the task mode's q_r, qd_r, eta_c and commands are views of it), which the C tick
(``_c7.mode_tick``) and the numpy methods here (the oracle, and the path of a tick C declines)
both read and write; :class:`~cobot7_env.envs.arm.Arm` picks the path.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from gymnasium import spaces

from ..model import kinematics as kin
from ..model._core import _c7
from ..model.params import N_JOINTS, Model
from ..motion import clik as ik
from ..motion.clik import pose_error
from ..motion.control import ComputedTorqueController, computed_torque
from ..tasks.base import Reference
from ..tasks.reach import GOAL_REGION
from ..tasks.track import RANDOM_REGION

#: Task mode: commanded pitch bound, rad (Z-Y-X is singular at +-90 deg).
PITCH_LIMIT_RAD = np.radians(80.0)
TASK_BOX_MARGIN_M = 0.05
#: Box (low, high), m, base frame, the task-mode commanded position stays in: the box around the
#: TrackRandom paths' and the Reach goals' regions, grown by TASK_BOX_MARGIN_M (rounded to 1 um, so
#: that the bounds are the decimal numbers, not 0.22 - 0.05 = 0.16999999999999998).
TASK_BOX = (
    np.round(np.minimum(RANDOM_REGION[0], GOAL_REGION[0]) - TASK_BOX_MARGIN_M, 6),
    np.round(np.maximum(RANDOM_REGION[1], GOAL_REGION[1]) + TASK_BOX_MARGIN_M, 6),
)
#: Task-mode expert: feedback gain on the commanded pose, 1/s (the env's CLIK adds its own K).
FEEDBACK_GAIN = 10.0


def _slot(offset: int, size: int, doc: str) -> property:
    """An attribute that is the view ``state[offset:offset + size]`` (assigning writes into it), so
    that it stays the C state's across copies and pickles of the mode."""

    def get(self) -> np.ndarray:
        return self.state[offset : offset + size]

    def put(self, value) -> None:
        self.state[offset : offset + size] = value

    return property(get, put, doc=doc)


def _tracking_torque(ctrl: ComputedTorqueController, q, qd, goal) -> np.ndarray:
    # eq. (25) with the shared controller's gains, unsaturated (the arm adds noise, then saturates);
    # set_goal()/run_controller() would copy the goal at every tick.
    q_d, qd_d, qdd_d = goal
    return computed_torque(ctrl.model, q, qd, q_d, qd_d, qdd_d, ctrl.kp, ctrl.kd)


class ControlMode:
    """One control mode of an arm. ``begin(a)``, then ``torque(tick, k, q, qd)`` for each tick k of
    the env step, then ``end()``; ``reset(q0, reference)`` at every episode."""

    name = ""
    action_size = N_JOINTS
    #: True if the torque is constant over the step (the arm may then use ``plant.step_many``).
    constant = False
    #: c7mode.h's C7_MODE_* number of the mode.
    kind = _c7.MODE_TORQUE
    action = _slot(_c7.MODE_ACTION, N_JOINTS, "the step's (clipped) action")

    def __init__(self, model: Model, controller: ComputedTorqueController, config):
        # config: an ArmConfig (envs.arm): the tick, ticks per step and this mode's scales.
        self.model, self.controller, self.dt, self.n_ticks = model, controller, config.dt, config.n_ticks
        self.action_space = spaces.Box(-1.0, 1.0, (self.action_size,), np.float32)
        self.reference: Reference | None = None
        self.state = np.zeros(_c7.MODE_NST)  # c7mode.h's st: this mode's state for C and numpy
        self._rows: tuple | bool | None = None  # the reference's joint rows for C (residual mode)
        self._cfg: np.ndarray | None = None  # c7mode.h's cfg (None: this mode runs in numpy only)

    def pack(self, scale, box=None, opts=None) -> np.ndarray:
        """c7mode.h's cfg of this mode: the tick, the controller's gains, tau_max, the action's
        ``scale``, the task mode's ``box`` and CLIK ``opts``, the nominal model's parameters."""
        cfg, ctrl = np.zeros(_c7.MODE_NCFG), self.controller
        cfg[_c7.MODE_KIND], cfg[_c7.MODE_DT], cfg[_c7.MODE_NTICKS] = self.kind, self.dt, self.n_ticks
        cfg[_c7.MODE_PITCH] = PITCH_LIMIT_RAD
        for at, value in (
            (_c7.MODE_KP, ctrl.kp),
            (_c7.MODE_KD, ctrl.kd),
            (_c7.MODE_TAU_MAX, self.model.tau_max),
            (_c7.MODE_SCALE, scale),
            (_c7.MODE_BOX, None if box is None else np.concatenate(box)),
            (_c7.MODE_PARAMS, self.model.c_params()),
            (_c7.MODE_OPTS, opts),
        ):
            if value is not None:
                cfg[at : at + len(value)] = value
        return cfg

    @property
    def cfg(self) -> np.ndarray | None:
        return self._cfg

    def compiled_reference(self) -> tuple | bool | None:
        """The joint reference as ``_c7.mode_tick`` takes it: None where the mode reads none, the
        rows (q, qd, qdd) in the residual mode, or False where C cannot read them (numpy then)."""
        return self._rows

    def reset(self, q0: np.ndarray, reference: Reference) -> None:
        self.reference, self._rows = reference, None

    def _pack(self) -> np.ndarray | None:
        """This mode's cfg (:meth:`pack` with its scales), or None where C does not apply."""
        raise NotImplementedError

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_rows": None}  # the reference's arrays: its own pickle carries them

    def __setstate__(self, state: dict) -> None:
        # A mode pickled before its state vector: its state was attributes of their own.
        old = {k: state.pop(k) for k in _STATE_NAMES if "state" not in state and k in state}
        self.__dict__.update({"state": np.zeros(_c7.MODE_NST), "_rows": None, **state})
        for name, value in old.items():
            setattr(self, name, value)
        if "_cfg" not in state:
            self._cfg = self._pack()

    def begin(self, a: np.ndarray) -> None:
        self.action = a

    def torque(self, tick: int, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def end(self) -> None:
        pass

    def expert_action(self, q: np.ndarray, qd: np.ndarray, tick: int, feedback_gain: float) -> np.ndarray:
        """The paper's controller's action at ``tick`` from the (observed) joint state."""
        raise NotImplementedError


class TorqueMode(ControlMode):
    name, constant = "torque", True

    def __init__(self, model, controller, config):
        super().__init__(model, controller, config)
        self._cfg = self._pack()

    def _pack(self):
        return self.pack(self.model.tau_max)

    def torque(self, tick, k, q, qd):
        return self.action * self.model.tau_max

    def expert_action(self, q, qd, tick, feedback_gain):
        # Computed torque on the CLIK joint reference at the step's start, held by the env.
        u = _tracking_torque(self.controller, q, qd, self.reference.joint(tick))
        return np.clip(u / self.model.tau_max, -1.0, 1.0).astype(np.float32)


class ResidualMode(ControlMode):
    name, kind = "residual", _c7.MODE_RESIDUAL

    def __init__(self, model, controller, config):
        super().__init__(model, controller, config)
        self.residual_scale = np.asarray(config.residual_fraction, float) * model.tau_max  # one or per joint
        self._cfg = self._pack()

    def _pack(self):
        return self.pack(self.residual_scale)

    def compiled_reference(self):
        if self._rows is None:  # on first use, as Reference.joint solves its CLIK
            ref = cast(Reference, self.reference)
            rows = (ref.q, ref.qd, ref.qdd)
            ok = all(
                type(x) is np.ndarray
                and x.dtype == np.float64
                and x.flags.c_contiguous
                and x.shape == (ref.n + 1, N_JOINTS)
                for x in rows
            )
            self._rows = rows if ok else False
        return self._rows

    def torque(self, tick, k, q, qd):
        u = _tracking_torque(self.controller, q, qd, self.reference.joint(tick))
        return u + self.action * self.residual_scale

    def expert_action(self, q, qd, tick, feedback_gain):
        return np.zeros(self.action_size, np.float32)  # the env's own computed torque is the expert


class TaskMode(ControlMode):
    name, action_size, kind = "task", 6, _c7.MODE_TASK
    action = _slot(_c7.MODE_ACTION, 6, "the step's (clipped) action")
    q_r = _slot(_c7.MODE_Q_R, N_JOINTS, "the CLIK joint reference, rad")
    qd_r = _slot(_c7.MODE_QD_R, N_JOINTS, "its rate, rad/s")
    eta_c = _slot(_c7.MODE_ETA_C, 6, "the commanded pose")
    v_prev = _slot(_c7.MODE_V_PREV, 6, "the previous step's command")
    v_new = _slot(_c7.MODE_V_NEW, 6, "this step's command")
    dv = _slot(_c7.MODE_DV, 6, "its ramp per tick")

    def __init__(self, model, controller, config):
        super().__init__(model, controller, config)
        self.twist_scale = np.array([config.max_linear_speed] * 3 + [config.max_angular_speed] * 3)
        self.clik_config = ik.ClikConfig()
        self._cfg = self._pack()

    def _pack(self):
        opts = ik._fast_opts(self.model, self.clik_config)  # the compiled CLIK's, as clik_rate packs them
        return self.pack(self.twist_scale, TASK_BOX, opts) if opts is not None else None

    def reset(self, q0, reference):
        super().reset(q0, reference)
        self.q_r, self.qd_r = np.array(q0, dtype=np.float64), np.zeros(N_JOINTS)
        self.eta_c = kin.pose_vector(kin.fk_fast(self.model, self.q_r))
        self.v_prev = np.zeros(6)

    def begin(self, a):
        super().begin(a)
        self.v_new = a * self.twist_scale
        self.dv = (self.v_new - self.v_prev) / self.n_ticks

    def torque(self, tick, k, q, qd):
        goal = self._advance(self.v_prev + (k + 0.5) * self.dv)
        return _tracking_torque(self.controller, q, qd, goal)

    def end(self):
        self.v_prev = self.v_new

    def _advance(self, v: np.ndarray):
        """Advance the commanded pose and the CLIK joint reference by one tick: (q_r, qd_r, qdd_r)."""
        dt, q_r = self.dt, self.q_r.copy()  # the state's view is written below
        # Bound the command first (TASK_BOX, pitch), so that v is the rate eta_c really moves at.
        nxt = self.eta_c + v * dt
        nxt[:3] = np.clip(nxt[:3], *TASK_BOX)
        nxt[4] = min(max(nxt[4], -PITCH_LIMIT_RAD), PITCH_LIMIT_RAD)
        v = (nxt - self.eta_c) / dt
        # eq. (19) at this tick's commanded pose, then advance both by one tick (explicit Euler):
        # q_r and eta_c stay synchronous, so the arm neither leads nor lags the command.
        try:
            qd_r, _ = ik.clik_rate(self.model, q_r, self.eta_c, v, self.clik_config)
        except kin.SingularOrientationError:  # fk(q_r) at pitch +-90 deg (eta_c is kept within 80)
            qd_r = np.zeros(N_JOINTS)  # hold the reference for this tick
        qdd_r = (qd_r - self.qd_r) / dt  # backward difference: bounded, the command is ramped
        self.q_r, self.qd_r = q_r + qd_r * dt, qd_r
        self.eta_c = nxt
        return q_r, qd_r, qdd_r

    def expert_action(self, q, qd, tick, feedback_gain):
        # Feedforward: the reference rate at the step's end (the env ramps the command to it over the
        # step, so the commanded pose integrates the reference by the trapezoidal rule); feedback:
        # the commanded-pose error now (feedback on the step's end pose would make it lead by a step).
        ref = self.reference
        k = tick + self.n_ticks
        v_ff = ref.eta_dot[ref.index(k)] if k < ref.n else np.zeros(6)
        v = v_ff + feedback_gain * pose_error(ref.eta[ref.index(tick)].copy(), self.eta_c)
        return np.clip(v / self.twist_scale, -1.0, 1.0).astype(np.float32)


#: The attributes that are views of a mode's state (what a mode pickled before it kept them).
_STATE_NAMES = ("action", "q_r", "qd_r", "eta_c", "v_prev", "v_new", "dv")
MODES = {"torque": TorqueMode, "residual": ResidualMode, "task": TaskMode}
CONTROL_MODES = tuple(MODES)
