"""Timing of the FMU Cobot7Dynamics: microseconds per 1 ms doStep, as a Markdown table.

    python benchmarks/bench_fmu.py [--steps N] [--repeats R] [--no-cosim] [--baseline-ref REF]

Rows:
  * "C (dlopen)": fmu/tests_c/run_fmu.c, no Python in the process: setReal(tau) + doStep per
    step, wall time of N steps / N, median over R runs.
  * "FMPy": FMU2Slave.setReal(tau) + doStep + getReal(q, qd) per step, each step timed with
    time.perf_counter_ns, median (and IQR) over N * R steps.
  * "cobot7 cosim": the closed loop of `cobot7 cosim --case line` (computed torque in Python +
    FmuPlant), wall time of the 3 s loop; reported as a real-time factor.
  * "C, baseline <REF>" (with --baseline-ref, e.g. HEAD): the same C host on the FMU built from
    the C sources of git REF (with today's config.h), run alternately with the current build in
    the same process run, so that both see the same machine load; the row gives the change.
  * With --cross (needs the cross extra and Wine): the linux64 binary of `--platforms all`
    (zig) in the same C host, interleaved with the native build; and the win64 DLL under Wine
    (the C host cross-compiled for Windows), for what Wine's overhead is worth.
Targets (issue 6): <= 5 us per doStep in C (>= 200x real time), <= 30 us through FMPy; the
hardening of issue 14 may cost at most 5 % against its baseline.
"""
from __future__ import annotations

import argparse
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from cobot7_env.export import fmu as fmu_tools  # noqa: E402

TARGET_C_US = 5.0
TARGET_FMPY_US = 30.0


def bench_c(unzipped: Path, tmp: Path, steps: int, repeats: int) -> float:
    exe = tmp / "run_fmu"
    subprocess.run([fmu_tools.find_c_compiler(), "-std=c99", "-O2", "-I",
                    str(fmu_tools.fmi_headers_dir()),
                    str(fmu_tools.FMU_DIR / "tests_c" / "run_fmu.c"), "-o", str(exe), "-ldl"],
                   check=True)
    out = subprocess.run([str(exe), str(unzipped), str(steps), str(repeats)], check=True,
                         capture_output=True, text=True).stdout
    values = dict(line.split(" ", 1) for line in out.splitlines())
    return float(values["us_per_step"])


def baseline_dir(unzipped: Path, tmp: Path, ref: str) -> Path:
    """A copy of ``unzipped`` whose binary is compiled from the hand-written C sources of git
    ``ref`` (config.h stays the current one: it only adds macros)."""
    out = tmp / "baseline"
    shutil.copytree(unzipped, out)
    src = out / "sources"
    for path in fmu_tools._source_files():
        rel = path.resolve().relative_to(fmu_tools.ROOT.resolve()).as_posix()
        text = subprocess.run(["git", "-C", str(fmu_tools.ROOT), "show", f"{ref}:{rel}"],
                              check=True, capture_output=True, text=True).stdout
        (src / path.name).write_text(text, encoding="ascii")
    lib = next((out / "binaries").glob("*/Cobot7Dynamics.*"))
    fmu_tools.compile_shared_library(src, lib)
    return out


def bench_c_pair(unzipped: Path, baseline: Path, tmp: Path, steps: int, repeats: int,
                 rounds: int = 7) -> tuple[float, float]:
    """Median us per step of the current and the baseline build, runs interleaved."""
    current, base = [], []
    for _ in range(rounds):
        current.append(bench_c(unzipped, tmp, steps, repeats))
        base.append(bench_c(baseline, tmp, steps, repeats))
    return float(np.median(current)), float(np.median(base))


def bench_cross(unzipped: Path, tmp: Path, steps: int, repeats: int) -> dict[str, float]:
    """us per step: the native build, the zig-built linux64 binary (interleaved) and win64 under
    Wine (median of 3 runs)."""
    import os
    from fmpy import extract

    from cobot7_env.export import fmu_binaries

    all_fmu = fmu_tools.build_fmu(tmp / "all" / "Cobot7Dynamics.fmu", platforms="all")
    all_dir = Path(extract(str(all_fmu), unzipdir=str(tmp / "all_unzipped")))
    native, zig = bench_c_pair(unzipped, all_dir, tmp, steps, repeats)
    host = tmp / "run_fmu.exe"
    subprocess.run([*fmu_binaries.zig_command(), "cc", "-target", "x86_64-windows-gnu",
                    "-std=c99", "-O2", "-I", str(fmu_binaries.fmi_headers_dir()),
                    str(fmu_tools.FMU_DIR / "tests_c" / "run_fmu.c"), "-o", str(host)],
                   check=True, cwd=tmp)
    wine = shutil.which("wine64") or "/usr/lib/wine/wine64"
    env = dict(os.environ, WINEPREFIX=str(tmp / "wine"), WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=")
    runs = []
    for _ in range(3):
        out = subprocess.run([wine, str(host), str(all_dir), str(steps), str(repeats)],
                             check=True, capture_output=True, text=True, env=env).stdout
        runs.append(float(dict(line.strip().split(" ", 1)
                               for line in out.splitlines())["us_per_step"]))
    return {"native": native, "zig": zig, "wine": float(np.median(runs))}


def bench_fmpy(fmu_path: Path, unzipped: Path, steps: int, repeats: int) -> np.ndarray:
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    tau_vr = [vr[f"tau[{i}]"] for i in range(1, 8)]
    out_vr = [vr[f"q[{i}]"] for i in range(1, 8)] + [vr[f"qd[{i}]"] for i in range(1, 8)]
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    samples = []
    clock = time.perf_counter_ns
    tau = [0.0] * 7
    try:
        for _ in range(repeats):
            fmu.reset()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            for k in range(steps):
                t0 = clock()
                fmu.setReal(tau_vr, tau)
                fmu.doStep(k * 1e-3, 1e-3)
                fmu.getReal(out_vr)
                samples.append(clock() - t0)
    finally:
        fmu.terminate()
        fmu.freeInstance()
    return np.array(samples) / 1e3


def bench_cosim(fmu_path: Path) -> tuple[float, float]:
    from cobot7_env.plants.fmu import FmuPlant
    from cobot7_env.model import Model
    from cobot7_env.experiments.reproduce import run_dynamic, run_kinematic

    model = Model.default()
    kinematic = run_kinematic(model, "line")
    with FmuPlant(fmu_path=fmu_path) as plant:
        t0 = time.perf_counter()
        r = run_dynamic("line", plant, True, model, kinematic)
        wall = time.perf_counter() - t0
    sim = float(r["t"][-1] - r["t"][0])
    return sim / wall, 1e6 * wall / (len(r["t"]) - 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--no-cosim", action="store_true")
    parser.add_argument("--cross", action="store_true",
                        help="also time the zig-built linux64 binary and win64 under Wine")
    parser.add_argument("--baseline-ref", metavar="REF",
                        help="also time the C sources of this git ref (e.g. HEAD), interleaved")
    args = parser.parse_args(argv)
    from fmpy import extract

    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        tmp = Path(tmp)
        fmu_path = fmu_tools.build_fmu(tmp / "Cobot7Dynamics.fmu")
        unzipped = Path(extract(str(fmu_path), unzipdir=str(tmp / "unzipped")))
        base_us = None
        if args.baseline_ref:
            base = baseline_dir(unzipped, tmp, args.baseline_ref)
            c_us, base_us = bench_c_pair(unzipped, base, tmp, args.steps, args.repeats)
        else:
            c_us = bench_c(unzipped, tmp, args.steps, args.repeats)
        cross = bench_cross(unzipped, tmp, args.steps, args.repeats) if args.cross else None
        py = bench_fmpy(fmu_path, unzipped, args.steps, max(3, args.repeats // 4))
        cosim = None if args.no_cosim else bench_cosim(fmu_path)
    q1, med, q3 = np.percentile(py, [25, 50, 75])
    print(f"Cobot7Dynamics FMU, 1 ms doStep (RK4), {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}\n")
    print("| path | us per step (median) | IQR | real-time factor | target | met |")
    print("|---|---|---|---|---|---|")
    print(f"| C (dlopen, setReal + doStep) | {c_us:.2f} | - | {1e3 / c_us:.0f}x | "
          f"<= {TARGET_C_US:g} us | {'yes' if c_us <= TARGET_C_US else 'NO'} |")
    if base_us is not None:
        change = 100.0 * (c_us / base_us - 1.0)
        print(f"| C, baseline {args.baseline_ref} (same run, interleaved) | {base_us:.2f} | - | "
              f"{1e3 / base_us:.0f}x | current <= +5 % | {change:+.1f} % "
              f"{'yes' if change <= 5.0 else 'NO'} |")
    if cross is not None:
        change = 100.0 * (cross["zig"] / cross["native"] - 1.0)
        print(f"| C, linux64 of --platforms all (zig), interleaved with native "
              f"({cross['native']:.2f}) | {cross['zig']:.2f} | - | {1e3 / cross['zig']:.0f}x | - | "
              f"{change:+.1f} % |")
        print(f"| C, win64 DLL under Wine (host cross-compiled) | {cross['wine']:.2f} | - | "
              f"{1e3 / cross['wine']:.0f}x | - | - |")
    print(f"| FMPy (setReal + doStep + getReal) | {med:.2f} | {q1:.2f}-{q3:.2f} | "
          f"{1e3 / med:.0f}x | <= {TARGET_FMPY_US:g} us | "
          f"{'yes' if med <= TARGET_FMPY_US else 'NO'} |")
    if cosim is not None:
        rtf, us = cosim
        print(f"| cobot7 cosim --case line (controller + FMU) | {us:.1f} | - | {rtf:.0f}x | - | - |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
