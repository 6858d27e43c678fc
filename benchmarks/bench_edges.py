"""Issue 23's measurements of the envs: memory and descriptors over create/close cycles, and the
cost of a step against another checkout (before/after a change).

    python benchmarks/bench_edges.py cycles [--cycles 1000] [--fmu-cycles 100] [--plants ...]
    python benchmarks/bench_edges.py steps --against OTHER_CHECKOUT/.venv/bin/python [--repeats 7]

``cycles``: per plant, ``gym.make`` + ``reset`` + one step + ``close`` of cobot7/TrackLine-v0,
``--cycles`` times (``--fmu-cycles`` on the FMU plant, which builds its FMU per env); prints a
Markdown row per plant of the process's RSS (MiB) and open file descriptors before the cycles,
after 10 and after all.

``steps``: the median time of ``env.step`` (us) per plant and control mode, in child processes
run alternately with this checkout's interpreter and ``--against``'s (its own checkout's
package), ``--repeats`` times each; prints the least and the median of the repeats' medians and the ratio
of the least (load on a shared machine only adds time).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

ENV_ID = "cobot7/TrackLine-v0"
PLANTS = ("pybullet", "mujoco", "ideal", "fmu")


def _rss_mib() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def cycles(plants, n: int, n_fmu: int) -> None:
    import gymnasium as gym
    import numpy as np

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    print("| plant | cycles | RSS MiB before / after 10 / after all | open fds before / after 10 / after all | s |")
    print("|---|---:|---|---|---:|")
    for plant in plants:
        count = n_fmu if plant == "fmu" else n
        rss, fds, start = [_rss_mib()], [_fds()], time.perf_counter()
        for i in range(count):
            env = gym.make(ENV_ID, plant=plant, control="residual")
            env.reset(seed=i)
            env.step(np.zeros(7, np.float32))
            env.close()
            if i + 1 == 10:
                rss.append(_rss_mib())
                fds.append(_fds())
        rss.append(_rss_mib())
        fds.append(_fds())
        took = time.perf_counter() - start
        row = " / ".join(f"{x:.1f}" for x in rss), " / ".join(map(str, fds))
        print(f"| {plant} | {count} | {row[0]} | {row[1]} | {took:.0f} |", flush=True)


def child(plants, steps: int) -> None:
    """One repeat: the median us per env.step of each plant and mode, as JSON on stdout."""
    import gymnasium as gym
    import numpy as np

    import cobot7_env.envs  # noqa: F401

    out = {}
    for plant in plants:
        for mode in ("torque", "residual"):
            env = gym.make(ENV_ID, plant=plant, control=mode, joint_limits="enforce")
            env.reset(seed=0)
            rng = np.random.default_rng(0)
            actions = rng.uniform(-0.05, 0.05, (steps + 20, 7)).astype(np.float32)
            times = []
            for k, a in enumerate(actions):
                t = time.perf_counter()
                _, _, terminated, _, _ = env.step(a)
                if k >= 20:
                    times.append(time.perf_counter() - t)
                if terminated:
                    env.reset(seed=k)
            env.close()
            out[f"{plant} {mode}"] = statistics.median(times) * 1e6
    print(json.dumps(out))


def steps(against: str, plants, repeats: int, n: int) -> None:
    here = os.path.abspath(__file__)
    runs: dict[str, dict[str, list[float]]] = {"new": {}, "old": {}}
    for _ in range(repeats):
        for label, python in (("old", against), ("new", sys.executable)):
            cmd = [python, here, "child", "--steps", str(n), "--plants", *plants]
            text = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd="/tmp").stdout
            for key, us in json.loads(text.strip().splitlines()[-1]).items():
                runs[label].setdefault(key, []).append(us)
    # The least of the repeats' medians: on a shared machine, load only ever adds time.
    print("| plant, mode | old us/step (least / median of repeats) | new us/step | new / old (least) |")
    print("|---|---:|---:|---:|")
    for key in runs["new"]:
        old, new = runs["old"][key], runs["new"][key]
        print(
            f"| {key} | {min(old):.1f} / {statistics.median(old):.1f} | {min(new):.1f} / {statistics.median(new):.1f} "
            f"| {min(new) / min(old):.3f} |"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("cycles", "steps", "child"))
    ap.add_argument("--plants", nargs="+", default=list(PLANTS))
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--fmu-cycles", type=int, default=100)
    ap.add_argument("--against", help="the interpreter of the checkout to compare with (steps)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    if args.what == "cycles":
        cycles(args.plants, args.cycles, args.fmu_cycles)
    elif args.what == "child":
        child(args.plants, args.steps)
    else:
        if not args.against:
            ap.error("steps needs --against PYTHON")
        steps(
            args.against,
            [p for p in args.plants if p != "fmu"] if "fmu" not in args.plants else args.plants,
            args.repeats,
            args.steps,
        )


if __name__ == "__main__":
    main()
