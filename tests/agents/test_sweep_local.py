"""The sweep's local backend (agents/sweep_local.py): its multiprocessing context. The pool's
cells, signals and kills run in tests/agents/test_sweep.py, through the sweep."""
from __future__ import annotations

from cobot7_agents import sweep_local


def test_local_pool_spawns_where_there_is_no_forkserver(monkeypatch):
    import multiprocessing as mp

    assert sweep_local._context().get_start_method() == "forkserver"  # Linux
    monkeypatch.setattr(mp, "get_all_start_methods", lambda: ["spawn"])  # Windows' only one
    assert sweep_local._context().get_start_method() == "spawn"
