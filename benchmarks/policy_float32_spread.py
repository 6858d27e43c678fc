"""How far float32 alone moves a trained policy's closed loop (issue 26 item 3's bound of 1e-4 N m
per tick, "float32 networks summed in another order"): one TrackLine-v0 episode on plant="fmu",
from the same start, with the run's policy evaluated four ways, the torques of every tick recorded:

- ``float64``: the project's Actor in float64 (the policy FMU's arithmetic: the FMU loop equals this
  episode to 1e-9 N m, tests/agents/test_policy_fmu_loop.py);
- ``sb3``: SB3's float32 ``predict`` of one observation (torch), the reference of the others;
- ``actor32``: the Actor in float32 (numpy's BLAS: another summation order);
- ``sb3x8``: SB3 on a batch of eight copies of the observation (torch's batched kernel: another
  summation order, the same library).

    python benchmarks/policy_float32_spread.py --run RUN [--mismatch]

Prints each way's largest torque and position-error difference from ``sb3`` over the episode.
With ``actor32`` and ``sb3x8`` as far from ``sb3`` as the bound or farther, no float32 network
meets it against SB3 on that policy: the loop, not the export, amplifies float32's rounding.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np


def episode(cfg: dict, act, plant_kwargs: dict) -> tuple[np.ndarray, np.ndarray]:
    """(torques per tick, position error per step) of one episode under ``act(obs)``."""
    from cobot7_agents.bench import interface_kwargs

    env = gym.make("cobot7/TrackLine-v0", **interface_kwargs(cfg["env_kwargs"]), plant="fmu", **plant_kwargs)
    try:
        obs, info = env.reset(seed=0)
        plant = env.unwrapped.robot.plant
        taus: list[np.ndarray] = []
        step = plant.step
        plant.step = lambda tau: (taus.append(np.array(tau, dtype=np.float64)), step(tau))[-1]
        errors = [info["position_error_m"]]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs))
            errors.append(info["position_error_m"])
            done = terminated or truncated
        return np.array(taus), np.array(errors)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=Path, required=True, help="a TrackLine-v0 run directory (or sweep cell)")
    p.add_argument("--mismatch", action="store_true", help="the agents' plant mismatch (payload, friction)")
    args = p.parse_args(argv)

    from cobot7_agents import onnx_export as ox
    from cobot7_agents.actor import describe
    from cobot7_agents.config import MISMATCH

    cfg, model, vecnorm = ox.load_run(args.run)
    actor = describe(model, vecnorm)
    ways = {
        "sb3": lambda obs: ox.sb3_actions(model, vecnorm, [obs])[0],
        "float64": lambda obs: actor(obs[None], np.float64)[0],
        "actor32": lambda obs: actor(obs[None], np.float32)[0],
        "sb3x8": lambda obs: ox.sb3_actions(model, vecnorm, [obs] * 8)[0],
    }
    plant_kwargs = dict(MISMATCH) if args.mismatch else {}
    runs = {name: episode(cfg, act, plant_kwargs) for name, act in ways.items()}
    tau0, err0 = runs["sb3"]
    print(f"{args.run.name}, {'mismatch' if args.mismatch else 'nominal'}: {len(tau0)} ticks")
    print(
        "| way | RMS error, m | max abs torque difference from sb3, N m per tick | max position-error difference, m |"
    )
    print("|---|---:|---:|---:|")
    for name, (tau, err) in runs.items():
        n, m = min(len(tau), len(tau0)), min(len(err), len(err0))
        rms = float(np.sqrt(np.mean(err**2)))
        print(
            f"| {name} | {rms:.4g} | {np.abs(tau[:n] - tau0[:n]).max():.2g} | {np.abs(err[:m] - err0[:m]).max():.2g} |"
        )


if __name__ == "__main__":
    main()
