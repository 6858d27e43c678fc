"""The agents' shared fixture: one tiny run per algorithm (trained once per session)."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    """One tiny run per algorithm, in one runs/ directory (shared by the round-trip and bench tests)."""
    pytest.importorskip("stable_baselines3")
    from cobot7_agents import ALGOS

    from .common import train_tiny

    root = tmp_path_factory.mktemp("runs")
    return root, {algo: train_tiny(algo, root / f"{algo}_tiny") for algo in ALGOS}
