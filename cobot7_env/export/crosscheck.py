"""``cobot7 fmu crosscheck --out DIR [--platforms native|all|NAME...]``: the FMUs of cobot7 in the
layout of the FMI cross-check repository (https://github.com/modelica/fmi-cross-check), as an
exporting tool publishes them, with the importer-side results of FMPy (issue 29 item 3;
docs/modelica.md)::

    DIR/fmus/<2.0|3.0>/<cs|me>/<platform>/cobot7_env/<version>/<model>/
        <model>.fmu, _in.csv, _ref.csv, _ref.opt, ReadMe.txt
    DIR/results/<2.0|3.0>/<cs|me>/<platform>/FMPy/<fmpy version>/cobot7_env/<version>/<model>/
        <model>_out.csv, ReadMe.txt, passed (only when the result is within the reference's
        band: FMPy's ``validate_result``)

``<model>`` is Cobot7Dynamics (Co-Simulation and Model Exchange) and Cobot7Controller
(Co-Simulation only: it is a sampled controller), each in FMI 2.0 and 3.0. ``<platform>`` is the
version's own name of it: FMI 2.0's binaries folder (linux64, win64, darwin64, aarch64-linux), FMI
3.0's (x86_64-linux, x86_64-windows, x86_64-darwin and aarch64-darwin for the two slices of the
universal macOS binary, aarch64-linux). Every built platform gets its folders, each with the one
FMU that holds all of them; FMPy simulates this machine's platform only (the others:
tests/export/test_crosscheck_platforms.py, through Wine and qemu; macOS is not run here). Each
FMU's ``documentation/`` holds the same _in.csv, _ref.csv, _ref.opt, a ReadMe and an index.html,
as the FMI project's reference FMUs ship theirs.

The reference results do not come from the FMU nor from the C core it is compiled from: they
are the numpy reference model of :mod:`cobot7_env.model.dynamics` (``mass_matrix_ref``,
``rnea_ref``, ``gravity_ref``: the paper's eqs. 21-23 written literally) under the inputs of
``_in.csv`` (see :mod:`.crosscheck_models`). Every input is constant, so that a Co-Simulation's
held input and a Model Exchange importer's interpolated one are the same signal.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .._version import __version__
from ..atomic import atomic_path, check_out_dir, write_text
from ..errors import Cobot7ValueError
from ..model.params import Model
from .crosscheck_models import MODELS, OUTPUT_INTERVAL, REL_TOL, STEP_SIZE, CrossModel, fmi3_names
from .crosscheck_models import reference as cached_reference

__all__ = ["TOOL", "reference_files", "platform_folders", "write_fmus", "simulate", "write_results", "crosscheck"]

TOOL = "cobot7_env"


def _csv(names: Iterable[str], rows: np.ndarray) -> str:
    """A cross-check CSV: a header of quoted names, time first, one row per sample."""
    header = ",".join(f'"{n}"' for n in ["time", *names])
    return "\n".join([header, *(",".join(repr(float(x)) for x in row) for row in rows)]) + "\n"


def _readme(cm: CrossModel, interfaces: str) -> str:
    return (
        f"{cm.name} ({interfaces}): {cm.what}, exported by cobot7_env {__version__} "
        "(`cobot7 fmu crosscheck`).\n"
        f"Inputs (constant): {cm.inputs_text}. Outputs compared: {cm.outputs_text}.\n"
        f"The reference is {cm.reference_text}, not the FMU.\n"
    )


def _index_html(cm: CrossModel, files: list[str]) -> str:
    links = "".join(f'<li><a href="{f}">{f}</a></li>' for f in files)
    return (
        f'<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>{cm.name}</title></head><body>'
        f"<h1>{cm.name}</h1><p>{cm.what}, exported by cobot7_env {__version__}.</p>"
        f"<p>Cross-check files (the fmi-cross-check layout):</p><ul>{links}</ul></body></html>\n"
    )


def reference_files(cm: CrossModel, model: Model) -> dict[str, str]:
    """The cross-check files of ``cm`` for ``model`` by name: _in.csv, _ref.csv, _ref.opt and a
    ReadMe.txt of every interface it provides (an FMU's documentation/ also gets index.html)."""
    inputs, reference = cached_reference(cm, model)
    stop = float(reference[-1, 0])
    interfaces = " and ".join("Co-Simulation" if k == "cs" else "Model Exchange" for k in cm.kinds)
    return {
        f"{cm.name}_in.csv": _csv(cm.inputs, np.column_stack([[0.0, stop], np.tile(inputs, (2, 1))])),
        f"{cm.name}_ref.csv": _csv(cm.outputs, reference),
        f"{cm.name}_ref.opt": f"StartTime,0.0\nStopTime,{stop!r}\nStepSize,{STEP_SIZE!r}\nRelTol,{REL_TOL!r}\n",
        "ReadMe.txt": _readme(cm, interfaces),
    }


def documentation(cm: CrossModel, files: dict[str, str]) -> dict[str, str]:
    """The files of the FMU's documentation/: ``files`` (:func:`reference_files`) and an
    index.html (FMI's entry point of that folder) linking them."""
    return files | {"index.html": _index_html(cm, sorted(files))}


def platform_folders(version: str, platforms: tuple[str, ...]) -> list[str]:
    """The cross-check platform folders of built ``platforms`` (:func:`.fmu_binaries.resolve_platforms`'s
    answer) in FMI ``version``'s naming."""
    from .fmu_binaries import PLATFORMS, native_fmi3_folder, native_platform

    if platforms == ("native",):
        return [native_platform().name if version == "2.0" else native_fmi3_folder()]
    return [f for p in platforms for f in ((p,) if version == "2.0" else PLATFORMS[p].fmi3)]


def write_fmus(
    out: Path, cm: CrossModel, fmus: dict[str, Path], platforms: tuple[str, ...], files: dict[str, str]
) -> list[Path]:
    """Write the fmus/ tree of ``cm`` for ``fmus`` ({"2.0": path, "3.0": path}, each an FMU of
    every interface of ``cm`` with the binaries of ``platforms``) and its ``files``
    (:func:`reference_files`); returns the model folders."""
    written = []
    for version, fmu in fmus.items():
        for kind in cm.kinds:
            interface = "Co-Simulation" if kind == "cs" else "Model Exchange"
            for platform in platform_folders(version, platforms):
                folder = out / "fmus" / version / kind / platform / TOOL / __version__ / cm.name
                folder.mkdir(parents=True, exist_ok=True)
                with atomic_path(folder / f"{cm.name}.fmu") as tmp:
                    shutil.copyfile(fmu, tmp)
                for name, text in (files | {"ReadMe.txt": _readme(cm, f"FMI {version}, {interface}")}).items():
                    write_text(folder / name, text)
                written.append(folder)
    return written


def _model_of(folder: Path) -> CrossModel:
    version, kind, name = folder.parts[-6], folder.parts[-5], folder.name
    cm = MODELS.get(name)
    if version not in ("2.0", "3.0") or cm is None or kind not in cm.kinds:
        raise Cobot7ValueError(
            f"folder: {folder} is not a cross-check model folder (fmus/<2.0|3.0>/<cs|me>/<platform>/"
            f"{TOOL}/<version>/<{'|'.join(MODELS)}>)"
        )
    return cm


def simulate(folder: Path) -> np.ndarray:
    """FMPy's result of the FMU in a fmus/ model folder under its _in.csv and _ref.opt: time and
    the outputs of _ref.csv on the output grid (FMI 3.0: its arrays as those scalars)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv, read_ref_opt_file

    cm = _model_of(folder)
    version, kind = folder.parts[-6], folder.parts[-5]
    opt = read_ref_opt_file(str(folder / f"{cm.name}_ref.opt"))
    signals = read_csv(str(folder / f"{cm.name}_in.csv"))
    outputs = list(cm.outputs)
    if version == "3.0":  # FMI 3.0: arrays in place of the indexed scalars
        arrays = fmi3_names(cm.inputs)
        dtype = [("time", np.float64)] + [(a, np.float64, (n,)) for a, n in arrays.items()]
        signals_3 = np.zeros(signals.size, dtype=dtype)
        signals_3["time"] = signals["time"]
        for a, n in arrays.items():
            signals_3[a] = np.column_stack([signals[f"{a}[{i + 1}]"] for i in range(n)])
        signals, outputs = signals_3, list(fmi3_names(cm.outputs))
    extra = dict(solver="CVode", relative_tolerance=opt["RelTol"]) if kind == "me" else {}
    result = simulate_fmu(
        str(folder / f"{cm.name}.fmu"),
        fmi_type="CoSimulation" if kind == "cs" else "ModelExchange",
        start_time=opt["StartTime"],
        stop_time=opt["StopTime"],
        step_size=opt["StepSize"],
        output_interval=OUTPUT_INTERVAL,
        record_events=False,
        input=signals,
        output=outputs,
        **extra,
    )
    columns = [result[n].reshape(len(result), -1) for n in outputs]
    return np.column_stack([result["time"], *columns])


def write_results(out: Path, folders: list[Path]) -> dict[Path, str | None]:
    """The results/ tree: FMPy's result of each fmus/ folder, and ``passed`` where FMPy's
    ``validate_result`` finds no problem; returns each result folder's problem (None: passed)."""
    import fmpy
    from fmpy.cross_check import validate_result
    from fmpy.util import read_csv

    problems: dict[Path, str | None] = {}
    for folder in folders:
        cm = _model_of(folder)
        version, kind, platform = folder.parts[-6], folder.parts[-5], folder.parts[-4]
        target = out / "results" / version / kind / platform / "FMPy" / fmpy.__version__ / TOOL / __version__
        target = target / cm.name
        target.mkdir(parents=True, exist_ok=True)
        res = write_text(target / f"{cm.name}_out.csv", _csv(cm.outputs, simulate(folder)))
        reference = read_csv(str(folder / f"{cm.name}_ref.csv"))
        problem = validate_result(
            result=read_csv(str(res)), reference=reference, t_start=0.0, t_stop=float(reference["time"][-1])
        )
        write_text(
            target / "ReadMe.txt",
            f"Simulated with FMPy {fmpy.__version__} ({'CVode' if kind == 'me' else 'the FMU'}'s solver) "
            "by `cobot7 fmu crosscheck`.\n",
        )
        if problem is None:
            write_text(target / "passed", "")
        problems[target] = problem
    return problems


def native_folders(folders: list[Path]) -> list[Path]:
    """The folders of ``folders`` of this machine's platform (the ones FMPy can simulate here)."""
    from .fmu_binaries import native_fmi3_folder, native_platform

    return [f for f in folders if f.parts[-4] in (native_platform().name, native_fmi3_folder())]


def crosscheck(
    out: str | Path, model: Model | None = None, platforms: str | Iterable[str] = "native"
) -> dict[Path, str | None]:
    """Build every FMU of :data:`MODELS` (FMI 2.0 and 3.0, the binaries of ``platforms``, the
    cross-check files in documentation/) and write ``out`` in the cross-check layout with FMPy's
    results of this machine's platform; returns each result's problem (None: passed).

    Raises:
        Cobot7ValueError: ``platforms`` names no known platform (before anything is built).
        UnwritablePathError: ``out`` cannot be made or written (before anything is built).
    """
    from . import fmu as fmu_tools
    from .fmu_binaries import resolve_platforms

    chosen = resolve_platforms(platforms)
    model = model if model is not None else Model.default()
    out = check_out_dir(out, "--out")  # a file in the way or a read-only folder fails before the builds
    folders: list[Path] = []
    with tempfile.TemporaryDirectory(prefix="cobot7_crosscheck_") as tmp:
        for cm in MODELS.values():
            files = reference_files(cm, model)
            fmus = {
                f"{v}.0": fmu_tools.build_fmu(
                    Path(tmp) / cm.name / f"fmi{v}" / f"{cm.name}.fmu",
                    model=model,
                    platforms=chosen,
                    fmi_version=v,
                    spec=cm.spec,
                    documentation=documentation(cm, files),
                )
                for v in (2, 3)
            }
            folders += write_fmus(out, cm, fmus, chosen, files)
    return write_results(out, native_folders(folders))
