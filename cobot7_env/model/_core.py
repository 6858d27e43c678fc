"""The compiled core ``cobot7_env._c7`` (``csrc/``), built when the package is installed.

There is no pure-Python fallback: the fast paths (dynamics, FK and Jacobian for one configuration,
the CLIK step) are only compiled, and the numpy references (``*_ref``, ``kinematics.fk`` and
friends) are separate, independent implementations that the tests compare them with.
"""

from __future__ import annotations

try:
    from .. import _c7
except ImportError as exc:  # pragma: no cover - an install without its compiled part
    raise ImportError(
        "cobot7_env._c7, the compiled dynamics core, is not built; cobot7 has no pure-Python "
        "fallback. Reinstall with a C compiler present: `pip install -e .` in a checkout, or "
        f"`pip install cobot7-env` ({exc})"
    ) from exc

__all__ = ["_c7"]
