"""Layer 7, the ``cobot7`` command (:func:`main`)."""
from .main import main

__all__ = ["main"]
