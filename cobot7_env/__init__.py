"""cobot7: the redundant 7-DOF cobot of the paper as a library, PyBullet and MuJoCo plants,
Gymnasium environments and FMUs.

Layers (each imports only the ones above it in this list; ``tests/test_layers.py`` checks the
imports and that this list, its numbers and the README's agree):

1. ``model``: the constant :class:`Model`, kinematics, dynamics, the :class:`Robot` facade.
2. ``motion``: trajectories, the paper's cases, CLIK, computed-torque control.
3. ``export``: the URDF, the MuJoCo model and the FMUs generated from the model.
4. ``plants``: PyBullet, MuJoCo, the model's own RK4, the FMU through FMPy.
5. ``tasks``: references, features and rewards of the tasks.
6. ``envs``: the Gymnasium environments and the expert.
7. ``experiments``: the paper reproduced, the FMU co-simulation.
8. ``cli``: the ``cobot7`` command.

``errors`` and ``atomic`` serve every layer.

This face keeps the layers: Python runs it before any submodule, so it imports only the lowest
layer (:class:`Model`, :class:`Robot`; an install without the C core fails here, saying so).
``import cobot7_env.model`` (or ``.motion``, ``.export``) thus imports neither Gymnasium, PyBullet
nor the environments; :class:`Expert` is looked up on first use (PEP 562).

Importing the package still registers the Gymnasium IDs (``cobot7/...``, listed in
:mod:`cobot7_env.envs`) wherever Gymnasium is used: at once if Gymnasium is already imported
(rl-zoo3's ``--gym-packages cobot7_env``, ``gym.make("cobot7_env:cobot7/Reach-v0")``), else the
moment ``gymnasium.envs.registration`` finishes loading, through a one-shot import hook. Either
way only the ID table is imported (the entry points are lazy strings), never an environment or a
simulator.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

from ._version import __version__
from .errors import Cobot7Error, ModelError
from .model.params import Model
from .model.robot import Robot

__all__ = ["Cobot7Error", "Expert", "Model", "ModelError", "Robot", "__version__"]

#: public name -> the module that defines it (imported on first access)
_LAZY = {"Expert": "cobot7_env.envs.expert"}
_REGISTRY = "gymnasium.envs.registration"


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # looked up once
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


def _register() -> None:
    importlib.import_module("cobot7_env.envs")  # its import registers the IDs


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Registers the IDs right after ``gymnasium.envs.registration`` has run, then leaves
    ``sys.meta_path``: the registry's own loader runs it, wrapped once."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != _REGISTRY:
            return None
        sys.meta_path.remove(self)  # one shot (and no recursion in find_spec below)
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        loader, exec_module = spec.loader, spec.loader.exec_module

        def exec_and_register(module) -> None:
            try:
                exec_module(module)
            finally:
                del loader.exec_module  # the loader's own method again
            _register()

        loader.exec_module = exec_and_register  # this loader instance only
        return spec


if _REGISTRY in sys.modules:
    _register()
elif not any(isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())
