"""Shared fixtures: the model, seeded random configurations, and a PyBullet client per test."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import Model


@pytest.fixture(scope="session")
def model() -> Model:
    return Model.default()


def random_q(model: Model, n: int, seed: int, margin: float = 0.0) -> np.ndarray:
    """n in-limit configurations (n, 7), uniform, ``margin`` rad inside each limit."""
    rng = np.random.default_rng(seed)
    return rng.uniform(model.q_min + margin, model.q_max - margin, size=(n, 7))


@pytest.fixture
def bullet():
    """A private PyBullet DIRECT client (never the global one), disconnected afterwards."""
    import pybullet
    from pybullet_utils import bullet_client

    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    yield client
    client.disconnect()
