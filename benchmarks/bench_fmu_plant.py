"""What the FMU plant costs an env's construction and its resets (issue 24, item 4).

    python benchmarks/bench_fmu_plant.py [--resets N] [--repeats R] [--other-tree DIR]

In a fresh process with an empty user cache (``XDG_CACHE_HOME`` a new temporary folder), on
TrackLine-v0 with ``plant="fmu"``: the first ``gym.make`` + ``reset`` (the FMU is built), a
second one in the same process, and ``--resets`` resets with a randomised payload
(``randomize={"payload_mass": (0, 3)}``, new seeds), their median; then the first ``gym.make`` +
``reset`` of a second process on that cache. The same resets on the ideal plant and a torque-mode
step give the ratio the issue asks for (a reset at most 10 steps). Each figure is the median of
``--repeats`` runs; with ``--other-tree DIR`` (a checkout with its own built extension) the runs
alternate between DIR and this checkout, the "before" and "after" under the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import cobot7_env.envs  # registers the IDs
resets, first = int(sys.argv[1]), sys.argv[2] == "first"
ID, RANDOM = "cobot7/TrackLine-v0", {"payload_mass": (0.0, 3.0)}
out = {}
def made(plant, **kw):
    t0 = time.perf_counter()
    env = gym.make(ID, plant=plant, control="residual", **kw)
    env.reset(seed=0)
    return env, time.perf_counter() - t0
env, out["make_reset_s"] = made("fmu")
if first:
    env.close()
    env, out["second_make_reset_s"] = made("fmu")
    env.close()
    for plant in ("fmu", "ideal"):
        env, _ = made(plant, randomize=RANDOM)
        times = []
        for seed in range(1, resets + 1):
            t0 = time.perf_counter()
            env.reset(seed=seed)
            times.append(time.perf_counter() - t0)
        out[f"{plant}_payload_reset_ms"] = 1e3 * float(np.median(times))
        env.close()
    env = gym.make(ID, plant="ideal", control="torque")
    env.reset(seed=0)
    a, times = np.zeros(7, np.float32), []
    for _ in range(200):
        t0 = time.perf_counter()
        if any(env.step(a)[2:4]):
            env.reset()
        times.append(time.perf_counter() - t0)
    out["ideal_torque_step_ms"] = 1e3 * float(np.median(times))
env.close()
print(json.dumps(out))
"""


def _run(tree: Path, python: str, resets: int) -> dict:
    """One measurement: a first process on an empty cache, then a second process on it."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "XDG_CACHE_HOME": cache}
        out = {}
        for which in ("first", "second"):
            proc = subprocess.run([python, "-c", _CHILD, str(resets), which], cwd=tree, env=env,
                                  capture_output=True, text=True, check=True)
            got = json.loads(proc.stdout.strip().splitlines()[-1])
            if which == "second":
                got = {"second_process_make_reset_s": got["make_reset_s"]}
            out.update(got)
        return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resets", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--other-tree", type=Path, help="a checkout to measure alternately ('before')")
    args = ap.parse_args(argv)
    trees = {"this tree": (ROOT, sys.executable)}
    if args.other_tree:
        other = args.other_tree.resolve()
        venv = other / ".venv" / "bin" / "python"
        trees = {"other tree": (other, str(venv) if venv.exists() else sys.executable), **trees}
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    for _ in range(args.repeats):
        for name, (tree, python) in trees.items():
            runs[name].append(_run(tree, python, args.resets))
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), None) if Path("/proc/cpuinfo").exists() else None
    cpu = cpu or platform.processor() or platform.machine()
    print(f"{cpu}, {os.cpu_count()} cores; median of {args.repeats} runs\n")
    keys = list(runs["this tree"][0])
    print("| tree | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, rows in runs.items():
        cells = [f"{statistics.median(r[k] for r in rows if k in r):.4g}" if all(k in r for r in rows) else "-"
                 for k in keys]
        print(f"| {name} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
