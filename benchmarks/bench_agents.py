"""Training throughput of the agents: env steps per second including the gradient updates.

    python benchmarks/bench_agents.py [--steps N] [--algos sac td3 ppo]
        [--ppo-plants pybullet mujoco ideal] [--ppo-steps N] [--repeats K]

Trains each algorithm for ``--steps`` steps with its shipped config (agents/configs) in a temporary
run directory (checkpoints off) on one thread, and prints a Markdown table of steps/s and the
policy's inference time per action. These numbers size the real runs in docs/AGENTS.md: SAC's
updates, not the env, dominate on a CPU.

A second table (issue 16): PPO with 8 envs (one process, SB3's DummyVecEnv, the shipped
``ppo_track.yaml`` otherwise) on TrackLine-v0 in residual mode, the same run (seed 0,
``--ppo-steps`` steps) on each plant of ``--ppo-plants``, median of ``--repeats`` (interleaved):
steps/s of the learning loop (SB3's ``learn``, setup and saving excluded), the share of it spent
collecting rollouts (the 8 envs stepping plus the policy's batched forward pass) and their steps/s,
and what the config's budget (``n_timesteps``) would take, so that a user sees what a faster plant
buys in wall time.
"""
from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from cobot7_env.plants.base import BUILTIN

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


PPO_CASE = ("cobot7/TrackLine-v0", "residual")
PPO_PLANTS = tuple(p.name for p in BUILTIN if p.bench)  # the engines `cobot7 bench --engines` offers
PPO_ENVS = 8


def _timer():
    """An SB3 callback that times the learning loop and the rollouts inside it (perf_counter)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class LoopTimer(BaseCallback):
        def __init__(self):
            super().__init__()
            self.start = self.end = self._rollout = 0.0
            self.rollout_s = 0.0

        def _on_training_start(self) -> None:
            self.start = time.perf_counter()

        def _on_rollout_start(self) -> None:
            self._rollout = time.perf_counter()

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            self.rollout_s += time.perf_counter() - self._rollout

        def _on_training_end(self) -> None:
            self.end = time.perf_counter()

    return LoopTimer()


def measure_ppo(plant: str, steps: int, n_envs: int = PPO_ENVS) -> dict:
    """One PPO training on ``plant``: steps/s of the learning loop, rollout share and rollout steps/s."""
    from cobot7_agents import runs
    from cobot7_agents.train import train

    env_id, control = PPO_CASE
    with tempfile.TemporaryDirectory() as tmp:
        timer = _timer()
        out = train("ppo", env_id, control=control, steps=steps, seed=0, out=Path(tmp) / "run",
                    progress_bar=False, checkpoint_freq=10 ** 9, hyperparams={"n_envs": n_envs},
                    env_kwargs={"plant": plant}, callbacks=[timer], log=lambda *_: None)
        done = int(runs.read_meta(out)["steps"])
    loop = timer.end - timer.start
    return {"rate": done / loop, "rollout_share": timer.rollout_s / loop, "rollout_rate": done / timer.rollout_s,
            "steps": done}


def ppo_table(plants, steps: int, repeats: int) -> None:
    import statistics

    from cobot7_agents.config import CONFIG_DIR
    from cobot7_agents.runs import read_yaml
    from cobot7_env.errors import MissingExtraError

    env_id, control = PPO_CASE
    print(f"\nPPO, {PPO_ENVS} envs (DummyVecEnv), {env_id} {control}, {steps} steps, median of {repeats}:\n")
    print("| plant | steps/s (training) | range of the repeats | rollouts (% of the loop) | steps/s (rollouts) | "
          "budget (steps) | wall for the budget (min) |\n|---|---:|---:|---:|---:|---:|---:|")
    results, missing = {p: [] for p in plants}, {}
    for _ in range(repeats):  # plants interleaved: a load that drifts over the run hits each alike
        for plant in plants:
            if plant not in missing:
                try:
                    results[plant].append(measure_ppo(plant, steps))
                except MissingExtraError as exc:
                    missing[plant] = exc
    for plant, got in results.items():
        if plant in missing:
            print(f"| {plant} | {missing[plant]} | | | | | |")
            continue
        rate = statistics.median(g["rate"] for g in got)
        share = statistics.median(g["rollout_share"] for g in got)
        rollout = statistics.median(g["rollout_rate"] for g in got)
        budget = int(read_yaml(CONFIG_DIR / "ppo_track.yaml")[env_id]["n_timesteps"])  # the shipped config's
        spread = f"{min(g['rate'] for g in got):.0f}-{max(g['rate'] for g in got):.0f}"
        print(f"| {plant} | {rate:.0f} | {spread} | {share * 100:.0f} | {rollout:.0f} | {budget} | "
              f"{budget / rate / 60:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--algos", nargs="*", default=["sac", "td3", "ppo", "sac_residual"])
    parser.add_argument("--ppo-plants", nargs="*", default=list(PPO_PLANTS),
                        help="plants of the PPO 8-env table (none: no table)")
    parser.add_argument("--ppo-steps", type=int, default=16384,
                        help="steps of each PPO 8-env run (a multiple of 8 x n_steps 512 = 4096)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per plant of the PPO table (median)")
    args = parser.parse_args()
    import torch

    from cobot7_agents.runs import machine

    torch.set_num_threads(1)
    info = machine()  # platform.processor(), or the model name of /proc/cpuinfo where it has one
    print(f"machine: {info['cpu']} (platform.processor(): {platform.processor() or 'empty'}), "
          f"{os.cpu_count()} cores, python {info['python']}, torch {info.get('torch')}, SB3 "
          f"{info.get('sb3')}; {args.steps} steps each\n")
    if args.algos:
        print("| algo | env | control | steps/s (training) | inference (ms/action) |\n|---|---|---|---|---|")
    for name in args.algos:
        algo, env_id, control = (name, *CASES[name]) if name in CASES else CASES_TRACK[name]
        rate, latency = measure(algo, env_id, control, args.steps)
        print(f"| {name} | {env_id} | {control} | {rate:.0f} | {latency * 1e3:.2f} |")
    if args.ppo_plants:
        ppo_table(args.ppo_plants, args.ppo_steps, args.repeats)


if __name__ == "__main__":
    main()
