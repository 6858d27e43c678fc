"""Import paths of modules that moved in the layered layout (0.2) keep working.

``import cobot7_env.ik`` (say) imports ``cobot7_env.motion.clik`` and binds it under the old name
too, with a DeprecationWarning that names the new path. The table is the one list of moves.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old module -> new module
MOVED = {
    "cobot7_env.kinematics": "cobot7_env.model.kinematics",
    "cobot7_env.dynamics": "cobot7_env.model.dynamics",
    "cobot7_env.robot": "cobot7_env.model.robot",
    "cobot7_env.trajectory": "cobot7_env.motion.trajectory",
    "cobot7_env.ik": "cobot7_env.motion.clik",
    "cobot7_env.control": "cobot7_env.motion.control",
    "cobot7_env.urdf": "cobot7_env.export.urdf",
    "cobot7_env.fmu_tools": "cobot7_env.export.fmu",
    "cobot7_env.sim": "cobot7_env.plants.pybullet",
    "cobot7_env.plant": "cobot7_env.plants.ideal",
    "cobot7_env.fmu_plant": "cobot7_env.plants.fmu",
    "cobot7_env.reproduce": "cobot7_env.experiments.reproduce",
    "cobot7_env.figures": "cobot7_env.experiments.figures",
    "cobot7_env.expert": "cobot7_env.envs.expert",
    "cobot7_env.envs.robot": "cobot7_env.envs.arm",
}


class _Alias(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        module = importlib.import_module(self.target)
        self._spec = module.__spec__
        return module

    def exec_module(self, module) -> None:
        # The target is already executed; the import machinery has just set its __spec__ to the
        # alias's: give it back its own (reload, pickling and multiprocessing read it).
        module.__spec__ = self._spec


class MovedModuleFinder(importlib.abc.MetaPathFinder):
    """Resolves the old names of :data:`MOVED` to their new modules."""

    def find_spec(self, fullname, path=None, target=None):
        new = MOVED.get(fullname)
        if new is None:
            return None
        warnings.warn(f"{fullname} moved to {new}; import it from there", DeprecationWarning,
                      stacklevel=3)
        return importlib.util.spec_from_loader(fullname, _Alias(new))


def install() -> None:
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())
