"""`Arm`: the simulated arm of the environments: a plant, a control mode and the plant mismatch.

Actions are ``Box(-1, 1, (7,), float32)``, in task mode ``(6,)``; values outside [-1, 1] are
clipped. What an action means is the mode's (:mod:`cobot7_env.envs.modes`). In every mode the motor
torque is saturated at tau_max; plant friction and torque noise (:class:`PlantMismatch`) act after
the controller, which never sees them. The friction is viscous damping added to the model's inside
the plant's physics (``plant.set_damping``: each engine integrates it stably, see its class); a
plant without ``set_damping`` gets it as the torque ``-b qd`` of each tick's start velocity, which
oscillates and diverges once ``b dt / I`` passes 2 (b = 1 N m s/rad on joint 7 at 1 kHz is 1.9).
The plant is any registered engine (:func:`cobot7_env.plants.base.make_plant`, PyBullet by
default), driven through the plant protocol.

The tick loop's work (the mode's torque, noise, saturation, effort) runs in C, one call a tick
(csrc/c7mode.c: the same bits as the numpy code of the modes, which runs a tick C declines and,
with ``Arm.compiled = False``, every tick); a plant with ``step_mode`` (the ideal plant) runs the
whole step, the plant's ticks included, in one C call.

Joint limits (``ArmConfig.joint_limits``): with "terminate" (the default) the plant is built with
its factory's own defaults (PyBullet and MuJoCo hold the limits with their stops, the ideal plant
and the FMU leave the joints free) and the env ends the episode on a joint beyond its limit. With
"enforce" the Arm asks every plant for its limit stops (the factory option ``limit_stops=True``:
PyBullet's URDF limits, MuJoCo's soft limit constraint, the rigid inelastic stops of
:mod:`cobot7_env.plants.stops` for the ideal plant and the FMU) and the env goes on at a limit.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections import deque
from collections.abc import Iterable
from typing import cast

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, PhysicsOverflowError, order_of, require_one_of
from ..model._core import _c7
from ..model.params import N_JOINTS, Model
from ..motion.control import ComputedTorqueController
from ..plants.base import Plant, make_plant, plant_factory, plant_names, runaway
from ..tasks.base import DEFAULT_JOINT_LIMITS, check_joint_limits
from ._checks import check_action, per_joint_fraction, short_repr
from .mismatch import PlantMismatch
from .modes import CONTROL_MODES, MODES

#: The engine of the environments unless ``plant=`` says otherwise.
DEFAULT_PLANT = "pybullet"
#: Most physics ticks in one env step (physics_hz / action_rate_hz): 10 s of simulated time per
#: action at 1 kHz, ~0.3 s of computing per step (a tick costs ~30 us).
MAX_TICKS_PER_STEP = 10_000
#: Fastest physics rate, Hz (a 10 us tick): the references hold one sample per tick.
MAX_PHYSICS_HZ = 100_000.0


def check_plant(plant) -> str:
    """``plant``: a registered plant name (:func:`cobot7_env.plants.base.plant_names`); checked
    without importing its engine."""
    if not isinstance(plant, str):
        raise Cobot7TypeError(
            f"plant: expected a plant name (str), one of {plant_names()}, got "
            f"{short_repr(plant)} ({type(plant).__name__})"
        )
    if plant not in plant_names():
        raise Cobot7ValueError(f"plant: unknown name {plant!r}; expected one of {plant_names()}")
    return plant


@dataclasses.dataclass(frozen=True)
class ArmConfig:
    """The control interface (the defaults of the environments' arguments of the same names).

    Attributes:
        control: "torque", "residual" or "task".
        action_rate_hz: env steps per second; ``physics_hz / action_rate_hz`` must be whole.
        residual_fraction: residual action scale, fraction of tau_max: one number > 0, or one per
            joint (>= 0, one at least > 0; 0 leaves that joint to the computed torque alone).
        max_linear_speed, max_angular_speed: task-mode scales, m/s and rad/s.
        physics_hz: physics rate, Hz (docs/model.md#gains: 1 kHz).
        joint_limits: "terminate" (a joint beyond its limit ends the episode) or "enforce" (the
            plant's limit stops hold the joints; the episode goes on) (see the module docstring).
        nominal_drives: whether the nominal model of the controllers and the expert knows the
            model's drive trains (docs/model.md#drives); False: ``model.without_drives()``, a
            realistic mismatch (the plant keeps them). No effect on a model without drives.
    """

    control: str = "torque"
    action_rate_hz: float = 100.0
    residual_fraction: float | tuple[float, ...] = 0.1
    max_linear_speed: float = 0.5
    max_angular_speed: float = 1.0
    physics_hz: float = 1000.0
    joint_limits: str = DEFAULT_JOINT_LIMITS
    nominal_drives: bool = True

    def __post_init__(self):
        check_joint_limits(self.joint_limits)
        if not isinstance(self.nominal_drives, (bool, np.bool_)):
            got = self.nominal_drives
            raise Cobot7TypeError(f"nominal_drives: expected True or False, got {got!r} ({type(got).__name__})")
        if isinstance(self.residual_fraction, (list, tuple, np.ndarray)):
            object.__setattr__(self, "residual_fraction", per_joint_fraction(self.residual_fraction))
        for name in ("action_rate_hz", "residual_fraction", "max_linear_speed", "max_angular_speed", "physics_hz"):
            if name == "residual_fraction" and isinstance(self.residual_fraction, tuple):
                continue
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise Cobot7TypeError(f"{name}: expected a number, got {x!r} ({type(x).__name__})")
        require_one_of("control", self.control, CONTROL_MODES, wording=" must be")
        if not 0 < self.physics_hz <= MAX_PHYSICS_HZ:
            raise Cobot7ValueError(
                f"physics_hz: expected a rate in (0, {MAX_PHYSICS_HZ:g}] Hz (one reference sample per tick), "
                f"got {self.physics_hz!r} ({order_of(self.physics_hz)} ticks per simulated second)"
            )
        ticks = self.physics_hz / self.action_rate_hz if self.action_rate_hz > 0 else np.nan
        if not (np.isfinite(ticks) and ticks >= 1 and abs(ticks - round(ticks)) < 1e-9):
            raise Cobot7ValueError(
                f"action_rate_hz must divide physics_hz = {self.physics_hz:g} Hz into a "
                f"whole number of ticks, got {self.action_rate_hz!r}"
            )
        if ticks > MAX_TICKS_PER_STEP:
            raise Cobot7ValueError(
                f"action_rate_hz = {self.action_rate_hz!r} Hz: {order_of(round(ticks))} physics ticks per step at "
                f"physics_hz = {self.physics_hz:g} Hz; expected at most {MAX_TICKS_PER_STEP} ticks per step "
                f"(action_rate_hz >= {self.physics_hz / MAX_TICKS_PER_STEP:g} Hz)"
            )
        for name in ("residual_fraction", "max_linear_speed", "max_angular_speed"):
            x = getattr(self, name)
            if isinstance(x, tuple):  # per joint, checked by per_joint_fraction
                continue
            if not (np.isfinite(x) and x > 0):
                raise Cobot7ValueError(f"{name} must be finite and > 0, got {x!r}")

    @property
    def dt(self) -> float:
        return 1.0 / self.physics_hz

    @property
    def n_ticks(self) -> int:
        return int(round(self.physics_hz / self.action_rate_hz))


class Arm:
    """The arm, driven at ``config.physics_hz`` by the chosen control mode.

    Args:
        model: the nominal model (the controllers' and the expert's; with
            ``config.nominal_drives=False`` its :meth:`~cobot7_env.model.params.Model.without_drives`,
            ``self.nominal``) and the plant's.
        config: the control mode and its scales (:class:`ArmConfig`).
        mismatch: the plant differences (payload, friction, noise) and their randomisation.
        plant: a registered plant name (:func:`cobot7_env.plants.base.plant_names`).
        plant_options: keyword arguments of that plant's factory (e.g. ``{"gui": True}``); with
            ``config.joint_limits="enforce"`` the Arm adds ``limit_stops=True``.
    """

    #: False: the modes' numpy code for every tick (the oracle of the C path; tests).
    compiled = True
    #: stage()'s step, begun: (a64, a, clipped, ticks done, noise[, the mode's kept accumulators])
    _plan: tuple | None = None

    def __init__(
        self,
        model: Model,
        config: ArmConfig | None = None,
        mismatch: PlantMismatch | None = None,
        plant: str = DEFAULT_PLANT,
        plant_options: dict | None = None,
    ):
        check_plant(plant)
        config = config or ArmConfig()
        plant_options = _plant_options(plant, plant_options, config.joint_limits)
        self.model, self.config = model, config
        self.mismatch = mismatch or PlantMismatch()
        self.mismatch.check_model(model)  # a payload the plant's model refuses: now, not at a reset
        self.plant_name, self.plant_options = plant, plant_options
        self.joint_limits = config.joint_limits
        self.control, self.dt, self.n_ticks = self.config.control, self.config.dt, self.config.n_ticks
        # the controllers' and the expert's model: the drives known or not (the plant has them)
        self.nominal = model if config.nominal_drives or not model.has_drives else model.without_drives()
        self.controller = ComputedTorqueController(self.nominal, saturate=False)  # the modes' and the expert's
        self.mode = MODES[self.control](self.nominal, self.controller, self.config)
        self.action_size, self.action_space = self.mode.action_size, self.mode.action_space
        self.plant: Plant | None = None  # made by reset()
        self._plant_key: tuple | None = None  # the payload in the plant
        self._payload_settable = hasattr(plant_factory(plant), "set_payload")
        self.rng: np.random.Generator | None = None
        self.reference = None
        self.plant_values: dict | None = None
        self.friction, self.torque_noise, self.obs_noise = None, None, 0.0
        self._explicit_friction: np.ndarray | None = None  # the friction a plant without set_damping gets
        self.torque_delay = 0  # ticks (the mismatch's torque_delay_ticks)
        self._delay_line: deque | None = None  # the torques on their way to the joints (None: no delay)
        self.q, self.qd = np.zeros(N_JOINTS), np.zeros(N_JOINTS)
        self.tick, self.saturated, self.effort = 0, False, 0.0

    @property
    def renderer(self):
        """The plant's renderer (markers, camera), or None if its engine cannot draw."""
        return getattr(self.plant, "renderer", None)

    # --- episode ---------------------------------------------------------------------------
    def reset(self, q0: np.ndarray, reference, rng: np.random.Generator) -> None:
        """Start at rest at ``q0`` with the task's joint ``reference``; draw this episode's plant."""
        v = self.mismatch.sample(rng)
        limit = np.minimum(self.model.qd_limit, v["joint_speed_limit"])  # the smaller limit holds
        key = (v["payload_mass"], tuple(v["payload_offset"]), tuple(limit))
        # A plant that takes its payload as a parameter (the FMU's) is built once per speed limit,
        # for the model; in any other the payload is in the plant's model: a new payload is a new plant.
        settable, built = self._payload_settable, self._plant_key
        if self.plant is None or built is None or (key != built and (not settable or key[2] != built[2])):
            layers = getattr(getattr(self.plant, "sim", None), "floor_layers", None)  # the pictures' floor
            self.close()
            payload = {} if settable else {"payload_mass": v["payload_mass"], "payload_offset": v["payload_offset"]}
            same_limit = np.array_equal(limit, self.model.qd_limit)
            model = (
                self.model.replace(**payload, **({} if same_limit else {"qd_limit": limit}))
                if payload or not same_limit
                else self.model
            )
            self.plant = make_plant(self.plant_name, model, dt=self.dt, **self.plant_options)
            if layers:  # the same cameras see the same floor: not drawn again for a new payload
                self.plant.sim.floor_layers.update(layers)  # type: ignore[attr-defined]  # a PyBullet plant's, as before
            self._plant_key = (model.payload_mass, tuple(model.payload_offset), tuple(model.qd_limit))
        if key != self._plant_key:
            self.plant.set_payload(v["payload_mass"], v["payload_offset"])  # type: ignore[attr-defined]  # settable: checked at __init__
            self._plant_key = key
        self.friction = v["joint_friction"] if v["joint_friction"].any() else None
        # A plant that takes its damping integrates the friction inside its physics, stably for any
        # b; another plant gets it as the torque -b qd of each tick's start, as before.
        if hasattr(self.plant, "set_damping"):
            self.plant.set_damping(self.model.joint_damping + v["joint_friction"])
            self._explicit_friction = None
        else:
            self._explicit_friction = self.friction
        self.torque_noise = v["torque_noise_std"] * self.model.tau_max if v["torque_noise_std"] > 0 else None
        self.obs_noise = v["obs_noise_std"]
        self.torque_delay = v["torque_delay_ticks"]
        self._delay_line = deque() if self.torque_delay else None  # filled by the episode's first torque
        self.plant_values = v
        self.rng, self.reference, self.tick = rng, reference, 0
        self.plant.reset(q0)
        self.q, self.qd = self.plant.state()
        self.saturated, self.effort = False, 0.0
        self.mode.reset(self.q, reference)

    def _checked(self, action) -> np.ndarray:
        """The action as float64 before the clip to [-1, 1] (:func:`._checks.check_action`)."""
        return check_action(action, self.action_size, self.control)

    def stage(self, action) -> tuple | None:
        """:meth:`set_action`'s first half (:mod:`cobot7_env.envs.vector`): check the action, begin
        the step; returns its ideal-plant call's arguments (``_c7.mode_ideal_step``'s), or None. The
        caller runs the call, gives :meth:`staged` its result, then steps the env with the same action."""
        self._plan = None
        plan = self._begin(action)
        mode, plant = self.mode, self.plant
        args = None
        # as _run_ticks's step_mode: a delay line or explicit friction needs the ticks in Python
        if (
            self.compiled
            and self._explicit_friction is None
            and self._delay_line is None
            and hasattr(plant, "mode_args")
        ):
            ref = mode.compiled_reference() if mode.cfg is not None else False
            if ref is not False:
                cfg, st = cast(np.ndarray, mode.cfg), mode.state
                kept = st[_c7.MODE_SAT], st[_c7.MODE_EFFORT]  # the constant path keeps its own
                _c7.mode_begin(cfg, st, plan[1])
                args = plant.mode_args(cfg, st, ref, self.tick, plan[4])  # type: ignore[union-attr]  # hasattr above
                plan = (*plan, kept)
        self._plan = plan
        return args

    def staged(self, done: int, contacts: int) -> None:
        """The result of :meth:`stage`'s call (the ticks done, the stops' contacts)."""
        cast(Plant, self.plant).mode_done(done, contacts)  # type: ignore[attr-defined]  # stage() checked it
        plan = cast(tuple, self._plan)  # stage()'s
        self._plan = (*plan[:3], done, *plan[4:])

    def unstage(self) -> None:  # a vector step that raised before this arm's env stepped
        self._plan = None

    def _begin(self, action) -> tuple:
        """(a64, a, clipped, None, noise): the checked action, clipped, and the step's torque noise
        (drawn here, where it was always drawn: before the step's physics)."""
        a64 = self._checked(action)
        values = a64.tolist()  # finite: their max and min are the array's
        clipped = max(values) > 1.0 or min(values) < -1.0
        a = np.clip(a64, -1.0, 1.0) if clipped else a64.copy()  # a copy is clip's result in range
        rng, std = cast(np.random.Generator, self.rng), self.torque_noise  # None only before reset()
        noise = rng.normal(0.0, 1.0, (self.n_ticks, N_JOINTS)) * std if std is not None else None
        return a64, a, clipped, None, noise

    def set_action(self, action) -> None:
        """Check the action and run ``n_ticks`` physics ticks under it."""
        plan, self._plan = self._plan, None
        if plan is None:
            plan = self._begin(action)
        elif self._checked(action).tolist() != plan[0].tolist():
            raise Cobot7ValueError("action: not the action of this step's stage(); expected the same values")
        _, a, clipped, done, noise = plan[:5]
        mode, n, plant = self.mode, self.n_ticks, cast(Plant, self.plant)  # None only before reset()
        overflowed = False
        try:
            if (
                mode.constant
                and self.torque_noise is None
                and self._explicit_friction is None
                and not self.torque_delay
            ):
                # Nothing changes within the step: one call, which the plant may run faster.
                mode.begin(a)
                tau = mode.torque(self.tick, 0, self.q, self.qd)
                if done is None:
                    plant.step_many(tau, n)
                else:  # staged: the ticks ran in stage()'s call; the mode's accumulators as they were
                    mode.state[_c7.MODE_SAT], mode.state[_c7.MODE_EFFORT] = plan[5]
                    if done < n:  # an overflow: step_many raises it as it would have
                        plant.step_many(tau, n - done)
                # Saturated here means the action was clipped (the torque itself is within tau_max);
                # the effort is np.mean(a * a), without its wrapper.
                sat, effort = clipped, float(np.add.reduce(a * a) / a.size)
                self.tick += n
            else:
                sat, effort = self._run_ticks(a, noise, done)
        except PhysicsOverflowError:  # an engine's RK4 overflowed (the ideal plant's): the torque is
            sat, effort, overflowed = clipped, 0.0, True  # within tau_max, so it is the state's runaway
        self.saturated, self.effort = sat, effort
        self.q, self.qd = plant.state()
        if overflowed or runaway(self.q, self.qd):  # every engine's diverged state alike: the env ends the episode
            self.q, self.qd = np.full(N_JOINTS, np.nan), np.full(N_JOINTS, np.nan)

    def _run_ticks(self, a: np.ndarray, noise: np.ndarray | None, done: int | None = None) -> tuple[bool, float]:
        """The step tick by tick: the mode's torque on the measured state, noise, saturation, friction.
        Compiled, each tick is one ``_c7.mode_tick`` (its saturation and effort summed in the mode's
        state), or the ideal plant's ``step_mode`` runs them all (``done``: the ticks :meth:`stage`'s
        call ran); a tick C declines runs here."""
        plant = cast(Plant, self.plant)  # None only before reset()
        mode, n, tau_max, step, state = self.mode, self.n_ticks, self.model.tau_max, plant.step, plant.state
        sat, effort = False, 0.0
        q, qd, friction, delay = self.q, self.qd, self._explicit_friction, self._delay_line
        cfg, st, k0 = mode.cfg, mode.state, 0
        ref = mode.compiled_reference() if self.compiled and cfg is not None else False
        compiled = ref is not False
        if done is not None:  # stage() began the step and ran its ideal-plant call
            k0 = done
            self.tick += k0
        elif compiled:
            _c7.mode_begin(cfg, st, a)
            step_mode = getattr(plant, "step_mode", None)
            if step_mode is not None and friction is None and delay is None:
                k0 = step_mode(cfg, st, ref, self.tick, noise)
                self.tick += k0
        else:
            mode.begin(a)
        for k in range(k0, n):
            if k:
                q, qd = state()
                # with friction, -b qd is applied: a runaway speed would reach the engine as torque
                if friction is not None and runaway(qd):
                    break
            u = np.empty(N_JOINTS)
            if not (compiled and _c7.mode_tick(cfg, st, ref, self.tick, k, q, qd, noise, u)):
                try:
                    u = mode.torque(self.tick, k, q, qd)
                except Cobot7ValueError:  # an engine's diverged (NaN) state reached the controller
                    if runaway(q, qd):
                        break
                    raise
                if noise is not None:
                    u = u + noise[k]
                clip = bool(np.any(np.abs(u) > tau_max))
                if clip:
                    u = np.clip(u, -tau_max, tau_max)
                e = float(np.mean((u / tau_max) ** 2))
                if not math.isfinite(e):  # a non-finite state (an engine's diverged one) made the torque so
                    break
                if compiled:  # C's accumulators, in tick order
                    st[_c7.MODE_SAT] = 1.0 if clip else st[_c7.MODE_SAT]
                    st[_c7.MODE_EFFORT] += e
                else:
                    sat, effort = sat or clip, effort + e
            if delay is not None:  # the torque reaches the joints torque_delay ticks late
                if not delay:
                    delay.extend([u] * self.torque_delay)
                delay.append(u)
                u = delay.popleft()
            step(u if friction is None else u - friction * qd)
            self.tick += 1
        mode.end()
        if compiled:
            sat, effort = bool(st[_c7.MODE_SAT]), float(st[_c7.MODE_EFFORT])
        return sat, effort / n

    # --- measurements ----------------------------------------------------------------------
    def get_obs(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint positions (rad) and velocities (rad/s) the agent sees (with observation noise)."""
        if self.obs_noise > 0:
            noise = cast(np.random.Generator, self.rng).normal(0.0, self.obs_noise, (2, N_JOINTS))
            return self.q + noise[0], self.qd + noise[1]
        return self.q, self.qd

    def render(self, width: int, height: int, **camera) -> np.ndarray:
        return self.renderer.render(width, height, **camera)

    def close(self) -> None:
        if self.plant is not None:
            self.plant.close()
            self.plant = None


def _plant_options(plant: str, options: dict | None, joint_limits: str) -> dict:
    """The plant factory's keyword arguments: ``options``, with ``limit_stops=True`` under "enforce"
    (a factory that cannot take it, or ``limit_stops=False`` in ``options``, is refused)."""
    options = dict(options or {})
    if joint_limits != "enforce":
        return options
    if not options.get("limit_stops", True):
        raise Cobot7ValueError(
            f"plant_options: limit_stops={options['limit_stops']!r} contradicts "
            f"joint_limits='enforce', which needs the plant's limit stops (limit_stops=True)"
        )
    params: Iterable[inspect.Parameter]
    try:
        params = inspect.signature(plant_factory(plant)).parameters.values()
    except (TypeError, ValueError):  # no signature to read: let the factory decide
        params = ()
    if params and not any(p.name == "limit_stops" or p.kind is p.VAR_KEYWORD for p in params):
        raise Cobot7ValueError(
            f"joint_limits='enforce' needs a plant with limit stops (a factory taking "
            f"limit_stops=True), but plant {plant!r} takes no limit_stops"
        )
    return {**options, "limit_stops": True}
