"""dev.py, the README's commands: `test` runs the whole suite on one pytest-xdist worker per core,
conftest's groups whole and the slowest first, `test --fast` the fast lane (-m "not slow"), and
pytest's own arguments come last (so they win); the fast lane keeps unit tests of every module."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from . import conftest

ROOT = Path(__file__).resolve().parents[1]


def _dev():
    spec = importlib.util.spec_from_file_location("dev", ROOT / "dev.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_test_runs_one_worker_per_core_with_the_groups_in_order():
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert _dev().pytest_args([]) == ["-q", "-n", str(cores), "--dist", "loadgroup", "--no-loadscope-reorder"]


def test_fast_is_not_slow_and_pytest_arguments_come_last():
    args = _dev().pytest_args(["-x", "--fast", "tests/model", "-n", "1"])
    assert "--fast" not in args
    assert args[-6:] == ["-m", "not slow", "-x", "tests/model", "-n", "1"]


class _Item:
    def __init__(self, nodeid: str, *fixturenames: str):
        self.nodeid, self.fixturenames, self.groups = nodeid, fixturenames, []

    def add_marker(self, mark) -> None:
        assert mark.name == "xdist_group"
        self.groups.append(mark.args[0])


class _Config:
    rootpath = ROOT


def test_groups_go_slowest_first_whole_and_the_rest_keep_their_order(monkeypatch):
    monkeypatch.setattr(conftest, "GROUP_SECONDS", {"tests/agents/test_resume.py": 300.0,
                                                    conftest.TRAINED: 90.0, conftest.SWEEPS: 60.0})
    items = [_Item("tests/model/test_core.py::test_a"), _Item("tests/agents/test_bench.py::test_b", "trained"),
             _Item("tests/agents/test_sweep.py::test_c"), _Item("tests/model/test_core.py::test_d"),
             _Item("tests/agents/test_train.py::test_e", "tmp_path", "trained"),
             _Item("tests/agents/test_resume.py::test_f"), _Item("tests/agents/test_sweep_ray.py::test_g")]
    conftest.pytest_collection_modifyitems(_Config(), items)
    assert [(i.nodeid.rsplit("_", 1)[1], i.groups) for i in items] == [
        ("f", ["tests/agents/test_resume.py"]), ("b", ["trained"]), ("e", ["trained"]),
        ("c", ["sweeps"]), ("g", ["sweeps"]),  # the two sweep modules: one group
        ("a", ["tests/model/test_core.py"]), ("d", ["tests/model/test_core.py"])]


def test_a_group_of_no_module_is_a_usage_error(monkeypatch):
    monkeypatch.setattr(conftest, "GROUP_SECONDS", {conftest.TRAINED: 2.0, "tests/agents/test_gone.py": 1.0})
    with pytest.raises(pytest.UsageError, match=r"GROUP_SECONDS names no test module: \['tests/agents/test_gone.py'\]"):
        conftest.pytest_collection_modifyitems(_Config(), [])


#: A plugin for the one collection: every item's node id and whether it is marked slow (what
#: `-m "not slow"` deselects), so the suite is collected once, not once per marker expression.
DUMP_PLUGIN = """
import json, os

def pytest_collection_finish(session):
    rows = [(i.nodeid, i.get_closest_marker("slow") is not None) for i in session.items]
    with open(os.environ["COBOT7_COLLECTED"], "w") as f:
        json.dump(rows, f)
"""


def _rows(items) -> list[tuple[str, bool]]:
    return [(i.nodeid, i.get_closest_marker("slow") is not None) for i in items]


def _collect(tmp_path: Path, session: pytest.Session) -> list[tuple[str, bool]]:
    """The whole suite's items in conftest's order: this session's own when it collected every
    test module and deselected nothing (`python3 dev.py test`: each xdist worker collects all),
    else a collection in a subprocess."""
    files = {p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").rglob("test_*.py")}
    opt = session.config.option
    if not (opt.keyword or opt.markexpr or session.config.getoption("deselect", None)) and \
            {i.nodeid.split("::")[0] for i in session.items} == files:
        return _rows(session.items)
    (tmp_path / "cobot7_collected.py").write_text(DUMP_PLUGIN)
    out = tmp_path / "collected.json"
    env = {**os.environ, "COBOT7_COLLECTED": str(out),
           "PYTHONPATH": os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                           "-p", "cobot7_collected"], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return [tuple(row) for row in json.loads(out.read_text())]


#: The modules all of whose tests are slow: the wheel's, and those that train in every test.
ALL_SLOW = {"tests/test_wheel.py", "tests/agents/test_resume.py", "tests/agents/test_sweep_bench.py",
            "tests/agents/test_cell.py", "tests/agents/test_train.py",  # train.py's option checks: test_rundir
            "tests/agents/test_pixels_train.py",  # SAC on pixels: the pixel envs' unit tests are test_pixels.py
            "tests/export/test_crosscheck_platforms.py",  # every platform's FMUs: the checks in test_crosscheck.py
            "tests/agents/test_policy_fmu_platforms.py",  # the policy FMU's: test_policy_fmu_loop.py's fast checks
            "tests/export/test_fmu_lifetime.py"}  # AddressSanitizer builds: test_fmu_hardening.py's misuse cases (a double free among them) stay fast


@pytest.mark.slow  # collects the whole suite
def test_the_real_suite_starts_with_the_slowest_group_and_the_fast_lane_keeps_every_module(tmp_path, request):
    collected = _collect(tmp_path, request.session)
    every, fast = [n for n, _ in collected], [n for n, slow in collected if not slow]
    slowest = max(conftest.GROUP_SECONDS, key=conftest.GROUP_SECONDS.get)
    modules = conftest.SWEEP_MODULES if slowest == conftest.SWEEPS else (slowest,)
    assert every[0].split("::")[0] in modules
    modules = {n.split("::")[0] for n in every}
    assert 0 < len(fast) < len(every) and set(fast) < set(every)
    assert modules - {n.split("::")[0] for n in fast} == ALL_SLOW
