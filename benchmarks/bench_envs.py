"""Environment throughput: env steps per second, single env, uniform random actions, at 100 Hz.

    python benchmarks/bench_envs.py [--steps N] [--seed S]

For each control mode of ``cobot7/TrackLine-v0`` (and ``cobot7/Reach-v0``), and panda-gym's
``PandaReach-v3`` when panda-gym is installed (an optional dependency; its row is skipped
otherwise), runs ``--steps`` steps of ``gym.make(...)`` with resets at episode ends (included in the
time) and prints a Markdown table: steps/s and simulated seconds per wall-clock second.
Targets (issue 5): torque >= 3000 steps/s, residual and task >= 800 steps/s.
"""
from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym

import cobot7_env.envs  # noqa: F401  (registers the IDs)

TARGETS = {"torque": 3000, "residual": 800, "task": 800}


def measure(env_id: str, steps: int, seed: int, **kwargs) -> tuple[float, float]:
    """(env steps per wall second, simulated seconds per wall second)."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    sim = getattr(env.unwrapped, "sim", None)  # panda-gym: one step = sim.dt (20 ticks of 2 ms)
    dt = sim.dt if sim is not None and hasattr(sim, "dt") else 1.0 / env.unwrapped.metadata["render_fps"]
    t0 = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    wall = time.perf_counter() - t0
    env.close()
    return steps / wall, steps * dt / wall


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rows = []
    for env_id in ("cobot7/TrackLine-v0", "cobot7/Reach-v0"):
        for mode in ("torque", "residual", "task"):
            sps, rt = measure(env_id, args.steps, args.seed, control=mode)
            target = TARGETS[mode] if env_id.endswith("TrackLine-v0") else None
            rows.append((env_id, mode, sps, rt, target))
    try:
        import panda_gym  # noqa: F401
    except ImportError:
        rows.append(("PandaReach-v3", "(panda-gym not installed: skipped)", None, None, None))
    else:
        sps, rt = measure("PandaReach-v3", args.steps, args.seed)
        rows.append(("PandaReach-v3", "ee displacement (panda-gym)", sps, rt, None))
    print(f"Python {platform.python_version()}, {platform.processor() or platform.machine()}, "
          f"{args.steps} steps per row, random actions, resets included\n")
    print("| env | control | steps/s | simulated s / wall s | target steps/s |")
    print("|---|---|---|---|---|")
    for env_id, mode, sps, rt, target in rows:
        if sps is None:
            print(f"| {env_id} | {mode} | - | - | - |")
        else:
            ok = "" if target is None else (f"{target} ({'met' if sps >= target else 'MISSED'})")
            print(f"| {env_id} | {mode} | {sps:.0f} | {rt:.1f} | {ok} |")


if __name__ == "__main__":
    main()
