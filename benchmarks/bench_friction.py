"""What the mismatch's joint friction costs a step, per plant and mode (issue 24, item 1).

    python benchmarks/bench_friction.py [--steps N] [--repeats R] [--plants ...] [--other-tree DIR]

TrackLine-v0 at 100 Hz, uniform random actions (seed 0), the ``step`` calls timed alone (random
torques end episodes at other rates with and without friction, so resets are left out): env
steps per second without friction and with ``joint_friction=1.0``, the median of ``--repeats``
interleaved runs. With ``--other-tree DIR`` (a checkout with its own built extension, e.g. a
``git worktree`` of an older commit) each run alternates between DIR and this checkout in fresh
processes, so the two are measured under the same load: the "before" and "after" of a change.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODES = ("torque", "residual")
FRICTIONS = (0.0, 1.0)

#: A child's timing of ``steps`` env steps of ``env`` (made before it) under uniform random actions,
#: the ``step`` calls alone (random torques end episodes at different rates from one setting to the
#: next, so resets are left out): it prints the steps per second.
TIMED_STEPS = r"""
rng = np.random.default_rng(0)
actions = rng.uniform(-1, 1, (steps, env.action_space.shape[0])).astype(np.float32)
env.reset(seed=0)
spent = 0.0
for a in actions:
    t0 = time.perf_counter()
    _, _, terminated, truncated, _ = env.step(a)
    spent += time.perf_counter() - t0
    if terminated or truncated:
        env.reset()
print(json.dumps(steps / spent))
env.close()
"""

_CHILD = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import cobot7_env.envs  # registers the IDs
plant, mode, friction, steps = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
env = gym.make("cobot7/TrackLine-v0", plant=plant, control=mode, joint_friction=friction)
""" + TIMED_STEPS


def _rate(tree: Path, python: str, plant: str, mode: str, friction: float, steps: int) -> float:
    out = subprocess.run([python, "-c", _CHILD, plant, mode, str(friction), str(steps)], cwd=tree,
                         capture_output=True, text=True, check=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plants", nargs="+", default=["pybullet", "mujoco", "ideal", "fmu"])
    ap.add_argument("--other-tree", type=Path, help="a checkout to measure alternately ('before')")
    args = ap.parse_args(argv)
    trees = {"this": (ROOT, sys.executable)}
    if args.other_tree:
        other = args.other_tree.resolve()
        trees = {"before": (other, str(other / ".venv" / "bin" / "python")), "after": (ROOT, sys.executable)}
    rates: dict[tuple, list[float]] = {}
    for _ in range(args.repeats):
        for plant in args.plants:
            for mode in MODES:
                for friction in FRICTIONS:
                    for label, (tree, python) in trees.items():
                        rates.setdefault((plant, mode, friction, label), []).append(
                            _rate(tree, python, plant, mode, friction, args.steps))
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"{args.steps} steps x {args.repeats} interleaved runs, median steps/s ({time.strftime('%Y-%m-%d')})\n")
    cols = [f"{label}, b = {f:g}" for label in trees for f in FRICTIONS]
    print("| plant | mode | " + " | ".join(cols) + " |")
    print("|---|---|" + "---:|" * len(cols))
    for plant in args.plants:
        for mode in MODES:
            cells = [f"{statistics.median(rates[plant, mode, f, label]):,.0f}" for label in trees for f in FRICTIONS]
            print(f"| {plant} | {mode} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
