"""The FMU of the dynamics, ``Cobot7Dynamics`` (FMI 2.0, Co-Simulation and Model Exchange).

One Python table of variables (:func:`variables`, in :mod:`.fmu_variables`) generates both
``config.h`` (here: the enum of value references, the start values and the link parameters the C
code reads) and ``modelDescription.xml`` (:mod:`.fmu_xml`); every number comes from the model file
through :class:`Model` (``Model.c_params()``, ``payload_*``, ``damping``, ``gravity``) or from the
SPEC's Case 2 start configuration (``motion.cases.SPEC_START_Q_DEG["line"]``), never typed again.
The generated files are written only into the build directory (nothing generated is committed, so
nothing can drift); ``tests/export/test_fmu.py`` checks that config.h and the XML agree, and that
``fmu/README.md``'s table of variables is :func:`variables_markdown`.

:func:`build_fmu` compiles ``fmu/src`` (the model-agnostic FMI wrapper), ``fmu/Cobot7Dynamics/model.c``
and the dynamics core ``cobot7_env/csrc/c7dyn.c`` (with ``c7geom.h``, the orientation formulas
shared with the Python extension) into shared libraries that need only the C library, this
machine's with the system C compiler or every platform's with zig (:mod:`.fmu_binaries`), and
zips them with ``sources/`` (so ``fmpy compile`` or another platform can rebuild it). Commands:
``cobot7 fmu build [--out PATH] [--platforms native|all|NAME...]``, ``cobot7 fmu generate --out
DIR`` and ``cobot7 cosim --case line|circle [--out DIR]``.

Where the sources are: ``fmu/`` of a checkout (an editable install), or the wheel's copy of it, the
data package ``cobot7_env/_fmu/`` (pyproject maps ``cobot7_env._fmu`` to ``fmu``): :data:`FMU_DIR`.
Where an FMU goes: :func:`build_fmu` writes to the path it is given; an FMU built because none was
given (:func:`ensure_fmu` without a path: ``cobot7 cosim`` without ``--fmu``, ``FmuPlant()``) lives
in the user's cache, ``$XDG_CACHE_HOME/cobot7`` (else ``~/.cache/cobot7``), at
``fmu/<guid>/Cobot7Dynamics.fmu`` (:func:`cached_fmu_path`), so nothing is written into the
installation and a changed model or source gets a new file.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Sequence

import numpy as np

from ..atomic import atomic_path, write_text
from ..errors import Cobot7ValueError, FmuBuildError
from ..model.params import N_JOINTS, Model
from .fmu_binaries import (PLATFORMS, build_binaries, compile_native, find_c_compiler,
                           fmi_headers_dir, resolve_platforms, zig_command)
from .fmu_variables import (DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, MAX_SUBSTEPS, MODEL_IDENTIFIER,
                            RUNAWAY_Q, RUNAWAY_QD, STEP_SIZE_MAX, STEP_SIZE_MIN, UNITS, Variable,
                            fmi3_elements_by_vr, fmt_num, variables, variables_markdown)
from .fmu_xml import build_description, model_description
from .fmu_xml3 import model_description as model_description_3

__all__ = ["DEFAULT_STEP_SIZE", "DEFAULT_STOP_TIME", "MODEL_IDENTIFIER", "UNITS",
           "C_SOURCES", "C_SOURCES_3", "C_HEADERS", "FMI_VERSIONS", "c_sources", "FmuBuildError", "Variable", "variables",
           "variables_markdown", "generate", "write_generated", "build_description_xml",
           "fmi_headers_dir", "find_c_compiler", "compile_shared_library", "write_sources",
           "build_fmu", "fmu_guid", "PLATFORMS", "ensure_fmu", "cache_dir", "cached_fmu_path", "FMU_DIR"]

PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: The checkout's root (in a wheel install: site-packages, where nothing of cobot7's lies).
ROOT = PACKAGE_DIR.parent
#: The FMU's hand-written sources: the wheel's package data, else the checkout's fmu/.
FMU_DIR = PACKAGE_DIR / "_fmu" if (PACKAGE_DIR / "_fmu").is_dir() else ROOT / "fmu"
SRC_DIR = FMU_DIR / "src"
MODEL_DIR = FMU_DIR / MODEL_IDENTIFIER
CORE_DIR = PACKAGE_DIR / "csrc"
FMU_NAME = f"{MODEL_IDENTIFIER}.fmu"

#: The C files of sources/, in compile order: the wrapper, the model, the dynamics core.
COMMON_SOURCES = ("instance.c", "state.c", "solver.c", "model.c", "c7dyn.c", "c7deriv.c")
#: The C files of sources/ per FMI version, in compile order: the FMI wrapper, the shared
#: model-agnostic parts, the model, the dynamics core and its exact derivatives.
C_SOURCES = ("fmi2Functions.c",) + COMMON_SOURCES
C_SOURCES_3 = ("fmi3Functions.c",) + COMMON_SOURCES
FMI_VERSIONS = (2, 3)
#: c7geom.h: the orientation formulas model.c shares with the Python extension.
C_HEADERS = ("model.h", "api.h", "c7dyn.h", "c7deriv.h", "c7geom.h", "config.h")


# --- rendering -------------------------------------------------------------------------------

def _link_params(model: Model) -> np.ndarray:
    """The C core's parameter vector of the model file, payload not merged (the FMU merges its
    payload parameters into link 7 itself)."""
    return model.replace(payload_mass=0.0, payload_offset=np.zeros(3)).c_params()


def c_sources(fmi_version: int = 2) -> tuple[str, ...]:
    """The C files of sources/ of the FMI ``fmi_version`` (2 or 3) FMU."""
    if fmi_version not in FMI_VERSIONS:
        raise Cobot7ValueError(f"fmi_version = {fmi_version!r}: expected 2 or 3")
    return C_SOURCES if fmi_version == 2 else C_SOURCES_3


def _source_files(fmi_version: int = 2) -> list[Path]:
    """The hand-written files of sources/: the version's C sources and C_HEADERS but config.h,
    each found in exactly one of fmu/src, fmu/Cobot7Dynamics and cobot7_env/csrc."""
    files, problems = [], []
    for name in c_sources(fmi_version) + C_HEADERS:
        if name == "config.h":
            continue  # generated
        found = [d / name for d in (SRC_DIR, MODEL_DIR, CORE_DIR) if (d / name).is_file()]
        if len(found) != 1:
            problems.append(f"{name} ({'missing' if not found else 'in several folders'})")
        files += found[:1]
    if problems:
        raise FmuBuildError(f"FMU source files: {', '.join(problems)} in {SRC_DIR}, {MODEL_DIR}, "
                            f"{CORE_DIR}")
    return files


def _source_digest(fmi_version: int = 2) -> str:
    """Hash of the hand-written C sources; part of the GUID, so a changed binary gets a new one."""
    h = hashlib.sha256()
    for path in _source_files(fmi_version):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _c_initializer(items: list[str]) -> str:
    """The body of a C array initializer macro, six items a line."""
    rows = [", ".join(items[k:k + 6]) for k in range(0, len(items), 6)]
    return " \\\n    " + ", \\\n    ".join(rows) + " \\\n"


def _config_defines(guid: str, n_params: int) -> list[str]:
    return ["/* GENERATED by cobot7_env/export/fmu.py from cobot7_env/data/cobot7.toml: do not "
            "edit. */",
            "#ifndef CONFIG_H",
            "#define CONFIG_H",
            "",
            f"#define MODEL_IDENTIFIER {MODEL_IDENTIFIER}",
            f'#define INSTANTIATION_TOKEN "{guid}"',
            "#define CO_SIMULATION",
            "#define MODEL_EXCHANGE",
            "",
            f"#define NX {2 * N_JOINTS}   /* continuous states q[1..7], qd[1..7] */",
            "#define NZ 0    /* event indicators */",
            f"#define DEFAULT_STEP_SIZE {fmt_num(DEFAULT_STEP_SIZE)}",
            f"#define STEP_SIZE_MIN {fmt_num(STEP_SIZE_MIN)}   /* s, range of step_size */",
            f"#define STEP_SIZE_MAX {fmt_num(STEP_SIZE_MAX)}",
            f"#define MAX_SUBSTEPS {MAX_SUBSTEPS}   /* RK4 steps in one fmi2DoStep */",
            f"#define RUNAWAY_Q {fmt_num(RUNAWAY_Q)}   /* rad: |q| beyond it = diverged */",
            f"#define RUNAWAY_QD {fmt_num(RUNAWAY_QD)}   /* rad/s: |qd| beyond it = diverged */",
            f"#define N_C7_PARAMS {n_params}",
            ""]


def _config_types(vs: list[Variable]) -> list[str]:
    """The enum of value references and the ModelData struct (one field per group)."""
    lines = ["typedef enum {"]
    lines += [f"    vr_{v.c_name} = {v.vr},   /* {v.name} */" for v in vs]
    lines += [f"    N_VALUE_REFERENCES = {len(vs)}", "} ValueReference;", "",
              "/* Every variable of one instance (ModelData of Reference-FMUs). */",
              "typedef struct {"]
    groups: dict[str, tuple[int, str]] = {}
    for v in vs:
        if not v.group or (v.derivative_of is not None and v.group != "qdd"):
            continue  # time is comp->s.time; der(q) is stored as qd
        n, unit = groups.get(v.group, (0, v.unit))
        groups[v.group] = (n + 1, unit if v.unit in unit.split(", ") else f"{unit}, {v.unit}")
    for g, (n, unit) in groups.items():
        decl = f"{g}[{n}]" if n > 1 or g in ("q", "qd", "qdd", "tau", "ee", "q0", "qd0") else g
        lines.append(f"    double {decl};   /* {unit} */")
    lines += ["    double p[N_C7_PARAMS];   /* derived: c7dyn.h parameter vector with gravity, "
              "damping and payload applied */",
              "    int derivativesValid;    /* qdd belongs to the current q, qd, tau, p */",
              "} ModelData;", ""]
    return lines


def _config_tables(vs: list[Variable], p: np.ndarray) -> list[str]:
    """Start values and names by value reference, and the link parameters."""
    starts = [fmt_num(v.start if v.start is not None else 0.0) for v in vs]
    return ["/* Start values indexed by value reference (0.0 where a variable has none). */",
            "#define START_VALUES_BY_VR {" + _c_initializer(starts) + "}",
            "",
            "/* Variable names indexed by value reference (for messages). */",
            "#define VARIABLE_NAMES_BY_VR {" + _c_initializer([f'"{v.name}"' for v in vs]) + "}",
            "",
            "/* FMI 3.0: the number of elements of the variable whose first element has this "
            "scalar value reference (0: an inner element of an array). */",
            "#define FMI3_ELEMENTS_BY_VR {" + _c_initializer([str(n) for n in
                                                              fmi3_elements_by_vr()]) + "}",
            "",
            "/* Model.c_params() of the model file with the payload not merged (c7dyn.h "
            "layout). */",
            "#define START_LINK_PARAMS {" + _c_initializer([fmt_num(x) for x in p]) + "}",
            "", "#endif /* CONFIG_H */", ""]


def _config_h(model: Model, guid: str) -> str:
    """config.h: what model.c reads. The pitch tolerance is not here: model.c takes it from
    c7geom.h, the one C copy."""
    vs, p = variables(model), _link_params(model)
    return "\n".join(_config_defines(guid, p.size) + _config_types(vs) + _config_tables(vs, p))


def _description(model: Model, token: str, fmi_version: int) -> str:
    if fmi_version == 3:
        return model_description_3(model, token)
    return model_description(model, token, C_SOURCES)


def _guid(model: Model, fmi_version: int = 2) -> str:
    """A hash of the XML (without the GUID), the model's link parameters and the C sources: any
    change to the model, the code or the FMI version gives a new GUID (FMI 3.0: the
    instantiation token)."""
    h = hashlib.sha256()
    h.update(_description(model, "{00000000-0000-0000-0000-000000000000}", fmi_version).encode())
    h.update(_link_params(model).tobytes())
    h.update(_source_digest(fmi_version).encode())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def generate(model: Model | None = None, fmi_version: int = 2) -> dict[str, str]:
    """The generated files: ``{"config.h": ..., "modelDescription.xml": ...}`` (see :func:`_guid`)."""
    model = model if model is not None else Model.default()
    guid = _guid(model, fmi_version)
    return {"config.h": _config_h(model, guid),
            "modelDescription.xml": _description(model, guid, fmi_version)}


def build_description_xml(fmi_version: int = 2) -> str:
    """sources/buildDescription.xml (FMI 3.0 form of the source list)."""
    return build_description(c_sources(fmi_version))


def write_generated(out_dir: str | os.PathLike, model: Model | None = None,
                    fmi_version: int = 2) -> list[Path]:
    """Write config.h and modelDescription.xml into ``out_dir`` (for inspection)."""
    out_dir = Path(out_dir)
    return [write_text(out_dir / name, text, encoding="ascii")
            for name, text in generate(model, fmi_version).items()]


# --- building --------------------------------------------------------------------------------

def compile_shared_library(sources_dir: Path, out_lib: Path, cc: str | None = None) -> None:
    """Compile sources_dir's C_SOURCES into ``out_lib`` with the system compiler
    (:func:`.fmu_binaries.compile_native`)."""
    compile_native(sources_dir, C_SOURCES, out_lib, cc)


def write_sources(dest: Path, model: Model | None = None, fmi_version: int = 2) -> dict[str, str]:
    """Populate ``dest`` (the FMU's sources/): the C files, config.h and buildDescription.xml.
    Returns the generated files."""
    generated = generate(model, fmi_version)
    dest.mkdir(parents=True, exist_ok=True)
    for path in _source_files(fmi_version):
        text = path.read_text(encoding="ascii")
        (dest / path.name).write_text(text, encoding="ascii")
    (dest / "config.h").write_text(generated["config.h"], encoding="ascii")
    (dest / "buildDescription.xml").write_text(build_description_xml(fmi_version),
                                               encoding="ascii")
    return generated


def _zip_dir(src: Path, out_zip: Path) -> None:
    """Zip ``src`` with sorted names and a fixed timestamp (reproducible archives)."""
    with zipfile.ZipFile(out_zip, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in src.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(src).as_posix(), date_time=(2024, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())


def build_fmu(out: str | os.PathLike | None = None, model: Model | None = None,
              platforms: str | Sequence[str] = "native", fmi_version: int = 2) -> Path:
    """Generate, compile and zip the FMU; returns its path (default :func:`cached_fmu_path`).

    The archive holds modelDescription.xml, ``binaries/<platform>/Cobot7Dynamics.<so|dll|dylib>``
    for each of ``platforms`` and sources/ (all C files, config.h, buildDescription.xml).
    ``platforms``: ``"native"`` (this machine's binary, the system C compiler), ``"all"`` or names
    of :data:`.fmu_binaries.PLATFORMS` (every one with zig, the cross extra; see
    :mod:`.fmu_binaries`). ``fmi_version`` 3 builds the FMI 3.0 FMU of the same model (arrays,
    directional and adjoint derivatives; FMI 3.0's binaries folders). It is written to a
    temporary file beside ``out`` and renamed, so a reader never sees a half-written FMU.

    Raises:
        Cobot7ValueError: ``platforms`` names no known platform (before anything is built).
        FmuBuildError: no C compiler, no FMI headers, or the compiler failed (its stderr).
        MissingExtraError: a cross build without the cross extra.
    """
    chosen = resolve_platforms(platforms)
    sources = c_sources(fmi_version)
    model = model if model is not None else Model.default()
    out = Path(out) if out is not None else cached_fmu_path(model)
    cc = find_c_compiler() if chosen == ("native",) else None
    if cc is None:
        zig_command()  # a missing extra is reported before anything is generated
    with tempfile.TemporaryDirectory(prefix="cobot7_fmu_") as tmp:
        root = Path(tmp) / "fmu"
        generated = write_sources(root / "sources", model, fmi_version)
        (root / "modelDescription.xml").write_text(generated["modelDescription.xml"],
                                                   encoding="ascii")
        build_binaries(root / "sources", sources, root / "binaries", chosen, MODEL_IDENTIFIER,
                       cc, fmi_version)
        with atomic_path(out) as tmp_zip:
            _zip_dir(root, tmp_zip)
    return out


def fmu_guid(path: str | os.PathLike) -> str:
    """The GUID in an FMU archive's modelDescription.xml (read by FMPy, not validated: the GUID is
    all that is needed here).

    Raises:
        FmuBuildError: ``path`` is not a zip, has no modelDescription.xml, its XML is malformed or
            has no GUID.
    """
    from fmpy import read_model_description
    from lxml.etree import XMLSyntaxError  # FMPy parses with lxml (one of its dependencies)

    try:
        guid = read_model_description(str(path), validate=False).guid
    except (zipfile.BadZipFile, KeyError, XMLSyntaxError) as exc:
        raise FmuBuildError(f"{path}: not a readable FMU ({type(exc).__name__}: {exc})") from exc
    if not guid:
        raise FmuBuildError(f"{path}: no guid in modelDescription.xml")
    return guid


def cache_dir() -> Path:
    """cobot7's folder in the user's cache: ``$XDG_CACHE_HOME/cobot7``, else ``~/.cache/cobot7``
    (a relative XDG_CACHE_HOME is ignored, as the XDG spec says)."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "cobot7"


def cached_fmu_path(model: Model | None = None) -> Path:
    """Where the FMU of ``model`` (default: the model file's) is cached:
    ``<cache_dir()>/fmu/<guid>/Cobot7Dynamics.fmu``, the GUID without its braces. The GUID hashes
    the model and the C sources, so a file there is never stale."""
    model = model if model is not None else Model.default()
    return cache_dir() / "fmu" / _guid(model).strip("{}") / FMU_NAME


def ensure_fmu(path: str | os.PathLike | None = None, model: Model | None = None) -> Path:
    """``path`` (default :func:`cached_fmu_path`), (re)built when missing or when its GUID is not
    the one the current model and sources generate (stale). The build is atomic (a temporary file
    renamed over ``path``): processes building the same FMU at once each see a whole one.

    A file at ``path`` that :func:`fmu_guid` cannot read (FmuBuildError: a truncated or corrupt
    archive, e.g. from an interrupted copy) is deliberately treated as stale and rebuilt in
    place; anything else it raises (e.g. an unreadable file, OSError) propagates.
    """
    model = model if model is not None else Model.default()
    path = Path(path) if path is not None else cached_fmu_path(model)
    if path.is_file():
        try:
            if fmu_guid(path) == _guid(model):
                return path
        except FmuBuildError:
            pass  # unreadable: rebuilt below, as documented
    return build_fmu(path, model)
