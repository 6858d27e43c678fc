"""Training throughput of the agents: env steps per second including the gradient updates.

    python benchmarks/bench_agents.py [--steps N] [--algos sac td3 ppo]

Trains each algorithm for ``--steps`` steps with its shipped config (agents/configs) in a temporary
run directory (checkpoints off) on one thread, and prints a Markdown table of steps/s and the
policy's inference time per action. These numbers size the real runs in docs/AGENTS.md: SAC's
updates, not the env, dominate on a CPU.
"""
from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

CASES = {"sac": ("cobot7/Reach-v0", "task"), "td3": ("cobot7/Reach-v0", "task"),
         "ppo": ("cobot7/TrackLine-v0", "residual")}
CASES_TRACK = {"sac_residual": ("sac", "cobot7/TrackLine-v0", "residual")}


def measure(algo: str, env_id: str, control: str, steps: int) -> tuple[float, float]:
    import gymnasium as gym

    from cobot7_agents import bench, runs
    from cobot7_agents.train import train

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        train(algo, env_id, control=control, steps=steps, seed=0, out=out, progress_bar=False,
              checkpoint_freq=10 ** 9, hyperparams={"learning_starts": 300} if algo != "ppo" else {},  # > one Reach episode (HER)
              log=lambda *_: None)
        rate = steps / (time.perf_counter() - t0)
        run = {"dir": out, "name": "run", "cfg": runs.read_run_config(out), "meta": runs.read_meta(out)}
        env = gym.make(env_id, control=control)
        predict = bench.load_agent(run, env)
        obs, _ = env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(200):
            predict(obs)
        latency = (time.perf_counter() - t0) / 200
        env.close()
    return rate, latency


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--algos", nargs="+", default=["sac", "td3", "ppo", "sac_residual"])
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}; "
          f"{args.steps} steps each\n")
    print("| algo | env | control | steps/s (training) | inference (ms/action) |\n|---|---|---|---|---|")
    for name in args.algos:
        algo, env_id, control = (name, *CASES[name]) if name in CASES else CASES_TRACK[name]
        rate, latency = measure(algo, env_id, control, args.steps)
        print(f"| {name} | {env_id} | {control} | {rate:.0f} | {latency * 1e3:.2f} |")


if __name__ == "__main__":
    main()
