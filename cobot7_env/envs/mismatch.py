"""A plant the controller does not know: payload, joint friction, torque and observation noise.

The expert and the inner controllers of the ``residual`` and ``task`` modes always use the nominal
model; only the simulated plant (and what the agent observes) changes.
"""
from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from ..errors import Cobot7ValueError
from ..model.params import N_JOINTS

#: The keys ``randomize`` accepts, each with a (low, high) range sampled uniformly at every reset.
RANDOMIZABLE = ("payload_mass", "payload_offset", "joint_friction", "torque_noise_std", "obs_noise_std")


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
        randomize: ``{key: (low, high)}`` for keys in ``RANDOMIZABLE``; at every reset the value is
            drawn uniformly from the range (per element for vectors) and replaces the fixed one.
    """

    payload_mass: float = 0.0
    payload_offset: tuple = (0.0, 0.0, 0.0)
    joint_friction: float | tuple = 0.0
    torque_noise_std: float = 0.0
    obs_noise_std: float = 0.0
    randomize: Mapping | None = None

    def __post_init__(self):
        for key in self.randomize or {}:
            if key not in RANDOMIZABLE:
                raise Cobot7ValueError(f"randomize: unknown key {key!r}; expected one of {RANDOMIZABLE}")
            lo, hi = (np.asarray(x, float) for x in self.randomize[key])
            if not (np.isfinite(lo).all() and np.isfinite(hi).all() and (lo <= hi).all()):
                raise Cobot7ValueError(f"randomize[{key!r}]: need finite low <= high, got {self.randomize[key]}")
        values = self.values()
        if values["payload_mass"] < 0 or (values["joint_friction"] < 0).any() or \
                values["torque_noise_std"] < 0 or values["obs_noise_std"] < 0:
            raise Cobot7ValueError(f"payload mass, friction and noise levels must be >= 0, got {values}")

    def values(self) -> dict:
        """The fixed values as arrays (payload_offset (3,), joint_friction (7,))."""
        return {"payload_mass": float(self.payload_mass),
                "payload_offset": np.broadcast_to(np.asarray(self.payload_offset, float), (3,)).copy(),
                "joint_friction": np.broadcast_to(np.asarray(self.joint_friction, float), (N_JOINTS,)).copy(),
                "torque_noise_std": float(self.torque_noise_std),
                "obs_noise_std": float(self.obs_noise_std)}

    def sample(self, rng: np.random.Generator) -> dict:
        """The values for one episode: the fixed ones with the ``randomize`` ranges drawn from ``rng``."""
        values = self.values()
        for key in RANDOMIZABLE:  # fixed order: the same seed gives the same plant
            if self.randomize and key in self.randomize:
                lo, hi = (np.asarray(x, float) for x in self.randomize[key])
                shape = np.shape(values[key])
                draw = rng.uniform(np.broadcast_to(lo, shape), np.broadcast_to(hi, shape))
                values[key] = float(draw) if shape == () else draw
        return values
