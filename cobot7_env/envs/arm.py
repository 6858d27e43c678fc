"""`ArmRobot`: the simulated arm of the environments: plant, control mode and action space.

Control modes (actions ``Box(-1, 1, (7,), float32)``, in task mode ``(6,)``; values outside [-1, 1]
are clipped):

- ``torque``: tau = action * tau_max, held over the env step (zero-order hold).
- ``residual``: tau = computed torque (eq. 25, nominal model) tracking the task's joint reference,
  evaluated at every physics tick on the measured state, + action * ``residual_fraction`` * tau_max.
- ``task``: action = end-effector pose rate eta_dot = [x', y', z' (m/s), psi', theta', phi' (rad/s,
  Z-Y-X angle rates, the paper's eta of eq. 10)] scaled by ``max_linear_speed`` and
  ``max_angular_speed``. At every tick the command (ramped linearly from the previous one over the
  step, so the joint reference stays smooth) moves a commanded pose eta_c; CLIK (eq. 19 with the
  null-space joint-midrange term, ``ik.clik_rate``) integrates the joint reference q_r with explicit
  Euler at the tick (K dt = 0.1), and computed torque tracks q_r. Commanded pitch is clipped to
  +-80 deg, away from the Z-Y-X singularity, and the commanded position to ``TASK_BOX`` (the tasks'
  workspace with a 5 cm margin), where the command's velocity along a clipped axis becomes 0: a
  saturated command cannot wind the reference up into the joint limits.

In every mode the motor torque is saturated at tau_max; plant friction and torque noise
(:class:`PlantMismatch`) act after the controller, which never sees them.
"""
from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ..model import kinematics as kin
from ..model.params import N_JOINTS, Model
from ..motion import clik as ik
from ..motion.control import KD_DEFAULT, KP_DEFAULT, computed_torque
from ..plants.pybullet import PyBulletSim
from .mismatch import PlantMismatch

CONTROL_MODES = ("torque", "residual", "task")


PITCH_LIMIT_RAD = np.radians(80.0)
#: Box (low, high), m, base frame, the task-mode commanded position stays in: the Reach goal region and
#: the TrackRandom paths' box (tasks/) with a 5 cm margin.
TASK_BOX = (np.array([0.17, -0.57, 0.13]), np.array([0.50, -0.15, 0.43]))


class ArmRobot:
    """The arm in its own PyBullet client, driven at ``physics_hz`` by the chosen control mode.

    Args:
        model: the nominal model (the controllers' and the expert's).
        control: "torque", "residual" or "task".
        action_rate_hz: env steps per second; ``physics_hz / action_rate_hz`` must be an integer.
        residual_fraction: residual action scale, fraction of tau_max.
        max_linear_speed, max_angular_speed: task-mode scales, m/s and rad/s.
        mismatch: the plant differences (payload, friction, noise) and their randomisation.
        physics_hz: physics rate, Hz (SPEC section 3: 1 kHz).
        gui: open the PyBullet GUI (needs a display).
    """

    def __init__(self, model: Model, control: str = "torque", action_rate_hz: float = 100.0,
                 residual_fraction: float = 0.1, max_linear_speed: float = 0.5,
                 max_angular_speed: float = 1.0, mismatch: PlantMismatch | None = None,
                 physics_hz: float = 1000.0, gui: bool = False):
        if control not in CONTROL_MODES:
            raise ValueError(f"control must be one of {CONTROL_MODES}, got {control!r}")
        ticks = physics_hz / action_rate_hz if action_rate_hz > 0 else np.nan
        if not (np.isfinite(ticks) and ticks >= 1 and abs(ticks - round(ticks)) < 1e-9):
            raise ValueError(f"action_rate_hz must divide physics_hz = {physics_hz:g} Hz into a whole "
                             f"number of ticks, got {action_rate_hz!r}")
        for name, x in (("residual_fraction", residual_fraction), ("max_linear_speed", max_linear_speed),
                        ("max_angular_speed", max_angular_speed)):
            if not (np.isfinite(x) and x > 0):
                raise ValueError(f"{name} must be finite and > 0, got {x!r}")
        self.model, self.control, self.gui = model, control, gui
        self.dt, self.n_ticks = 1.0 / physics_hz, int(round(ticks))
        self.residual_scale = residual_fraction * model.tau_max
        self.twist_scale = np.array([max_linear_speed] * 3 + [max_angular_speed] * 3)
        self.mismatch = mismatch or PlantMismatch()
        self.clik_config = ik.ClikConfig()
        self.action_size = 6 if control == "task" else N_JOINTS
        self.action_space = spaces.Box(-1.0, 1.0, (self.action_size,), np.float32)
        self.sim: PyBulletSim | None = None
        self._plant_key = None
        self.tick = 0

    # --- episode ---------------------------------------------------------------------------
    def reset(self, q0: np.ndarray, reference, rng: np.random.Generator) -> None:
        """Start at rest at ``q0`` with the task's joint ``reference``; draw this episode's plant."""
        v = self.mismatch.sample(rng)
        key = (v["payload_mass"], tuple(v["payload_offset"]))
        if self.sim is None or key != self._plant_key:  # the payload is in the URDF: reload
            self.close()
            plant = self.model.replace(payload_mass=v["payload_mass"], payload_offset=v["payload_offset"])
            self.sim, self._plant_key = PyBulletSim(plant, self.dt, gui=self.gui), key
            self._step, self._state = self.sim.fast_io()
        self.friction = v["joint_friction"] if v["joint_friction"].any() else None
        self.torque_noise = v["torque_noise_std"] * self.model.tau_max if v["torque_noise_std"] > 0 else None
        self.obs_noise = v["obs_noise_std"]
        self.plant_values = v
        self.rng, self.reference, self.tick = rng, reference, 0
        self.sim.reset(q0)
        self.q, self.qd = self._state()
        self.saturated, self.effort, self.last_torque = False, 0.0, np.zeros(N_JOINTS)
        if self.control == "task":
            self.q_r, self.qd_r = self.q.copy(), np.zeros(N_JOINTS)
            self.eta_c = kin.pose_vector(kin.fk_fast(self.model, self.q))
            self.v_prev = np.zeros(6)

    def check_action(self, action) -> np.ndarray:
        """The action as float64 clipped to [-1, 1]; ValueError names a bad shape or value."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be numeric, shape ({self.action_size},): {exc}") from None
        if a.shape != (self.action_size,):
            raise ValueError(f"action must have shape ({self.action_size},) in {self.control!r} mode, got {a.shape}")
        if not np.isfinite(a).all():
            bad = [int(i) for i in np.flatnonzero(~np.isfinite(a))]
            raise ValueError(f"action has non-finite entries (NaN or inf) at indices {bad}: {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def set_action(self, action) -> None:
        """Check the action and run ``n_ticks`` physics ticks under it."""
        a = self.check_action(action)
        tau_max, n = self.model.tau_max, self.n_ticks
        noise = self.rng.normal(0.0, 1.0, (n, N_JOINTS)) * self.torque_noise if self.torque_noise is not None else None
        sat, effort = False, 0.0
        if self.control == "torque" and noise is None and self.friction is None:
            tau = (a * tau_max).tolist()  # fast path: nothing changes within the step
            for _ in range(n):
                self._step(tau)
            sat, effort = bool(np.any(np.abs(np.asarray(action, float)) > 1.0)), float(np.mean(a * a))
            self.tick += n
        else:
            if self.control == "task":
                v_new, dv = a * self.twist_scale, (a * self.twist_scale - self.v_prev) / n
            q, qd = self.q, self.qd
            for k in range(n):
                if k:
                    q, qd = self._state()
                if self.control == "torque":
                    u = a * tau_max
                else:
                    if self.control == "residual":
                        q_d, qd_d, qdd_d = self.reference.joint(self.tick)
                    else:
                        q_d, qd_d, qdd_d = self._task_reference(self.v_prev + (k + 0.5) * dv)
                    u = computed_torque(self.model, q, qd, q_d, qd_d, qdd_d, KP_DEFAULT, KD_DEFAULT)
                    if self.control == "residual":
                        u = u + a * self.residual_scale
                if noise is not None:
                    u = u + noise[k]
                if np.any(np.abs(u) > tau_max):
                    sat, u = True, np.clip(u, -tau_max, tau_max)
                effort += float(np.mean((u / tau_max) ** 2))
                self._step(u if self.friction is None else u - self.friction * qd)
                self.tick += 1
            effort /= n
            if self.control == "task":
                self.v_prev = v_new
        self.saturated, self.effort = sat, effort
        self.q, self.qd = self._state()

    def _task_reference(self, v: np.ndarray):
        """Advance the commanded pose and the CLIK joint reference by one tick (task mode)."""
        dt, q_r = self.dt, self.q_r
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

    # --- measurements ----------------------------------------------------------------------
    def get_obs(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint positions (rad) and velocities (rad/s) the agent sees (with observation noise)."""
        if self.obs_noise > 0:
            noise = self.rng.normal(0.0, self.obs_noise, (2, N_JOINTS))
            return self.q + noise[0], self.qd + noise[1]
        return self.q, self.qd

    def render(self, width: int, height: int, **camera) -> np.ndarray:
        return self.sim.render(width, height, **camera)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None
