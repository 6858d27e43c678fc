"""cobot7: the redundant 7-DOF cobot of the paper as a library, a PyBullet plant, Gymnasium
environments and an FMU.

Layers (each imports only the ones above it in this list; ``tests/test_layers.py`` checks):

1. ``model``: the constant :class:`Model`, kinematics, dynamics, the :class:`Robot` facade.
2. ``motion``: trajectories, the paper's cases, CLIK, computed-torque control.
3. ``export``: the URDF and the FMU generated from the model.
4. ``plants``: PyBullet, the model's own RK4, the FMU through FMPy.
5. ``tasks`` and ``envs``: the Gymnasium environments and the expert.
6. ``experiments``: the paper reproduced, the FMU co-simulation.
7. ``cli``: the ``cobot7`` command.

``errors`` and ``atomic`` serve every layer. Importing the package registers the Gymnasium
environments (``cobot7/...``).
"""
from . import _moved

_moved.install()

from . import envs  # noqa: E402  (registers the Gymnasium IDs)
from .envs.expert import Expert  # noqa: E402
from .errors import Cobot7Error, ModelError  # noqa: E402
from .model.params import Model  # noqa: E402
from .model.robot import Robot  # noqa: E402

from ._version import __version__  # noqa: E402
__all__ = ["Cobot7Error", "Expert", "Model", "ModelError", "Robot", "__version__"]
