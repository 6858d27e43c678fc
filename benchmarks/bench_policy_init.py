"""The policy FMU's instantiate + initialize time (issue 26 item 2: the FMU computes its reference
at initialisation), through FMPy.

    python benchmarks/bench_policy_init.py [--runs DIR ...] [--steps 300] [--rounds 11]

For each run (default: one short residual SAC run on TrackLine-v0 trained here, as
benchmarks/bench_policy.py trains it; ``--runs``: finished run directories), builds
``Cobot7Policy.fmu`` (the build's wall time and the binary's size are printed too), then for each
case, ``rounds`` times: loads the binary (FMPy's ``FMU2Slave``, not timed), then times
fmi2Instantiate, fmi2SetupExperiment, fmi2SetReal of ``case``, fmi2EnterInitializationMode and
fmi2ExitInitializationMode (``time.perf_counter_ns``), and frees the instance. Prints the median
and the range per case. Run from a checkout: the package of that checkout is measured, so the
same script under an older checkout gives the figure before a change.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout


def init_ns(unzipped: Path, md, case_vr: int, case: float) -> int:
    """One instance's instantiate + initialize, ns (the library loaded before the clock starts)."""
    from fmpy.fmi2 import FMU2Slave

    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Cobot7Policy",
                      instanceName="policy")
    t0 = time.perf_counter_ns()
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.setReal([case_vr], [case])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    ns = time.perf_counter_ns() - t0
    slave.terminate()
    slave.freeInstance()
    return ns


def main(argv=None) -> int:
    from fmpy import extract, read_model_description

    from cobot7_agents.policy_fmu import build_policy_fmu
    from cobot7_env.export.fmu_policy import POLICY_CASES

    from bench_policy import train_run  # type: ignore[import-not-found]  (beside this script)

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", nargs="*", type=Path, default=None, help="finished run directories")
    ap.add_argument("--steps", type=int, default=300, help="training steps of the default run")
    ap.add_argument("--rounds", type=int, default=11)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        runs = args.runs or [train_run(tmp, args.steps)]
        for run in runs:
            t0 = time.perf_counter()
            fmu = build_policy_fmu(run, tmp / f"{run.name}.fmu")
            build_s = time.perf_counter() - t0
            unzipped = Path(extract(str(fmu), unzipdir=str(tmp / f"{run.name}_unzipped")))
            size = (unzipped / "binaries" / "linux64" / "Cobot7Policy.so").stat().st_size
            print(f"{run.name}: build {build_s:.1f} s, FMU {fmu.stat().st_size / 1e6:.2f} MB, binary {size / 1e6:.2f} MB")
            md = read_model_description(str(fmu))
            case_vr = next(v.valueReference for v in md.modelVariables if v.name == "case")
            for k, case in enumerate(POLICY_CASES):
                ns = [init_ns(unzipped, md, case_vr, float(k)) for _ in range(args.rounds)]
                ms = [x / 1e6 for x in ns]
                print(f"  {case}: instantiate + initialize median {statistics.median(ms):.2f} ms "
                      f"(min {min(ms):.2f}, max {max(ms):.2f}; {args.rounds} rounds)")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    raise SystemExit(main())
