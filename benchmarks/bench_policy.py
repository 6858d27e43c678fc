"""The policy FMU's doStep time (issue 26 item 5), next to SB3's predict and onnxruntime's run.

    python benchmarks/bench_policy.py [--runs DIR ...] [--steps 300] [--rounds 5] [--case line] [--mismatch]

For each run (default: one short residual SAC run on TrackLine-v0 trained here with the shipped
config's network, 256 x 256; ``--runs``: finished run directories), builds ``Cobot7Policy.fmu``,
records one episode of it around the dynamics FMU (``run_policy_loop``; ``--mismatch``: the
agents' mismatch as the dynamics FMU's parameters) and replays that episode's joint states into
the policy FMU alone, tick by tick, as a master does (setReal q_meas, qd_meas; getReal tau;
doStep of one tick), from

  * a C host (``fmu/tests_c/time_policy.c``, dlopen, no Python in the process), each tick timed
    with the monotonic clock, and
  * FMPy (``FMU2Slave``), each tick timed with ``time.perf_counter_ns``;

and times SB3's ``predict`` (VecNormalize and ``predict(deterministic=True)``, as ``cobot7
bench`` calls it) and onnxruntime's ``run`` (the run's ``cobot7 export onnx`` graph, one
thread) on the same observations, the policy FMU's own at its action ticks, one call per
observation, torch on one thread. The four are interleaved: each round runs all four once.
Medians over all samples of all rounds; per tick (all ticks), per action tick (the ticks where
the network runs), per hold tick, and per action step (the sum of its ticks, the cost of one
env step of the FMU). The C host's last torques must equal FMPy's to the bit.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

MISMATCH_HELP = "the dynamics FMU with the agents' mismatch (cobot7_agents.config.MISMATCH)"


def train_run(root: Path, steps: int) -> Path:
    """A short residual SAC run on TrackLine-v0, the shipped config (its network size)."""
    from cobot7_agents.train import train

    return train("sac", "cobot7/TrackLine-v0", control="residual", steps=steps, seed=0, out=root / "sac_line",
                 progress_bar=False, checkpoint_freq=10**9, hyperparams={"learning_starts": 100},
                 log=lambda *_: None)


def compile_host(tmp: Path) -> Path:
    from cobot7_env.export import fmu as fmu_tools

    exe = tmp / "time_policy"
    subprocess.run([fmu_tools.find_c_compiler(), "-std=c99", "-O2", "-I", str(fmu_tools.fmi_headers_dir()),
                    str(fmu_tools.FMU_DIR / "tests_c" / "time_policy.c"), "-o", str(exe), "-ldl"], check=True)
    return exe


def c_ticks(exe: Path, unzipped: Path, states: Path, ticks: int, vrs: dict, params: dict) -> tuple[list, list]:
    """The C host's per-tick ns and its last torques."""
    args = [str(exe), str(unzipped), str(states), str(ticks), str(vrs["q_meas[1]"]), str(vrs["tau[1]"])]
    args += [f"{vrs[name]}={value!r}" for name, value in params.items()]
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout.splitlines()
    ns = [float(line.split()[2]) for line in out if line.startswith("tick ")]
    tau = [float(x) for x in out[-1].split()[1:]]
    return ns, tau


def fmpy_ticks(fmu: Path, X: np.ndarray, params: dict) -> tuple[list, list]:
    """FMPy's per-tick ns (setReal, getReal, doStep) and its last torques."""
    from cobot7_env.experiments.cosim_fmus import Slave, _vector

    pol = Slave(fmu, "policy")
    try:
        pol.start(params)
        u, out = pol.refs(*_vector("q_meas"), *_vector("qd_meas")), pol.refs(*_vector("tau"))
        dt = float(pol.fmu.getReal(pol.refs("step_size"))[0])
        ns, tau = [], []
        rows = [list(x) for x in X]
        clock, fmu = time.perf_counter_ns, pol.fmu
        for k, row in enumerate(rows):
            t0 = clock()
            fmu.setReal(u, row)
            tau = fmu.getReal(out)
            fmu.doStep(k * dt, dt)
            ns.append(clock() - t0)
    finally:
        pol.close()
    return ns, list(tau)


def per_call_ns(fn, inputs) -> list:
    clock, out = time.perf_counter_ns, []
    for x in inputs:
        t0 = clock()
        fn(x)
        out.append(clock() - t0)
    return out


def split(ns: list, n: int) -> dict:
    """Per tick, per action tick (k % n == 0), per hold tick, per action step (n ticks summed)."""
    a = np.asarray(ns, dtype=np.float64)
    steps = a[: len(a) // n * n].reshape(-1, n).sum(axis=1)
    return {"tick": a, "action_tick": a[::n], "hold_tick": np.delete(a, np.s_[::n]), "action_step": steps}


def bench_run(run: Path, tmp: Path, exe: Path, case: str, mismatch: bool, rounds: int) -> dict:
    import onnxruntime as ort
    from fmpy import extract, read_model_description

    from cobot7_agents import onnx_export as ox
    from cobot7_agents.bench import interface_kwargs
    from cobot7_agents.config import MISMATCH
    from cobot7_agents.policy_fmu import build_policy_fmu
    from cobot7_agents.vecenv import make_env
    from cobot7_env.experiments.cosim_fmus import arm_parameters
    from cobot7_env.experiments.cosim_policy import run_policy_loop
    from cobot7_env.export.fmu import ensure_fmu
    from cobot7_env.export.fmu_policy import POLICY_CASES
    from cobot7_env.model.params import Model

    fmu = build_policy_fmu(run, tmp / f"{run.name}.fmu")
    unzipped = Path(extract(str(fmu), unzipdir=str(tmp / f"{run.name}_unzipped")))
    vrs = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    params = {"case": float(POLICY_CASES.index(case))}
    arm = arm_parameters(dict(MISMATCH) if mismatch else None, Model.default())
    loop = run_policy_loop(case, fmu, ensure_fmu(), arm_params=arm)
    cfg, model, vecnorm = ox.load_run(run)
    env = make_env(cfg["env_id"], interface_kwargs(cfg["env_kwargs"]))
    n = int(env.unwrapped.robot.n_ticks)
    env.close()
    X = np.concatenate([loop["q"], loop["qd"]], axis=1)[:-1]  # the states of the ticks that step
    states = tmp / f"{run.name}_states.bin"
    X.astype(np.float64).tofile(states)
    observations = [o.astype(np.float32) for o in loop["observation"][: len(X) : n]]
    onnx_path = ox.export_run(run, tmp / f"{run.name}.onnx")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])

    def sb3(obs):
        return ox.sb3_actions(model, vecnorm, [obs])

    def onnx(obs):
        return sess.run(["action"], {"obs": obs[None]})

    samples: dict = {"c": [], "fmpy": [], "sb3": [], "onnx": []}
    sb3(observations[0]), onnx(observations[0])  # warm up
    for _ in range(rounds):  # interleaved: each round all four
        ns, tau_c = c_ticks(exe, unzipped, states, len(X), vrs, params)
        samples["c"].append(ns)
        ns, tau_f = fmpy_ticks(fmu, X, params)
        samples["fmpy"].append(ns)
        if tau_c != tau_f:
            raise SystemExit(f"the C host's last torques {tau_c} differ from FMPy's {tau_f}")
        samples["sb3"] += per_call_ns(sb3, observations)
        samples["onnx"] += per_call_ns(onnx, observations)
    row: dict = {"run": run.name, "algo": cfg["algo"], "control": cfg["env_kwargs"].get("control"), "n_ticks": n,
                 "net_arch": cfg.get("policy_kwargs", {}).get("net_arch"), "ticks": len(X),
                 "observations": len(observations), "rounds": rounds}
    for host in ("c", "fmpy"):
        parts = [split(ns, n) for ns in samples[host]]
        for key in parts[0]:
            all_ = np.concatenate([p[key] for p in parts])
            row[f"{host}_{key}_us"] = float(np.median(all_)) / 1e3
            row[f"{host}_{key}_rounds_us"] = [float(np.median(p[key])) / 1e3 for p in parts]
    for name in ("sb3", "onnx"):
        row[f"{name}_us"] = statistics.median(samples[name]) / 1e3
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", help="finished run directories (default: train one here)")
    parser.add_argument("--steps", type=int, default=300, help="steps of the run trained here")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    parser.add_argument("--case", default="line", choices=("line", "circle"))
    parser.add_argument("--mismatch", action="store_true", help=MISMATCH_HELP)
    args = parser.parse_args()
    import onnxruntime
    import torch

    from cobot7_agents.runs import machine

    torch.set_num_threads(1)
    info = machine()
    print(f"machine: {info['cpu']}, {os.cpu_count()} cores, python {info['python']}, torch {info.get('torch')}, "
          f"SB3 {info.get('sb3')}, onnxruntime {onnxruntime.__version__}; one thread each; case {args.case}"
          f"{', mismatch' if args.mismatch else ''}\n")
    print("| run | net | C: tick (us) | C: action tick | C: hold tick | C: action step | FMPy: tick | "
          "FMPy: action tick | FMPy: action step | SB3 predict (us) | ONNX run (us) | SB3 / C action step | "
          "ONNX / C action step |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        exe = compile_host(tmp)
        runs = [Path(r) for r in args.runs] if args.runs else [train_run(tmp / "runs", args.steps)]
        for run in runs:
            r = bench_run(run, tmp, exe, args.case, args.mismatch, args.rounds)
            net = "x".join(map(str, r["net_arch"])) if isinstance(r["net_arch"], list) else str(r["net_arch"])
            print(f"| {r['algo']} {r['control']} ({r['run']}) | {net} | {r['c_tick_us']:.2f} | "
                  f"{r['c_action_tick_us']:.1f} | {r['c_hold_tick_us']:.2f} | {r['c_action_step_us']:.1f} | "
                  f"{r['fmpy_tick_us']:.1f} | {r['fmpy_action_tick_us']:.1f} | {r['fmpy_action_step_us']:.1f} | "
                  f"{r['sb3_us']:.0f} | {r['onnx_us']:.1f} | {r['sb3_us'] / r['c_action_step_us']:.1f}x | "
                  f"{r['onnx_us'] / r['c_action_step_us']:.2f}x |", flush=True)
            print(f"  per-round medians, C action step: {', '.join(f'{x:.1f}' for x in r['c_action_step_rounds_us'])} us; "
                  f"FMPy action step: {', '.join(f'{x:.0f}' for x in r['fmpy_action_step_rounds_us'])} us; "
                  f"{r['ticks']} ticks, {r['observations']} observations, {r['rounds']} rounds, "
                  f"an action every {r['n_ticks']} ticks", flush=True)


if __name__ == "__main__":
    main()
