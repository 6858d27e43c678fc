"""Layer 8, the ``cobot7`` command (:func:`main`)."""

from .app import main

__all__ = ["main"]
