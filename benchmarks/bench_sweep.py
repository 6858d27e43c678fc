"""The cost of ``cobot7 sweep``'s machinery per cell, and the speed-up of 2 workers over 1.

    python benchmarks/bench_sweep.py [--steps N] [--seeds K] [--algos sac td3] [--episodes E] [--backend local|ray]

Runs the same tiny grid (``--algos`` x ``--seeds`` seeds x ``--steps`` steps on Reach, task mode,
checkpoints every ``--steps // 2``, ``--episodes`` evaluation episodes of 50 steps) twice as
``cobot7 sweep`` subprocesses, into fresh directories, with ``--workers 1`` and ``--workers 2``,
and prints a Markdown table per run:

- wall: the command's wall time, start to exit (imports, grid resolution, forkserver, cells);
- startup: until the first cell started (imports, resolution, the forkserver's imports; with
  ``--backend ray``, the start of the local Ray cluster of ``--workers`` CPUs);
- train: the training time the cells report (result.json ``time.train_s``, summed);
- eval: the evaluation time they report (final model and checkpoints, summed);
- overhead per cell: (wall - train) / cells with 1 worker, i.e. everything but training
  (evaluation included), and that less the evaluation: what the sweep machinery itself costs;
- speed-up: wall(1 worker) / wall(2 workers), and the same without the startup.

The numbers depend on what else the machine runs (the load average is printed before each run).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GRID = """\
algo: {algos}
env: cobot7/Reach-v0
control: task
seed: {seeds}
steps: {steps}
checkpoint_freq: {freq}
env_kwargs: {{max_episode_steps: 50}}
hyperparams: {{learning_starts: 100, buffer_size: 5000}}
eval: {{episodes: {episodes}, max_episode_steps: 50}}
"""


def run(grid: Path, out: Path, workers: int, backend: str = "local") -> dict:
    cmd = [sys.executable, "-c", "import sys; from cobot7_env.cli import main; sys.exit(main())",
           "sweep", str(grid), "--out", str(out), "--workers", str(workers), "--backend", backend]
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    startup = None
    for line in proc.stderr:
        if startup is None and line.startswith("started "):
            startup = time.perf_counter() - t0
    proc.wait()
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"cobot7 sweep --workers {workers} exited {proc.returncode}")
    results = [json.loads(p.read_text()) for p in sorted((out / "cells").glob("*/result.json"))]
    return {"workers": workers, "load": load, "wall": wall, "startup": startup, "cells": len(results),
            "train": sum(r["time"]["train_s"] for r in results), "eval": sum(r["time"]["eval_s"] for r in results)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--algos", nargs="+", default=["sac", "td3"])
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    args = parser.parse_args()
    from cobot7_agents.runs import machine

    info = machine()
    print(f"machine: {info['cpu']}, {info['cores']} cores; torch {info.get('torch')}, SB3 {info.get('sb3')}")
    with tempfile.TemporaryDirectory() as tmp:
        grid = Path(tmp) / "grid.yaml"
        grid.write_text(GRID.format(algos=json.dumps(args.algos), seeds=list(range(args.seeds)), steps=args.steps,
                                    freq=max(1, args.steps // 2), episodes=args.episodes))
        rows = [run(grid, Path(tmp) / f"w{w}", w, args.backend) for w in (1, 2)]
    n = rows[0]["cells"]
    print(f"\ngrid: {' x '.join(args.algos)} x {args.seeds} seeds x {args.steps} steps on Reach (task) = {n} cells; "
          f"{args.episodes} evaluation episodes per model; backend {args.backend}\n")
    print("| workers | load avg before | wall (s) | startup (s) | train, summed (s) | eval, summed (s) |\n"
          "|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['workers']} | {r['load']:.2f} | {r['wall']:.1f} | {r['startup']:.1f} | {r['train']:.1f} | "
              f"{r['eval']:.1f} |")
    one, two = rows
    per_cell = (one["wall"] - one["train"]) / n
    machinery = (one["wall"] - one["train"] - one["eval"]) / n
    fixed = (one["wall"] - one["startup"] - one["train"] - one["eval"]) / n
    print(f"\noverhead per cell (1 worker): {per_cell:.2f} s (wall - train) / cells; less the evaluation "
          f"{machinery:.2f} s; less the evaluation and the startup {fixed:.2f} s")
    print(f"speed-up of 2 workers over 1: {one['wall'] / two['wall']:.2f}x (wall), "
          f"{(one['wall'] - one['startup']) / (two['wall'] - two['startup']):.2f}x (without the startup)")


if __name__ == "__main__":
    main()
