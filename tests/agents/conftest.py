"""The agents' shared fixtures: one tiny run per algorithm, and the sweep modules' uninterrupted
sweep (each made once per session, on the one worker that runs their users: tests/conftest.py)."""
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


@pytest.fixture(scope="session")
def long_reference(tmp_path_factory):
    """The results of tests/agents/test_sweep.py's LONG grid on the local backend, never
    interrupted, by cell name: what every interrupted sweep of it (local or Ray) must end as."""
    pytest.importorskip("stable_baselines3")
    from cobot7_agents import cell as cellmod
    from cobot7_agents.manifest import CELLS

    from .test_sweep import LONG, _sweep

    root = tmp_path_factory.mktemp("long")
    (root / "grid.yaml").write_text(LONG)
    rc, _ = _sweep(root / "grid.yaml", root / "out")
    assert rc == 0
    return {d.name: cellmod.read_result(d) for d in sorted((root / "out" / CELLS).iterdir())}
