"""Shared fixtures: the model, seeded random configurations, a PyBullet client per test, and the
system C compiler (the test skipped where there is none)."""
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


@pytest.fixture(scope="session")
def c_compiler() -> str:
    """The system C compiler (find_c_compiler: $CC, else cc, gcc or clang on PATH); a test or
    fixture that asks for it is skipped, with the reason, where there is none."""
    from cobot7_env.export.fmu_binaries import FmuBuildError, find_c_compiler

    try:
        return find_c_compiler()
    except FmuBuildError as exc:
        pytest.skip(f"no C compiler: {exc}")


# --- the parallel suite -----------------------------------------------------------------------
# `python3 dev.py test` runs pytest -n <cores> --dist loadgroup --no-loadscope-reorder: xdist hands
# each group below to one worker, whole, in the order of the items. Each test is grouped with its
# module (its module-scoped fixtures are then built once, as under --dist loadscope), the users of
# the agents' session fixture `trained` with each other (it trains three runs), the two sweep
# modules with each other (their session fixture `long_reference` sweeps once), and the groups that
# take longest go first (longest processing time first), so no worker is left alone with one at the
# end. The fast lane, `python3 dev.py test --fast`, is `-m "not slow"`.

TRAINED = "trained"  # the group of tests/agents/conftest.py's `trained` users
#: The two sweep modules, one group: they share tests/agents/conftest.py's `long_reference`.
SWEEPS = "sweeps"
SWEEP_MODULES = ("tests/agents/test_sweep.py", "tests/agents/test_sweep_ray.py")
#: The two cross-check modules, one group: on one worker, the numpy references (crosscheck_models.
#: reference, computed once per process) are computed once for both.
CROSSCHECK = "crosscheck"
CROSSCHECK_MODULES = ("tests/export/test_crosscheck.py", "tests/export/test_crosscheck_platforms.py")

#: Seconds each of the slowest groups took on one worker in a full `python3 dev.py test` on the
#: 2-core VM (2026-12-24, quiet, junit times of the complete run, nothing skipped but rliable's
#: cross-check); the other groups take under 10 s and follow in collection order. Only the order
#: matters: refresh it from `--junitxml` or `--durations=0` when a group moves far.
GROUP_SECONDS: dict[str, float] = {
    SWEEPS: 230,  # test_sweep_ray.py 117-121, test_sweep.py 103-113
    "tests/test_wheel.py": 100,  # 45 once its dependency layer is in the cache (the first run makes it)
    "tests/agents/test_resume.py": 95,
    CROSSCHECK: 60,  # both FMUs for every platform (cached), Wine, qemu; one numpy reference (0.25 s scenario)
    "tests/agents/test_pixels_train.py": 30,  # SAC's CNN on 200 pixel steps: 29 s quiet, 110 s loaded
    "tests/export/test_fmu_portability.py": 86,
    "tests/agents/test_policy_fmu_platforms.py": 90,  # the policy FMU for every platform, Wine, qemu (loaded)
    TRAINED: 60,  # the session fixture's three runs (33 s) and the tests that use them
    "tests/envs/test_core.py": 48,
    "tests/export/test_fmu_binaries.py": 41,
    "tests/test_fuzz.py": 40,  # three clang sanitizer builds (cached after the first run), the corpora
    "tests/experiments/test_reproduce.py": 39,
    "tests/agents/test_zoo.py": 35,
    "tests/test_tooling.py": 30,  # mypy without its cache (issue 22 item 7)
    "tests/export/test_fmu.py": 20,
    "tests/cli/test_commands.py": 19,
    "tests/test_dev.py": 16,
    "tests/envs/test_expert.py": 15,
    "tests/export/test_fmu_controller.py": 15,
    "tests/envs/test_custom_task.py": 15,
    "tests/agents/test_sweep_stats.py": 12,
    "tests/export/test_fmu_lifetime.py": 10,  # two AddressSanitizer builds
    "tests/test_docs_build.py": 10,  # a dummy-builder Sphinx build of docs/
    "tests/test_docs_examples.py": 10,  # the FMU page's examples build two FMUs
}


def _group(item: pytest.Item) -> str:
    if TRAINED in getattr(item, "fixturenames", ()):
        return TRAINED
    module = item.nodeid.split("::")[0]
    if module in CROSSCHECK_MODULES:
        return CROSSCHECK
    return SWEEPS if module in SWEEP_MODULES else module


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    stale = [g for g in GROUP_SECONDS if g not in (TRAINED, SWEEPS, CROSSCHECK) and not (config.rootpath / g).is_file()]
    if stale:
        raise pytest.UsageError(f"tests/conftest.py GROUP_SECONDS names no test module: {stale}")
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    items.sort(key=lambda item: -GROUP_SECONDS.get(_group(item), 0.0))  # stable: collection order after
