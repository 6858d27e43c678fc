"""Timing of one tick of the closed loop of Cobot7Loop.ssp (controller + plant, 1 ms), three ways,
interleaved in the same run, as a Markdown table:

    python benchmarks/bench_loop.py [--case line|circle] [--rounds N] [--repeats R]

Rows (us per tick = wall time of the loop / its n - 1 communication steps; the median over the
rounds):
  * (a) "C host": fmu/tests_c/run_loop.c, both FMUs of the SSP dlopen'ed, no Python in the
    process; per tick getReal(q, qd), setReal(q_meas, qd_meas), getReal(tau, ...), setReal(tau),
    two doSteps. The loop only (instantiation and initialisation, where the controller FMU
    computes its CLIK reference, are not timed); the host's own median over R repeats.
  * (b) "FMPy, two FMUs": the loop of cosim_fmus.run_loop (the same FMPy calls, the same order)
    timed alone; and run_loop() as a whole call (adds extracting both FMUs, instantiation,
    initialisation and pose_of over the samples).
  * (c) "cobot7 cosim": the Python controller (ComputedTorqueController on the CLIK reference)
    around the dynamics FMU through FmuPlant: reproduce.run_dynamic (the call: the loop, the
    plant's reset and pose_of; the kinematic stage is computed once, outside the timing).
The last column is how many times faster than (c) a row is. The whole run takes ~10 s.
"""
from __future__ import annotations

import argparse
import platform
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from cobot7_env.export import fmu_binaries as fb  # noqa: E402
from cobot7_env.export import ssp  # noqa: E402
from cobot7_env.motion.cases import CASES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RUN_LOOP_C = ROOT / "fmu" / "tests_c" / "run_loop.c"


def machine() -> str:
    """platform.processor() (else the machine), with the CPU model where Linux tells it."""
    name = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return f"{name} ({line.split(':', 1)[1].strip()})"
    except OSError:
        pass
    return name


def prepare(case: str, tmp: Path) -> dict[str, Path]:
    """The SSP of ``case``, unzipped, its FMUs unzipped to resources/<identifier>/, the host."""
    path = ssp.build_ssp(tmp / ssp.SSP_NAME, case=case)
    folder = tmp / "ssp"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(folder)
    out = {"ssd": folder / "SystemStructure.ssd", "ssv": folder / ssp.SSV}
    for name, spec in ssp.COMPONENTS.items():
        out[name + "_fmu"] = folder / "resources" / spec.file_name
        out[name] = folder / "resources" / spec.identifier
        with zipfile.ZipFile(out[name + "_fmu"]) as zf:
            zf.extractall(out[name])
    out["host"] = tmp / "run_loop"
    subprocess.run([fb.find_c_compiler(), "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-I",
                    str(fb.fmi_headers_dir()), str(RUN_LOOP_C), "-o", str(out["host"]), "-ldl"],
                   check=True)
    return out


def bench_c(paths: dict[str, Path], repeats: int) -> float:
    out = subprocess.run([str(paths["host"]), str(paths["Controller"]), str(paths["Arm"]),
                          str(paths["ssv"]), "--ssd", str(paths["ssd"]), "--repeats",
                          str(repeats)], check=True, capture_output=True, text=True).stdout
    return float(dict(line.split(" ", 1) for line in out.splitlines())["us_per_tick"])


def bench_fmpy_loop(case: str, paths: dict[str, Path]) -> float:
    """us per tick of run_loop's loop alone (its own timer around the for loop)."""
    from cobot7_env.experiments.cosim_fmus import run_loop

    run = run_loop(case, paths["Controller_fmu"], paths["Arm_fmu"])
    return 1e6 * run["loop_wall_s"] / (len(run["t"]) - 1)


def bench_run_loop(case: str, paths: dict[str, Path]) -> tuple[float, np.ndarray]:
    from cobot7_env.experiments.cosim_fmus import run_loop

    t0 = time.perf_counter()
    run = run_loop(case, paths["Controller_fmu"], paths["Arm_fmu"])
    wall = time.perf_counter() - t0
    return 1e6 * wall / (len(run["t"]) - 1), run["q"]


def bench_cosim(case: str, plant, kinematic: dict, model) -> float:
    from cobot7_env.experiments.reproduce import run_dynamic

    t0 = time.perf_counter()
    r = run_dynamic(case, plant, True, model, kinematic)
    wall = time.perf_counter() - t0
    return 1e6 * wall / (len(r["t"]) - 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=CASES, default="line")
    parser.add_argument("--rounds", type=int, default=9,
                        help="rounds of (a), (b), (c) interleaved (default 9)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="repeats of the loop inside the C host per round (default 5)")
    args = parser.parse_args(argv)
    from cobot7_env.experiments.reproduce import pose_of, run_kinematic
    from cobot7_env.model import Model
    from cobot7_env.plants.fmu import FmuPlant

    t_start = time.perf_counter()
    model = Model.default()
    rows: dict[str, list[float]] = {k: [] for k in ("c", "fmpy_loop", "run_loop", "cosim")}
    with tempfile.TemporaryDirectory(prefix="bench_loop_") as tmp:
        paths = prepare(args.case, Path(tmp))
        kinematic = run_kinematic(model, args.case, True)
        with FmuPlant(fmu_path=paths["Arm_fmu"]) as plant:
            for _ in range(args.rounds):
                rows["c"].append(bench_c(paths, args.repeats))
                rows["fmpy_loop"].append(bench_fmpy_loop(args.case, paths))
                us, Q = bench_run_loop(args.case, paths)
                rows["run_loop"].append(us)
                rows["cosim"].append(bench_cosim(args.case, plant, kinematic, model))
        t0 = time.perf_counter()
        pose_of(model, Q)
        pose_us = 1e6 * (time.perf_counter() - t0) / (len(Q) - 1)
    med = {k: float(np.median(v)) for k, v in rows.items()}
    n = len(Q)
    print(f"Cobot7Loop.ssp, case {args.case}: one 1 ms tick of the closed loop (controller + "
          f"plant), {n} samples, {machine()}, Python "
          f"{platform.python_version()}, median over {args.rounds} interleaved rounds\n")
    print("| path | us per tick (median) | min-max over rounds | real-time factor | "
          "x faster than (c) |")
    print("|---|---:|---:|---:|---:|")
    labels = (("c", "(a) C host run_loop.c (dlopen, no Python), loop only"),
              ("fmpy_loop", "(b) FMPy, two FMUs: run_loop's loop only"),
              ("run_loop", "(b) FMPy, two FMUs: run_loop() whole call"),
              ("cosim", "(c) cobot7 cosim: Python controller + FmuPlant (run_dynamic call)"))
    for key, label in labels:
        v = rows[key]
        print(f"| {label} | {med[key]:.2f} | {min(v):.2f}-{max(v):.2f} | "
              f"{1e3 / med[key]:.0f}x | {med['cosim'] / med[key]:.2f} |")
    print(f"\npose_of over the {n} samples (in the whole run_loop call and in (c)): "
          f"{pose_us:.2f} us per tick. Wall time of the benchmark: "
          f"{time.perf_counter() - t_start:.0f} s.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
