"""A run's policy as ONNX (issue 26 items 1 and 5): onnxruntime against SB3's predict.

    python benchmarks/bench_onnx.py [--runs DIR] [--observations 10000] [--calls 2000]

For each algorithm (SAC and TD3 on Reach-v0 task mode, PPO on TrackLine-v0 residual mode, the
shipped configs and network sizes), trains a short run (``--steps``; or takes the run directories
under ``--runs``), exports it with ``cobot7 export onnx`` and checks it on ``--observations``
observations of episodes of the run's env (random actions): the largest |ONNX - SB3| action
difference (the issue's bound: 1e-6). Then the latency per observation, from the env's observation
to the action, one thread each: SB3 as ``cobot7 bench`` calls it (VecNormalize where the run has
it, ``predict(deterministic=True)``) and onnxruntime (the Dict flattened, ``session.run``), at batch
1 (median of ``--calls`` calls) and batch 1000 (median of ``--calls // 50`` calls, divided by 1000).
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

CASES = {"sac": ("cobot7/Reach-v0", "task"), "td3": ("cobot7/Reach-v0", "task"),
         "ppo": ("cobot7/TrackLine-v0", "residual")}


def train_runs(root: Path, steps: int) -> list[Path]:
    from cobot7_agents.train import train

    out = []
    for algo, (env_id, control) in CASES.items():
        hp = {"learning_starts": 300} if algo != "ppo" else {}  # > one Reach episode (HER)
        train(algo, env_id, control=control, steps=steps, seed=0, out=root / algo, progress_bar=False,
              checkpoint_freq=10 ** 9, hyperparams=hp, log=lambda *_: None)
        out.append(root / algo)
    return out


def median_ns(fn, calls: int) -> float:
    times = []
    for _ in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        times.append(time.perf_counter_ns() - t0)
    return statistics.median(times)


def bench_run(run: Path, tmp: Path, n_obs: int, calls: int) -> dict:
    import onnxruntime as ort

    from cobot7_agents import onnx_export as ox

    path = ox.export_run(run, tmp / f"{run.name}.onnx")
    got = ox.check(run, path, n_obs)
    cfg, model, vecnorm = ox.load_run(run)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    layout = __import__("json").loads(sess.get_modelmeta().custom_metadata_map["cobot7.obs_layout"])
    obs = ox.collect_observations(cfg["env_id"], cfg["env_kwargs"], 1000, seed=1)
    one, many = obs[:1], obs

    def sb3(batch):
        return lambda: ox.sb3_actions(model, vecnorm, batch)

    def onnx(batch):
        return lambda: sess.run(["action"], {"obs": ox.flatten(layout, batch)})

    row = {"run": run.name, "algo": cfg["algo"], "env": cfg["env_id"], "control": cfg["env_kwargs"]["control"],
           "vecnorm": vecnorm is not None, **got}
    for name, fn in (("sb3", sb3), ("onnx", onnx)):
        fn(many)()  # warm up
        row[f"{name}_1_us"] = median_ns(fn(one), calls) / 1e3
        row[f"{name}_1000_us"] = median_ns(fn(many), max(calls // 50, 5)) / 1e3 / len(many)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", help="run directories to bench (default: train one per algorithm here)")
    parser.add_argument("--steps", type=int, default=1500, help="steps of each trained run")
    parser.add_argument("--observations", type=int, default=10_000, help="observations of the check")
    parser.add_argument("--calls", type=int, default=2000, help="calls at batch 1 (batch 1000: calls // 50)")
    args = parser.parse_args()
    import onnxruntime
    import torch

    from cobot7_agents.runs import machine

    torch.set_num_threads(1)
    info = machine()
    print(f"machine: {info['cpu']}, {os.cpu_count()} cores, python {info['python']}, torch {info.get('torch')}, "
          f"SB3 {info.get('sb3')}, onnxruntime {onnxruntime.__version__}; one thread each\n")
    print("| run | env | control | VecNormalize | max abs diff, one batch (obs) | one at a time | SB3 batch 1 vs N | "
          "SB3 batch 1 (us) | ONNX batch 1 (us) | "
          "SB3 batch 1000 (us/obs) | ONNX batch 1000 (us/obs) |\n|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        runs = (sorted(p.parent for p in Path(args.runs).rglob("model.zip") if "checkpoints" not in p.parts)
                if args.runs else train_runs(Path(tmp) / "runs", args.steps))
        for run in runs:
            r = bench_run(run, Path(tmp), args.observations, args.calls)
            print(f"| {r['algo']} ({r['run']}) | {r['env']} | {r['control']} | {'yes' if r['vecnorm'] else 'no'} | "
                  f"{r['max_diff']:.2g} ({r['observations']}) | {r['max_diff_single']:.2g} | {r['sb3_spread']:.2g} | {r['sb3_1_us']:.0f} | {r['onnx_1_us']:.1f} | "
                  f"{r['sb3_1000_us']:.2f} | {r['onnx_1000_us']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
