"""Layer 1, model and math: the constant :class:`Model` (``params``), kinematics eq. (1)-(10),
dynamics eq. (20)-(23) and the :class:`Robot` facade over them. Imports nothing above it and no
simulator."""

from .params import DATA_FILE, N_JOINTS, VARIANTS, Model, ModelError, tomllib

__all__ = ["DATA_FILE", "N_JOINTS", "VARIANTS", "Model", "ModelError", "tomllib"]
