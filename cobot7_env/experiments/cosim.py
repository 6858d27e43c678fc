"""``cobot7 cosim``: the paper's controller closed around the FMU ``Cobot7Dynamics`` through FMPy."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from ..atomic import check_out_dir, write_text
from ..errors import missing_path, require_one_of
from ..model.params import Model
from ..motion.cases import CASES
from ..plants.fmu import FmuPlant
from . import figures as figs
from .reproduce import record_stage, run_dynamic, run_kinematic, run_meta

__all__ = ["run_cosim"]


def run_cosim(
    case: str,
    out_dir: str | os.PathLike | None = None,
    fmu_path: str | os.PathLike | None = None,
    figures: bool = True,
    log=print,
) -> dict:
    """``cobot7 cosim``: the paper's controller closed around the FMU, for one case.

    The same runs as ``cobot7 reproduce`` does for the PyBullet plant (kinematic stage, then
    computed torque at 1 kHz, with and without the null-space term), the same summary.json keys
    (``<case>.kinematic``, ``<case>.dynamic``, ``_without_null_space`` suffixes) and the same
    figures (Fig. 4 and 5 of the case, file names prefixed ``fmu_``). ``meta`` adds the FMU's
    path and GUID and the real-time factor of the closed loop (simulated / wall time).

    ``out_dir`` defaults to ``results/cosim_<case>`` in the current directory; ``fmu_path`` to the
    model file's FMU in the user's cache (built there when missing: see
    :func:`cobot7_env.export.fmu.ensure_fmu`).
    """
    require_one_of("case", case, CASES, wording=": must be")
    if fmu_path is not None and not Path(fmu_path).is_file():
        raise missing_path(
            "--fmu",
            fmu_path,
            "no such FMU file (build one with `cobot7 fmu build --out PATH`, or leave --fmu out to use the cached one)",
        )
    if fmu_path is not None:
        from ..export.fmu import check_fmu_file

        check_fmu_file("--fmu", fmu_path)  # the controller's or an FMI 3.0 FMU: say which one is needed
    out = Path(out_dir) if out_dir is not None else Path("results") / f"cosim_{case}"
    check_out_dir(out)  # an unwritable folder fails now, not after the work
    model = Model.default()
    summary: dict = {"meta": {**run_meta(), "plant": "fmu"}, case: {}}
    t_start = time.perf_counter()
    runs = {}
    with FmuPlant(fmu_path=fmu_path) as plant:
        summary["meta"]["fmu"] = str(plant.fmu_path)
        summary["meta"]["fmu_guid"] = plant.guid
        for ns in (True, False):
            suffix = "" if ns else "_without_null_space"
            kinr = run_kinematic(model, case, ns)
            t0 = time.perf_counter()
            dynr = run_dynamic(case, plant, ns, model, kinr)
            wall = time.perf_counter() - t0
            runs[ns] = (kinr, dynr)
            for stage, r in (("kinematic", kinr), ("dynamic", dynr)):
                record_stage(summary[case], model, stage, r, ns)
            if ns:
                sim_time = float(dynr["t"][-1] - dynr["t"][0])
                summary["meta"]["realtime_factor"] = round(sim_time / wall, 2)
                summary["meta"]["loop_wall_time_s"] = round(wall, 3)
            log(
                f"[{time.perf_counter() - t_start:5.1f} s] {case:6s} {'with' if ns else 'without'} "
                f"null space: kinematic {summary[case]['kinematic']['max_position_error_m' + suffix]:.1e} m, "
                f"FMU {summary[case]['dynamic']['max_position_error_m' + suffix]:.1e} m"
            )
    if figures:
        kinr, dynr = runs[True]
        figs.case_figures(model, case, kinr, dynr, out, prefix="fmu_")
    summary["meta"]["wall_time_s"] = round(time.perf_counter() - t_start, 2)
    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    log(f"wrote {out / 'summary.json'} (real-time factor of the closed loop {summary['meta']['realtime_factor']:.1f})")
    return {
        "max_position_error_m": summary[case]["dynamic"]["max_position_error_m"],
        "realtime_factor": summary["meta"]["realtime_factor"],
        "out": str(out),
    }
