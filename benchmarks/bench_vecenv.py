"""The native vector env against Gymnasium's SyncVectorEnv of the same envs (issue 24, item 5).

    python benchmarks/bench_vecenv.py [--envs 16] [--steps 300] [--rounds 5] [--ppo-steps 8192]

TrackLine-v0 on the ideal plant, ``--envs`` arms, torque and residual modes, uniform random actions
(seed 0): vector steps x envs per second of the native env (on every core, and on one thread) and
of SyncVectorEnv, wall time (the C call's threads would all count in CPU time), resets included
(the autoresets), interleaved round by round (the order reversed every other round), medians. Then
PPO's training steps per second on the same envs (``cobot7 train --vec native`` against ``--vec
dummy``, ``n_envs`` = ``--envs``), interleaved too. And the one C call's own time per step on one
thread and on every core, and its share of the step (the bound on what threads can gain). Prints
one JSON line per figure and a Markdown table; names the CPU and its cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import cobot7_env.envs  # noqa: F401  (registers the IDs)

ENV_ID = "cobot7/TrackLine-v0"
MODES = ("torque", "residual")
#: name -> (vectorization_mode, the native env's num_threads): every core, and one thread
KINDS = {"native": ("vector_entry_point", None), "native-1": ("vector_entry_point", 1), "sync": ("sync", None)}


def cpu_name() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        name = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        name = platform.processor() or platform.machine()
    return f"{name}, {os.cpu_count()} cores"


def _make(vectorization_mode: str, num_threads: int | None, n_envs: int, mode: str):
    extra = {} if num_threads is None else {"num_threads": num_threads}
    return gym.make_vec(ENV_ID, n_envs, vectorization_mode=vectorization_mode, plant="ideal", control=mode, **extra)


def env_rate(env, steps: int) -> float:
    """Env steps per second (vector steps x envs) of ``steps`` vector steps, wall time."""
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return steps * env.num_envs / (time.perf_counter() - t0)


def c_call_times(mode: str, n_envs: int, steps: int, rounds: int) -> dict[int, dict[str, float]]:
    """The one C call's own wall time per vector step and the whole vector step's, ms (medians of
    rounds), on 1 thread and on ``os.cpu_count()``: what the threads gain where the call is all there
    is, and the call's share of a step (on 1 thread: what any number of threads could at most take
    off the step, Amdahl's bound 1 / (1 - share))."""
    from cobot7_env.model._core import _c7

    real, spent = _c7.mode_ideal_step_many, [0.0]

    def timed(jobs, num_threads):
        t0 = time.perf_counter()
        try:
            return real(jobs, num_threads)
        finally:
            spent[0] += time.perf_counter() - t0

    threads = sorted({1, os.cpu_count() or 1})
    envs = {t: _make("vector_entry_point", t, n_envs, mode) for t in threads}
    call: dict[int, list[float]] = {t: [] for t in threads}
    step: dict[int, list[float]] = {t: [] for t in threads}
    _c7.mode_ideal_step_many = timed
    try:
        for r in range(rounds):
            for t in threads if r % 2 == 0 else threads[::-1]:
                spent[0] = 0.0
                step[t].append(1e3 * n_envs / env_rate(envs[t], steps))
                call[t].append(1e3 * spent[0] / steps)
    finally:
        _c7.mode_ideal_step_many = real
    return {
        t: {
            "call_ms": statistics.median(call[t]),
            "step_ms": statistics.median(step[t]),
            "share": statistics.median(c / s for c, s in zip(call[t], step[t])),
        }
        for t in threads
    }


def ppo_rate(vec: str, n_envs: int, steps: int) -> float:
    """PPO's training env steps per second (the whole ``train`` call, setup included)."""
    from cobot7_agents.train import train

    hp = {"n_steps": max(64, 2048 // n_envs), "n_envs": n_envs, "batch_size": 256, "n_epochs": 2}
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        train(
            "ppo",
            ENV_ID,
            control="residual",
            steps=steps,
            seed=0,
            out=Path(tmp) / "run",
            progress_bar=False,
            hyperparams=hp,
            env_kwargs={"plant": "ideal"},
            log=lambda *_: None,
            vec=vec,
        )
        return steps / (time.perf_counter() - t0)


def vector_parser(doc: str, steps: int) -> argparse.ArgumentParser:
    """The vector benchmarks' common options: --envs, --steps (vector steps per timed run), --rounds."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=steps, help="vector steps per timed run")
    ap.add_argument("--rounds", type=int, default=5)
    return ap


def main(argv=None) -> None:
    ap = vector_parser(__doc__, 300)
    ap.add_argument("--ppo-steps", type=int, default=8192, help="PPO's env steps per run (0: no PPO)")
    args = ap.parse_args(argv)
    print(json.dumps({"cpu": cpu_name(), "envs": args.envs, "joint_limits": "terminate"}))
    rows = []
    for mode in MODES:
        envs = {k: _make(v, t, args.envs, mode) for k, (v, t) in KINDS.items()}
        rates: dict[str, list[float]] = {k: [] for k in envs}
        for r in range(args.rounds):
            for k in list(envs) if r % 2 == 0 else list(envs)[::-1]:
                rates[k].append(env_rate(envs[k], args.steps))
        med = {k: statistics.median(v) for k, v in rates.items()}
        print(json.dumps({"mode": mode, **{k: [round(x) for x in v] for k, v in rates.items()}}))
        rows.append((f"{mode} (env steps/s)", med["native"], med["sync"]))
        rows.append((f"{mode}, native on 1 thread (env steps/s)", med["native-1"], med["sync"]))
        for e in envs.values():
            e.close()
    calls = {mode: c_call_times(mode, args.envs, args.steps, args.rounds) for mode in MODES}
    print(json.dumps({"c_call_ms": calls}))
    if args.ppo_steps:
        ppo: dict[str, list[float]] = {"native": [], "dummy": []}
        for r in range(max(2, args.rounds // 2)):
            for k in ("native", "dummy") if r % 2 == 0 else ("dummy", "native"):
                ppo[k].append(ppo_rate(k, args.envs, args.ppo_steps))
        print(json.dumps({"ppo": {k: [round(x) for x in v] for k, v in ppo.items()}}))
        rows.append(
            ("PPO residual (training steps/s)", statistics.median(ppo["native"]), statistics.median(ppo["dummy"]))
        )
    print(f"\n{args.envs} ideal-plant arms, {ENV_ID}; {cpu_name()}\n")
    print("| what | native | SyncVectorEnv / DummyVecEnv | native / sync |\n|---|---:|---:|---:|")
    for what, a, b in rows:
        print(f"| {what} | {a:,.0f} | {b:,.0f} | {a / b:.2f} |")
    for mode, by in calls.items():
        print(
            f"\nthe C call alone, {mode}: "
            + ", ".join(
                f"{t} thread(s) {v['call_ms']:.3f} ms of a {v['step_ms']:.3f} ms step ({100 * v['share']:.0f} %)"
                for t, v in by.items()
            )
            + f"; Amdahl's bound on 1 thread's share: {1 / (1 - by[1]['share']):.2f}x"
        )


if __name__ == "__main__":
    main()
