"""The plant interface every engine implements, and the registry that names them.

A plant is the simulated arm a controller drives at a fixed tick ``dt``::

    plant.dt                      # the tick, s
    plant.reset(q0, qd0=None)     # at q0 (rad), at rest unless qd0 (rad/s), time 0
    plant.step(tau)               # one tick with the joint torque tau (7,), N m, held
    plant.step_many(tau, n)       # n ticks under one constant tau (an engine may do it faster)
    plant.state() -> (q, qd)      # fresh arrays (7,), rad and rad/s
    plant.close()                 # idempotent

``make_plant(name, model, dt=..., **opts)`` builds a registered one. Adding an engine is one module
with its class plus one line in ``_BUILTIN`` (or a call to :func:`register_plant`); tasks, envs and
the controller only ever see this protocol. A plant that can draw itself offers ``renderer`` (see
:class:`cobot7_env.plants.pybullet.PyBulletPlant`); the protocol does not require it.
"""
from __future__ import annotations

import importlib
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError


@runtime_checkable
class Plant(Protocol):
    """What a controller needs of a simulated arm (see the module docstring)."""

    dt: float

    def reset(self, q0, qd0=None) -> None: ...

    def step(self, tau) -> None: ...

    def step_many(self, tau, n: int) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    def close(self) -> None: ...


class PlantBase:
    """Defaults for a plant: ``step_many`` as ``n`` calls of ``step``, and a context manager."""

    def step_many(self, tau, n: int) -> None:
        for _ in range(n):
            self.step(tau)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: name -> "module:attribute" of a factory(model, *, dt, **opts); imported on first use, so that
#: naming a plant imports neither PyBullet nor FMPy.
_BUILTIN = {
    "pybullet": "cobot7_env.plants.pybullet:PyBulletPlant",
    "ideal": "cobot7_env.plants.ideal:IdealPlant",
    "fmu": "cobot7_env.plants.fmu:FmuPlant",
    "mujoco": "cobot7_env.plants.mujoco:MujocoPlant",
}
_REGISTRY: dict[str, str | Callable[..., Plant]] = dict(_BUILTIN)


def register_plant(name: str, factory: str | Callable[..., Plant]) -> None:
    """Register ``factory(model, *, dt, **opts) -> Plant`` (or its "module:attribute") as ``name``."""
    if not isinstance(name, str) or not name:
        raise Cobot7TypeError(f"register_plant: name must be a non-empty str, got {name!r}")
    if not (callable(factory) or (isinstance(factory, str) and ":" in factory)):
        raise Cobot7TypeError(f"register_plant: factory for {name!r} must be callable or "
                              f"'module:attribute', got {factory!r}")
    _REGISTRY[name] = factory


def plant_names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def plant_factory(name: str) -> Callable[..., Plant]:
    """The factory registered as ``name`` (imported now if it was a "module:attribute")."""
    try:
        factory = _REGISTRY[name]
    except (KeyError, TypeError):
        raise Cobot7ValueError(f"plant: unknown name {name!r}; expected one of {plant_names()}") from None
    if isinstance(factory, str):
        module, attr = factory.split(":")
        factory = _REGISTRY[name] = getattr(importlib.import_module(module), attr)
    return factory


def make_plant(name: str, model, dt: float = 1e-3, **opts) -> Plant:
    """A new plant of engine ``name`` for ``model`` at tick ``dt`` (s); ``opts`` go to its factory."""
    return plant_factory(name)(model, dt=dt, **opts)
