"""cobot7: the redundant 7-DOF cobot of the paper as a library, a PyBullet plant, Gymnasium
environments and an FMU.

Importing the package registers the Gymnasium environments (``cobot7/...``).
"""
from .model import Model, ModelError
from .robot import Robot
from . import envs  # registers the Gymnasium IDs
from .expert import Expert

__version__ = "0.1.0"
__all__ = ["Expert", "Model", "ModelError", "Robot", "__version__"]
