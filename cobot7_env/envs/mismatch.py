"""A plant the controller does not know: payload, joint friction, torque and observation noise, a
torque delay, a joint-speed limit.

The expert and the inner controllers of the ``residual`` and ``task`` modes always use the nominal
model; only the simulated plant (and what the agent observes) changes.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, ModelError, short_repr
from ..model.params import N_JOINTS, Model
from ..plants.base import MAX_DAMPING
from ._checks import real_array

#: The keys ``randomize`` accepts, each with a (low, high) range sampled uniformly at every reset
#: (the torque delay uniformly among the whole numbers of its range). Drawn in this order, so a key
#: added at the end leaves every earlier draw of a seed as it was.
RANDOMIZABLE = (
    "payload_mass",
    "payload_offset",
    "joint_friction",
    "torque_noise_std",
    "obs_noise_std",
    "torque_delay_ticks",
    "joint_speed_limit",
)
#: The ``randomize`` key that is no range: the probability, in [0, 1], that an episode's plant is
#: the nominal one (every value above at its default: no payload, friction, torque or observation
#: noise, delay or speed limit), drawn after the ranges: an episode's ranges are drawn as without
#: the key, and the key's own draw then moves the generator's later draws (the next goals and
#: plants). It puts weight on the plant a uniform range only touches at a corner (docs/AGENTS.md,
#: issue 25).
NOMINAL_PROBABILITY = "nominal_probability"
#: The longest torque delay, physics ticks (10 ms at the default 1 kHz: beyond a motor driver's).
MAX_TORQUE_DELAY_TICKS = 10
#: Each value's accepted shapes and what it is (for the errors); all but the offset are >= 0.
_SHAPES = {
    "payload_mass": ((),),
    "payload_offset": ((), (3,)),
    "joint_friction": ((), (N_JOINTS,)),
    "torque_noise_std": ((),),
    "obs_noise_std": ((),),
    "torque_delay_ticks": ((),),
    "joint_speed_limit": ((), (N_JOINTS,)),
}
_WHAT = {
    "payload_mass": "one number >= 0, kg",
    "payload_offset": "3 numbers x, y, z in frame 7, m, or one for all three",
    "joint_friction": f"one number >= 0 or {N_JOINTS} (one per joint), N m s/rad",
    "torque_noise_std": "one number >= 0, a fraction of tau_max",
    "obs_noise_std": "one number >= 0, rad and rad/s",
    "torque_delay_ticks": f"a whole number of physics ticks, 0 .. {MAX_TORQUE_DELAY_TICKS}",
    "joint_speed_limit": f"one number > 0 or {N_JOINTS} (one per joint), rad/s; inf: none",
}


#: Upper bounds of the values the plant's model does not check (the payload is the model's:
#: :meth:`PlantMismatch.check_model`), with why: beyond them the products of a step (b qd, the
#: noise through the Jacobian into the features and the reward) leave float64's range or mean
#: nothing. The friction's is the model file's plausible damping (plants/base.py MAX_DAMPING).
_HIGH = {
    "joint_friction": (MAX_DAMPING, "the model's plausible damping"),
    "torque_noise_std": (10.0, "ten times tau_max; the torque is saturated at tau_max"),
    "obs_noise_std": (10.0, "beyond a joint's whole range; larger noise overflows the observed features"),
    "torque_delay_ticks": (MAX_TORQUE_DELAY_TICKS, "MAX_TORQUE_DELAY_TICKS"),
}


def check_value(name: str, key: str, value) -> np.ndarray:
    """``value`` of the RANDOMIZABLE ``key`` (given as ``name``) as an array; a clear error if bad."""
    if key == "joint_speed_limit":
        return _speed_limit(name, value)
    a = real_array(name, value, _SHAPES[key], _WHAT[key], nonnegative=key != "payload_offset")
    if key in _HIGH and (a > _HIGH[key][0]).any():
        high, why = _HIGH[key]
        raise Cobot7ValueError(f"{name}: expected {_WHAT[key]}, at most {high:g} ({why}), got {short_repr(value)}")
    if key == "torque_delay_ticks" and (isinstance(value, bool) or a != np.round(a)):
        raise Cobot7ValueError(f"{name}: expected {_WHAT[key]}, got {short_repr(value)}")
    return a


def _speed_limit(name: str, value) -> np.ndarray:
    """A joint-speed limit: > 0 per joint, +inf (no limit) allowed, as the model file's qd_limit."""
    raw = np.asarray(value) if not isinstance(value, (str, bytes)) else np.asarray(value, object)
    unlimited = (raw == np.inf) if raw.dtype.kind == "f" else np.zeros(raw.shape, bool)
    a = real_array(
        name,
        np.where(unlimited, 1.0, raw) if unlimited.any() else value,
        _SHAPES["joint_speed_limit"],
        _WHAT["joint_speed_limit"],
    )
    if (a <= 0).any():
        raise Cobot7ValueError(f"{name}: expected {_WHAT['joint_speed_limit']}, got {short_repr(value)}")
    a[unlimited] = np.inf
    return a


def check_randomize(randomize) -> None:
    """``randomize``: None or ``{key: (low, high)}``, keys in RANDOMIZABLE, finite low <= high,
    and optionally ``nominal_probability``: a number in [0, 1]."""
    if randomize is None:
        return
    if not isinstance(randomize, Mapping):
        raise Cobot7TypeError(
            f"randomize: expected None or a dict {{key: (low, high)}} with keys in "
            f"{RANDOMIZABLE} (and {NOMINAL_PROBABILITY!r}: p), got {randomize!r} ({type(randomize).__name__})"
        )
    for key, pair in randomize.items():
        if key == NOMINAL_PROBABILITY:
            if isinstance(pair, bool) or not isinstance(pair, numbers.Real) or not 0.0 <= float(pair) <= 1.0:
                raise Cobot7ValueError(
                    f"randomize[{key!r}]: expected a probability, a number in [0, 1], got {short_repr(pair)}"
                )
            continue
        if key not in RANDOMIZABLE:
            raise Cobot7ValueError(
                f"randomize: unknown key {key!r}; expected one of {(*RANDOMIZABLE, NOMINAL_PROBABILITY)}"
            )
        if isinstance(pair, (str, bytes, Mapping)) or not hasattr(pair, "__len__") or len(pair) != 2:
            raise Cobot7ValueError(f"randomize[{key!r}]: expected a pair (low, high), got {pair!r}")
        lo, hi = (check_value(f"randomize[{key!r}] {end}", key, x) for end, x in zip(("low", "high"), pair))
        if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo <= hi).all()):
            raise Cobot7ValueError(f"randomize[{key!r}]: need finite low <= high, got {pair!r}")


@dataclasses.dataclass(frozen=True)
class PlantMismatch:
    """Differences between the simulated plant and the nominal model.

    Attributes:
        payload_mass: point mass at the end effector, kg (>= 0).
        payload_offset: its position (x, y, z) in frame 7, m.
        joint_friction: viscous friction b (scalar or size 7), N m s/rad: tau_joint = tau - b qd.
        torque_noise_std: std of Gaussian noise added to the motor torque at every tick, as a
            fraction of tau_max.
        obs_noise_std: std of Gaussian noise added to the joint positions (rad) and velocities
            (rad/s) the agent observes; the end-effector features are computed from them.
        joint_speed_limit: a hard joint-speed limit of the plant, rad/s (one or one per joint; inf,
            the default: none), as the model file's ``qd_limit`` (the smaller of the two holds).
        torque_delay_ticks: the motor torque reaches the joints this many physics ticks after the
            controller computed it (a transport delay; the first torque of an episode fills it).
        randomize: ``{key: (low, high)}`` for keys in ``RANDOMIZABLE``; at every reset the value is
            drawn uniformly from the range (per element for vectors) and replaces the fixed one;
            ``"nominal_probability": p`` makes the episode's plant the nominal one with probability p.
    """

    payload_mass: float = 0.0
    payload_offset: tuple = (0.0, 0.0, 0.0)
    joint_friction: float | tuple = 0.0
    torque_noise_std: float = 0.0
    obs_noise_std: float = 0.0
    randomize: Mapping | None = None
    torque_delay_ticks: int = 0
    joint_speed_limit: float | tuple = math.inf

    def __post_init__(self):
        for key in RANDOMIZABLE:
            check_value(key, key, getattr(self, key))
        check_randomize(self.randomize)

    def check_model(self, model: Model) -> None:
        """Refuse a payload the plant's model (``model.replace``) would refuse at a reset: the fixed
        one and each end of a ``randomize`` range, each named (its ModelError's message after it).
        The model's payload rows are independent ranges, so each value is tried alone."""
        fixed = self.values()
        for key in ("payload_mass", "payload_offset"):
            candidates = [(key, fixed[key])]
            if self.randomize and key in self.randomize:
                candidates += [(f"randomize[{key!r}] {end}", x) for end, x in zip(("low", "high"), self.randomize[key])]
            for name, value in candidates:
                change = {"payload_mass": 0.0, "payload_offset": np.zeros(3), key: value}
                change["payload_offset"] = np.broadcast_to(np.asarray(change["payload_offset"], float), (3,))
                try:
                    model.replace(**change)
                except ModelError as exc:
                    raise ModelError(f"{name}: {exc}") from None

    def values(self) -> dict:
        """The fixed values as arrays (payload_offset (3,), joint_friction (7,))."""
        return {
            "payload_mass": float(self.payload_mass),
            "payload_offset": np.broadcast_to(np.asarray(self.payload_offset, float), (3,)).copy(),
            "joint_friction": np.broadcast_to(np.asarray(self.joint_friction, float), (N_JOINTS,)).copy(),
            "torque_noise_std": float(self.torque_noise_std),
            "obs_noise_std": float(self.obs_noise_std),
            "torque_delay_ticks": int(round(float(self.torque_delay_ticks))),
            "joint_speed_limit": np.broadcast_to(
                _speed_limit("joint_speed_limit", self.joint_speed_limit), (N_JOINTS,)
            ).copy(),
        }

    def sample(self, rng: np.random.Generator) -> dict:
        """The values for one episode: the fixed ones with the ``randomize`` ranges drawn from ``rng``."""
        values = self.values()
        for key in RANDOMIZABLE:  # fixed order: the same seed gives the same plant
            if self.randomize and key in self.randomize:
                lo, hi = (np.asarray(x, float) for x in self.randomize[key])
                if key == "torque_delay_ticks":  # a whole number of ticks, each equally likely
                    values[key] = int(rng.integers(int(round(float(lo))), int(round(float(hi))) + 1))
                    continue
                shape = np.shape(values[key])
                draw = rng.uniform(np.broadcast_to(lo, shape), np.broadcast_to(hi, shape))
                values[key] = float(draw) if shape == () else draw
        p = self.randomize.get(NOMINAL_PROBABILITY) if self.randomize else None
        if p is not None and rng.uniform() < float(p):  # drawn last, even when p is 0
            return PlantMismatch().values()
        return values
