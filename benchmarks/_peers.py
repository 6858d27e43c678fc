"""Peers measured in the same run: PyBullet and (optional) Pinocchio on the generated URDF."""
from __future__ import annotations

import numpy as np


def pybullet_body():
    import pybullet
    from pybullet_utils import bullet_client

    from cobot7_env.model import Model
    from cobot7_env.export.urdf import REPO_URDF

    c = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    c.setGravity(*Model.default().gravity)
    body = c.loadURDF(str(REPO_URDF), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
    return c, body


def pinocchio_model():
    """(pin, model, data) or None when the optional `pin` package is not installed."""
    try:
        import pinocchio as pin
    except ImportError:
        return None
    from cobot7_env.export.urdf import REPO_URDF

    model = pin.buildModelFromUrdf(str(REPO_URDF))
    return pin, model, model.createData()


def time_calls(fn, args_pool, calls: int) -> np.ndarray:
    """Microseconds per call (array), one perf_counter_ns sample per call, after a warm-up."""
    import time

    n = len(args_pool)
    for k in range(min(calls, 200)):
        fn(*args_pool[k % n])
    out = np.empty(calls)
    clock = time.perf_counter_ns
    for k in range(calls):
        a = args_pool[k % n]
        t0 = clock()
        fn(*a)
        out[k] = clock() - t0
    return out / 1e3
