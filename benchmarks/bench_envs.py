"""Environment throughput: env steps per second, single env, uniform random actions, at 100 Hz.

    python benchmarks/bench_envs.py [--steps N] [--seed S] [--joint-limits terminate|enforce]
                                    [--plants pybullet mujoco ideal] [--modes torque residual task]
                                    [--resets N] [--no-peer]
    python benchmarks/bench_envs.py --before OLD_PYTHON [--repeats R] [--steps N]

For each ID (``cobot7/TrackLine-v0``, ``cobot7/Reach-v0``), control mode and plant, and panda-gym's
``PandaReach-v3`` when panda-gym is installed (the ``bench`` extra; its row is skipped otherwise),
runs ``--steps`` steps of ``gym.make(...)`` with resets at episode ends (included in the time) and
prints a Markdown table: steps/s, simulated seconds per wall-clock second, the ratio to
PandaReach-v3, and the engine's share of the step (the plant's ticks and state reads, timed in a
second, instrumented run; the rest is the env's own overhead). Then the median ``reset()`` time of
every ID on each plant over ``--resets`` resets.

Targets (issue 16 item 5, ratios in one run): torque mode with joint_limits="enforce" on PyBullet,
TrackLine-v0 >= 5x and Reach-v0 >= 4x PandaReach-v3, the env's overhead <= 50 % of the step; the
same on MuJoCo >= 1.5x and on the ideal plant >= 2x the PyBullet plant; task and residual modes
>= 2x PandaReach-v3; TrackRandom-v0.reset() <= 5 ms median, the other IDs' <= 1 ms.

``--before OLD_PYTHON`` (issue 24 item 3, the modes in C): before against after, interleaved. Each of
``--repeats`` rounds times, each in a fresh process, PandaReach-v3, then every row of
:data:`COMPARE` under OLD_PYTHON (an interpreter whose ``cobot7_env`` is the code before, e.g. a
worktree of main with its own venv) and under this one (in turn first); the table has the medians, after / before,
the ratio to PandaReach-v3 and to the PyBullet row of the same ID and mode. Each run is timed by its
process's CPU time (``time.process_time``), not the wall clock: on a shared machine the wall time of
one run varies by +-30 %, the CPU time much less (the engines run in the process's one thread). Targets: Reach-v0 task
mode >= 2.5x and TrackLine-v0 residual >= 3x PandaReach-v3 on PyBullet, every mode on the ideal
plant >= 2x PyBullet, torque mode no slower than before.
"""
from __future__ import annotations

import argparse
import functools
import json
import platform
import statistics
import subprocess
import sys
import time

import gymnasium as gym

import cobot7_env.envs  # noqa: F401  (registers the IDs)
from cobot7_env.plants.base import BUILTIN, plant_factory

IDS = ("cobot7/TrackLine-v0", "cobot7/Reach-v0")
RESET_IDS = ("cobot7/TrackLine-v0", "cobot7/TrackCircle-v0", "cobot7/TrackRandom-v0", "cobot7/Reach-v0")
PEER = "PandaReach-v3"
#: (ID, mode) -> least ratio to PandaReach-v3 on PyBullet; plant -> least ratio to PyBullet (torque).
PEER_TARGETS = {("cobot7/TrackLine-v0", "torque"): 5.0, ("cobot7/Reach-v0", "torque"): 4.0}
MODE_PEER_TARGET = {"residual": 2.0, "task": 2.0}
PLANT_TARGETS = {"mujoco": 1.5, "ideal": 2.0}
OVERHEAD_TARGET = 0.5
RESET_TARGETS_MS = {"cobot7/TrackRandom-v0": 5.0}
RESET_TARGET_MS = 1.0
#: --before's rows (ID, mode, plant), and its targets: (ID, mode) -> least ratio to PandaReach-v3 on
#: PyBullet; the ideal plant's least ratio to PyBullet; torque mode's least after / before.
COMPARE = tuple((env_id, mode, plant) for env_id, mode in (("cobot7/Reach-v0", "task"), ("cobot7/TrackLine-v0", "task"),
                                                           ("cobot7/TrackLine-v0", "residual"),
                                                           ("cobot7/TrackLine-v0", "torque"))
                for plant in ("pybullet", "ideal"))
COMPARE_PEER_TARGETS = {("cobot7/Reach-v0", "task"): 2.5, ("cobot7/TrackLine-v0", "residual"): 3.0}
COMPARE_IDEAL_TARGET = 2.0
COMPARE_TORQUE_TARGET = 1.0


class _EngineTimer:
    """Times the plant's step, step_many and state (outermost calls only) by patching its class."""

    def __init__(self, cls):
        self.cls, self.seconds, self._depth, self._saved = cls, 0.0, 0, {}

    def __enter__(self):
        for name in ("step", "step_many", "state"):
            original = getattr(self.cls, name)
            self._saved[name] = self.cls.__dict__.get(name)
            setattr(self.cls, name, self._wrap(original))
        return self

    def _wrap(self, f):
        @functools.wraps(f)
        def timed(*args, **kwargs):
            if self._depth:
                return f(*args, **kwargs)
            self._depth += 1
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - t0
                self._depth -= 1
        return timed

    def __exit__(self, *exc):
        for name, original in self._saved.items():
            if original is None:
                delattr(self.cls, name)
            else:
                setattr(self.cls, name, original)


def _run(env_id: str, steps: int, seed: int, timer_cls=None, clock=time.perf_counter,
         **kwargs) -> tuple[float, float, float]:
    """(wall seconds, or ``clock``'s, engine seconds or nan, simulated seconds per step)."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    sim = getattr(env.unwrapped, "sim", None)  # panda-gym: one step = sim.dt (20 ticks of 2 ms)
    dt = sim.dt if sim is not None and hasattr(sim, "dt") else 1.0 / env.unwrapped.metadata["render_fps"]
    timer = _EngineTimer(timer_cls) if timer_cls is not None else None
    if timer is not None:
        timer.__enter__()
    try:
        t0 = clock()
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        wall = clock() - t0
    finally:
        if timer is not None:
            timer.__exit__()
    env.close()
    return wall, (timer.seconds if timer is not None else float("nan")), dt


def measure(env_id: str, steps: int, seed: int, plant: str | None = None, clock=time.perf_counter,
            **kwargs) -> dict:
    """Steps/s and simulated s per wall s; with ``plant``, also the engine's share of the step."""
    if plant is None:
        wall, _, dt = _run(env_id, steps, seed, clock=clock, **kwargs)
        return {"sps": steps / wall, "rt": steps * dt / wall, "engine": None}
    wall, _, dt = _run(env_id, steps, seed, plant=plant, **kwargs)
    _, engine, _ = _run(env_id, steps, seed, timer_cls=plant_factory(plant), plant=plant, **kwargs)
    engine = min(engine, wall)  # the instrumented run's engine time, against the plain run's wall
    return {"sps": steps / wall, "rt": steps * dt / wall, "engine": engine / wall,
            "overhead_us": (wall - engine) / steps * 1e6}


def reset_times(env_id: str, n: int, seed: int, **kwargs) -> float:
    """Median reset() time, ms, over ``n`` resets (after a first, seeded one)."""
    env = gym.make(env_id, **kwargs)
    env.reset(seed=seed)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        env.reset()
        times.append(time.perf_counter() - t0)
    env.close()
    return statistics.median(times) * 1e3


def _one(python: str, steps: int, seed: int, row: tuple | None, joint_limits: str) -> float:
    """Steps/s of one row (None: the peer) in a fresh process of ``python`` running this file."""
    cmd = [python, __file__, "--one", json.dumps(row), "--steps", str(steps), "--seed", str(seed),
           "--joint-limits", joint_limits]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd="/").stdout
    return float(out.split()[-1])


def compare(before: str, repeats: int, steps: int, seed: int, joint_limits: str) -> None:
    """The --before table (see the module docstring)."""
    peer, times = [], {(side, row): [] for side in ("before", "after") for row in COMPARE}
    sides = (("before", before), ("after", sys.executable))
    for r in range(repeats):
        peer.append(_one(sys.executable, steps, seed, None, joint_limits))
        for row in COMPARE:
            for side, python in sides if r % 2 == 0 else sides[::-1]:  # each side first every other round
                times[side, row].append(_one(python, steps, seed, row, joint_limits))
    med = {key: statistics.median(v) for key, v in times.items()}
    p = statistics.median(peer)
    print(f"Python {platform.python_version()}, {steps} steps per run (CPU time), {repeats} rounds interleaved (medians), "
          f"random actions, resets included, joint_limits={joint_limits!r}; {PEER}: {p:.0f} steps/s\n")
    print("| env | control | plant | before (steps/s) | after (steps/s) | after / before | x PandaReach | x PyBullet | targets |")
    print("|---|---|---|---:|---:|---:|---:|---:|---|")
    for env_id, mode, plant in COMPARE:
        b, a = med["before", (env_id, mode, plant)], med["after", (env_id, mode, plant)]
        pb = med["after", (env_id, mode, "pybullet")]
        notes = []
        goal = COMPARE_PEER_TARGETS.get((env_id, mode))
        if goal and plant == "pybullet":
            notes.append(f">= {goal:g}x peer ({'met' if a / p >= goal else 'MISSED'})")
        if plant == "ideal":
            notes.append(f">= {COMPARE_IDEAL_TARGET:g}x PyBullet ({'met' if a / pb >= COMPARE_IDEAL_TARGET else 'MISSED'})")
        if mode == "torque":
            notes.append(f"no slower ({'met' if a / b >= COMPARE_TORQUE_TARGET else 'MISSED'})")
        x_pb = "-" if plant == "pybullet" else f"{a / pb:.2f}"
        print(f"| {env_id} | {mode} | {plant} | {b:.0f} | {a:.0f} | {a / b:.2f} | {a / p:.2f} | {x_pb} | "
              f"{'; '.join(notes)} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--joint-limits", choices=("terminate", "enforce"), default="enforce")
    ap.add_argument("--plants", nargs="+", default=[p.name for p in BUILTIN if p.bench],
                    help="engines to run (pybullet first: the others' ratio is to it)")
    ap.add_argument("--modes", nargs="+", default=["torque", "residual", "task"])
    ap.add_argument("--resets", type=int, default=200, help="resets timed per ID and plant (0: none)")
    ap.add_argument("--no-peer", action="store_true", help="skip PandaReach-v3")
    ap.add_argument("--before", metavar="PYTHON", help="compare with the code that interpreter imports")
    ap.add_argument("--repeats", type=int, default=3, help="--before's rounds")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # --before's child: one row's steps/s (JSON; null: the peer)
    args = ap.parse_args(argv)
    if args.one is not None:
        row = json.loads(args.one)
        if row is None:
            import panda_gym  # noqa: F401
            print(measure(PEER, args.steps, args.seed, clock=time.process_time)["sps"])
        else:
            wall, _, _ = _run(row[0], args.steps, args.seed, clock=time.process_time, control=row[1],
                              plant=row[2], joint_limits=args.joint_limits)
            print(args.steps / wall)
        return
    if args.before:
        compare(args.before, args.repeats, args.steps, args.seed, args.joint_limits)
        return
    peer = None
    if not args.no_peer:
        try:
            import panda_gym  # noqa: F401
        except ImportError:
            pass
        else:
            peer = measure(PEER, args.steps, args.seed)["sps"]
    rows, by_key = [], {}
    for env_id in IDS:
        for mode in args.modes:
            for plant in args.plants:
                r = measure(env_id, args.steps, args.seed, plant=plant, control=mode,
                            joint_limits=args.joint_limits)
                by_key[env_id, mode, plant] = r["sps"]
                rows.append((env_id, mode, plant, r))
    print(f"Python {platform.python_version()}, {platform.processor() or platform.machine()}, "
          f"{args.steps} steps per row, random actions, resets included, joint_limits="
          f"{args.joint_limits!r}\n")
    print("| env | control | plant | steps/s | simulated s / wall s | engine share | env overhead (us/step) "
          "| x PandaReach | x PyBullet | targets |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---|")
    for env_id, mode, plant, r in rows:
        x_peer = r["sps"] / peer if peer else None
        base = by_key.get((env_id, mode, "pybullet"))
        x_pb = r["sps"] / base if base and plant != "pybullet" else None
        notes = []
        if plant == "pybullet" and x_peer is not None:
            goal = PEER_TARGETS.get((env_id, mode), MODE_PEER_TARGET.get(mode))
            if goal:
                notes.append(f">= {goal:g}x peer ({'met' if x_peer >= goal else 'MISSED'})")
        if mode == "torque" and plant in PLANT_TARGETS and x_pb is not None:
            goal = PLANT_TARGETS[plant]
            notes.append(f">= {goal:g}x PyBullet ({'met' if x_pb >= goal else 'MISSED'})")
        if mode == "torque" and plant == "pybullet":
            ok = 1.0 - r["engine"] <= OVERHEAD_TARGET
            notes.append(f"overhead <= 50 % ({'met' if ok else 'MISSED'})")
        print(f"| {env_id} | {mode} | {plant} | {r['sps']:.0f} | {r['rt']:.1f} | {100 * r['engine']:.0f} % | "
              f"{r['overhead_us']:.0f} | {'-' if x_peer is None else f'{x_peer:.2f}'} | "
              f"{'-' if x_pb is None else f'{x_pb:.2f}'} | {'; '.join(notes)} |")
    if peer:
        print(f"| {PEER} | ee displacement (panda-gym) | pybullet | {peer:.0f} | - | - | - | 1.00 | - | |")
    else:
        print(f"| {PEER} | (panda-gym not installed or --no-peer: skipped) | - | - | - | - | - | - | - | |")
    if args.resets > 0:
        print(f"\n| env | plant | reset() median (ms), {args.resets} resets | target (ms) |")
        print("|---|---|---:|---|")
        for env_id in RESET_IDS:
            for plant in args.plants:
                ms = reset_times(env_id, args.resets, args.seed, plant=plant, joint_limits=args.joint_limits)
                goal = RESET_TARGETS_MS.get(env_id, RESET_TARGET_MS)
                print(f"| {env_id} | {plant} | {ms:.3f} | <= {goal:g} ({'met' if ms <= goal else 'MISSED'}) |")


if __name__ == "__main__":
    main()
