"""The libFuzzer targets of fuzz/ (issue 23, item 10): each builds (fuzz/build.py, clang with
``-fsanitize=fuzzer,address,undefined``) and runs its committed corpus and fuzzes on for 3 s (at most 10 s, the issue says) with no
crash, hang or sanitizer report, so the suite keeps the campaigns' findings as regressions. The
three builds and runs go in parallel (about 7 s on the 2-core VM, the builds cached). Skipped, with the reason, where
clang's libFuzzer is missing; CI installs clang (.ci/run).
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FUZZ = ROOT / "fuzz"
#: Fuzzing after the corpus: the issue allows 10 s a target; 3 keeps the corpus run (the regressions)
#: and a little search, at a third of the CPU.
SECONDS = 3


def _build_module():
    spec = importlib.util.spec_from_file_location("fuzz_build", FUZZ / "build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


build = _build_module()


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, subprocess.CompletedProcess]:
    """Each target built and run for SECONDS from its corpus (new inputs go to a scratch folder)."""
    cc = build.clang()
    if cc is None:
        pytest.skip("clang with libFuzzer (-fsanitize=fuzzer) is not installed "
                    "(CI installs clang and libclang-rt-dev: .ci/run)")
    out = tmp_path_factory.mktemp("fuzz")

    def run(target: str, exe: Path) -> subprocess.CompletedProcess:
        scratch = out / f"{target}.new"
        scratch.mkdir()
        cmd = [str(exe), str(scratch), str(FUZZ / "corpus" / target), f"-max_total_time={SECONDS}",
               "-timeout=30", "-print_final_stats=1", f"-artifact_prefix={out}/{target}-"]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)

    # every build first: a thread that forks while another still writes an executable would make its
    # exec fail with ETXTBSY (the child holds the written file open until its own exec)
    with ThreadPoolExecutor(len(build.TARGETS)) as pool:
        exes = list(pool.map(lambda t: build.build(t, out, cc), build.TARGETS))
        return dict(zip(build.TARGETS, pool.map(run, build.TARGETS, exes)))


def test_every_target_has_a_corpus():
    for target in build.TARGETS:
        assert len(list((FUZZ / "corpus" / target).iterdir())) >= 50, target


@pytest.mark.parametrize("target", build.TARGETS)
@pytest.mark.slow  # three sanitizer builds with clang
def test_target_runs_its_corpus_clean(runs, target):
    proc = runs[target]
    assert proc.returncode == 0, proc.stderr[-6000:]
    assert not re.search(r"ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer)|runtime error:", proc.stderr)
    corpus = len(list((FUZZ / "corpus" / target).iterdir()))
    executed = int(re.search(r"stat::number_of_executed_units: (\d+)", proc.stderr).group(1))
    assert executed >= corpus  # every committed input ran at least once
    assert int(re.search(r"INITED cov: (\d+)", proc.stderr).group(1)) > 300  # the corpus reaches the code
