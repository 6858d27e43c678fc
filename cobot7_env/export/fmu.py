"""The FMU of the dynamics, ``Cobot7Dynamics`` (FMI 2.0 or 3.0, Co-Simulation and Model Exchange).

One Python table of variables (:func:`variables`, in :mod:`.fmu_variables`) generates both
``config.h`` (here: the enum of value references, the start values and the link parameters the C
code reads) and ``modelDescription.xml`` (:mod:`.fmu_xml`); every number comes from the model file
through :class:`Model` (``Model.c_params()``, ``payload_*``, ``damping``, ``gravity``) or from the
Case 2's start configuration (``motion.cases.SPEC_START_Q_DEG["line"]``, docs/model.md#cases),
never typed again.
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
import zlib
from collections.abc import Sequence
from pathlib import Path

from ..atomic import atomic_path, check_out_dir, check_out_file, write_target, write_text
from ..errors import Cobot7ValueError, FmuBuildError
from ..model.params import Model
from .build_cache import cache_dir
from .fmu_binaries import (
    PLATFORMS,
    build_binaries,
    compile_native,
    find_c_compiler,
    fmi_headers_dir,
    resolve_platforms,
    zig_command,
)
from .fmu_config import config_h, link_params
from .fmu_controller import CONTROLLER
from .fmu_spec import FmuSpec
from .fmu_variables import (
    DEFAULT_STEP_SIZE,
    DEFAULT_STOP_TIME,
    DYNAMICS,
    MODEL_IDENTIFIER,
    UNITS,
    Variable,
    variables,
    variables_markdown,
)
from .fmu_xml import build_description, model_description
from .fmu_xml3 import model_description as model_description_3

__all__ = [
    "DEFAULT_STEP_SIZE",
    "DEFAULT_STOP_TIME",
    "MODEL_IDENTIFIER",
    "UNITS",
    "DYNAMICS",
    "MODEL_DIR",
    "C_SOURCES",
    "C_SOURCES_3",
    "C_HEADERS",
    "FMI_VERSIONS",
    "c_sources",
    "FmuBuildError",
    "Variable",
    "variables",
    "variables_markdown",
    "generate",
    "write_generated",
    "build_description_xml",
    "fmi_headers_dir",
    "find_c_compiler",
    "compile_shared_library",
    "write_sources",
    "build_fmu",
    "fmu_guid",
    "PLATFORMS",
    "SPECS",
    "spec_of",
    "ensure_fmu",
    "cache_dir",
    "cached_fmu_path",
    "FMU_DIR",
]

PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: The checkout's root (in a wheel install: site-packages, where nothing of cobot7's lies).
ROOT = PACKAGE_DIR.parent
#: The FMU's hand-written sources: the wheel's package data, else the checkout's fmu/.
FMU_DIR = PACKAGE_DIR / "_fmu" if (PACKAGE_DIR / "_fmu").is_dir() else ROOT / "fmu"
SRC_DIR = FMU_DIR / "src"
CORE_DIR = PACKAGE_DIR / "csrc"
#: The dynamics FMU's model folder (each FMU's is FMU_DIR / its identifier).
MODEL_DIR = FMU_DIR / DYNAMICS.identifier
#: The project's FMUs by the name ``cobot7 fmu build --model`` takes.
SPECS: dict[str, FmuSpec] = {"dynamics": DYNAMICS, "controller": CONTROLLER}
FMI_VERSIONS = (2, 3)

#: The C files and headers of the dynamics FMU's sources/ (FMI 2.0 and 3.0).
C_SOURCES = DYNAMICS.c_sources(2)
C_SOURCES_3 = DYNAMICS.c_sources(3)
C_HEADERS = DYNAMICS.c_headers


# --- rendering -------------------------------------------------------------------------------


def spec_of(name: str | FmuSpec) -> FmuSpec:
    """The spec of an FMU name of :data:`SPECS` (a spec passes through)."""
    if isinstance(name, FmuSpec):
        return name
    if name not in SPECS:
        raise Cobot7ValueError(f"model = {name!r}: expected one of {', '.join(SPECS)}")
    return SPECS[name]


def c_sources(fmi_version: int = 2, spec: str | FmuSpec = DYNAMICS) -> tuple[str, ...]:
    """The C files of sources/ of the FMI ``fmi_version`` (2 or 3) FMU of ``spec``."""
    spec = spec_of(spec)
    if fmi_version not in spec.fmi_versions:
        raise Cobot7ValueError(
            f"fmi_version = {fmi_version!r}: {spec.identifier} is built for "
            f"FMI {' or '.join(map(str, spec.fmi_versions))}"
        )
    return spec.c_sources(fmi_version)


def _source_files(fmi_version: int = 2, spec: FmuSpec = DYNAMICS) -> list[Path]:
    """The hand-written files of sources/: the C sources and headers but config.h, each found
    in exactly one of fmu/src, fmu/<identifier> and cobot7_env/csrc."""
    files, problems = [], []
    model_dir = FMU_DIR / spec.identifier
    for name in c_sources(fmi_version, spec) + spec.c_headers:
        if name == "config.h" or name in dict(spec.generated_sources):
            continue  # generated
        found = [d / name for d in (SRC_DIR, model_dir, CORE_DIR) if (d / name).is_file()]
        if len(found) != 1:
            problems.append(f"{name} ({'missing' if not found else 'in several folders'})")
        files += found[:1]
    if problems:
        raise FmuBuildError(f"FMU source files: {', '.join(problems)} in {SRC_DIR}, {model_dir}, {CORE_DIR}")
    return files


def _source_digest(fmi_version: int = 2, spec: FmuSpec = DYNAMICS) -> str:
    """Hash of the hand-written C sources; part of the GUID, so a changed binary gets a new one."""
    h = hashlib.sha256()
    for path in _source_files(fmi_version, spec):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    for name, text in spec.generated_sources:  # a policy FMU's network and references
        h.update(name.encode())
        h.update(text.encode())
    return h.hexdigest()


def _description(spec: FmuSpec, model: Model, token: str, fmi_version: int) -> str:
    if fmi_version == 3:
        return model_description_3(spec, model, token)
    return model_description(spec, model, token, spec.c_sources(2))


def _guid(model: Model, fmi_version: int = 2, spec: str | FmuSpec = DYNAMICS) -> str:
    """A hash of the XML and config.h (both without the GUID), the model's link parameters and the
    C sources: any change to the model, the code or the FMI version gives a new GUID (FMI 3.0: the
    instantiation token). config.h holds what no parameter shows, such as the controller's
    tau_max (the drives' motor limit in it): two models differing only there share no cache path."""
    spec = spec_of(spec)
    c_sources(fmi_version, spec)  # checks the version
    h, zero = hashlib.sha256(), "{00000000-0000-0000-0000-000000000000}"
    h.update(_description(spec, model, zero, fmi_version).encode())
    h.update(config_h(spec, model, zero).encode())
    h.update(link_params(model).tobytes())
    h.update(_source_digest(fmi_version, spec).encode())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def generate(model: Model | None = None, fmi_version: int = 2, spec: str | FmuSpec = DYNAMICS) -> dict[str, str]:
    """The generated files: ``{"config.h": ..., "modelDescription.xml": ...}`` (see :func:`_guid`)."""
    spec = spec_of(spec)
    model = model if model is not None else Model.default()
    guid = _guid(model, fmi_version, spec)
    return {
        "config.h": config_h(spec, model, guid),
        "modelDescription.xml": _description(spec, model, guid, fmi_version),
    }


def build_description_xml(fmi_version: int = 2, spec: str | FmuSpec = DYNAMICS) -> str:
    """sources/buildDescription.xml (FMI 3.0 form of the source list)."""
    spec = spec_of(spec)
    return build_description(spec, c_sources(fmi_version, spec))


def write_generated(
    out_dir: str | os.PathLike, model: Model | None = None, fmi_version: int = 2, spec: str | FmuSpec = DYNAMICS
) -> list[Path]:
    """Write config.h and modelDescription.xml into ``out_dir`` (for inspection)."""
    generated = generate(model, fmi_version, spec)
    out_dir = check_out_dir(out_dir)
    for name in generated:  # refuse a FIFO or folder in the way before either file is written
        write_target(out_dir / name)
    return [write_text(out_dir / name, text, encoding="ascii") for name, text in generated.items()]


# --- building --------------------------------------------------------------------------------


def compile_shared_library(sources_dir: Path, out_lib: Path, cc: str | None = None) -> None:
    """Compile sources_dir's C_SOURCES into ``out_lib`` with the system compiler
    (:func:`.fmu_binaries.compile_native`)."""
    compile_native(sources_dir, C_SOURCES, out_lib, cc)


def write_sources(
    dest: Path, model: Model | None = None, fmi_version: int = 2, spec: str | FmuSpec = DYNAMICS
) -> dict[str, str]:
    """Populate ``dest`` (the FMU's sources/): the C files, config.h and buildDescription.xml.
    Returns the generated files."""
    spec = spec_of(spec)
    generated = generate(model, fmi_version, spec)
    dest.mkdir(parents=True, exist_ok=True)
    for path in _source_files(fmi_version, spec):
        text = path.read_text(encoding="ascii")
        (dest / path.name).write_text(text, encoding="ascii")
    (dest / "config.h").write_text(generated["config.h"], encoding="ascii")
    for name, text in spec.generated_sources:
        (dest / name).write_text(text, encoding="ascii")
    (dest / "buildDescription.xml").write_text(build_description_xml(fmi_version, spec), encoding="ascii")
    return generated


def _zip_dir(src: Path, out_zip: Path) -> None:
    """Zip ``src`` with sorted names and a fixed timestamp (reproducible archives)."""
    with zipfile.ZipFile(out_zip, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in src.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(src).as_posix(), date_time=(2024, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())


def build_fmu(
    out: str | os.PathLike | None = None,
    model: Model | None = None,
    platforms: str | Sequence[str] = "native",
    fmi_version: int = 2,
    spec: str | FmuSpec = DYNAMICS,
    documentation: dict[str, str] | None = None,
) -> Path:
    """Generate, compile and zip the FMU; returns its path (default :func:`cached_fmu_path`).

    The archive holds modelDescription.xml, ``binaries/<platform>/Cobot7Dynamics.<so|dll|dylib>``
    for each of ``platforms`` and sources/ (all C files, config.h, buildDescription.xml).
    ``platforms``: ``"native"`` (this machine's binary, the system C compiler), ``"all"`` or names
    of :data:`.fmu_binaries.PLATFORMS` (every one with zig, the cross extra; see
    :mod:`.fmu_binaries`). ``fmi_version`` 3 builds the FMI 3.0 FMU of the same model (arrays,
    directional and adjoint derivatives; FMI 3.0's binaries folders). It is written to a
    temporary file beside ``out`` and renamed, so a reader never sees a half-written FMU.
    ``documentation`` (file name -> text) becomes the archive's ``documentation/`` folder (the
    cross-check files of :mod:`.crosscheck`).

    Raises:
        Cobot7ValueError: ``platforms`` names no known platform (before anything is built).
        FmuBuildError: no C compiler, no FMI headers, or the compiler failed (its stderr).
        MissingExtraError: a cross build without the cross extra.
    """
    chosen = resolve_platforms(platforms)
    spec = spec_of(spec)
    sources = c_sources(fmi_version, spec)
    model = model if model is not None else Model.default()
    out = Path(out) if out is not None else cached_fmu_path(model, spec)
    cc = find_c_compiler() if chosen == ("native",) else None
    if cc is None:
        zig_command()  # a missing extra is reported before anything is generated
    check_out_file(out)  # an unwritable or non-file --out fails before the build
    with tempfile.TemporaryDirectory(prefix="cobot7_fmu_") as tmp:
        root = Path(tmp) / "fmu"
        generated = write_sources(root / "sources", model, fmi_version, spec)
        (root / "modelDescription.xml").write_text(generated["modelDescription.xml"], encoding="ascii")
        build_binaries(root / "sources", sources, root / "binaries", chosen, spec.identifier, cc, fmi_version)
        for name, text in (documentation or {}).items():
            (root / "documentation").mkdir(exist_ok=True)
            (root / "documentation" / name).write_text(text, encoding="utf-8")
        with atomic_path(out) as tmp_zip:
            _zip_dir(root, tmp_zip)
    return out


def check_fmu_file(arg: str, path: str | os.PathLike, spec: str | FmuSpec = DYNAMICS, fmi_version: int = 2) -> Path:
    """``path`` if it is an FMI ``fmi_version`` FMU of ``spec`` (its modelDescription.xml's
    ``fmiVersion`` and ``modelName``, read without FMPy and before anything is instantiated); else
    a Cobot7ValueError naming ``arg``, the file, what it is and which FMU is needed."""
    from xml.etree import ElementTree

    spec = spec_of(spec)
    model = " --model controller" if spec is CONTROLLER else ""
    need = f"expected {spec.file_name}, the FMI {fmi_version}.0 FMU of {spec.identifier} (`cobot7 fmu build{model}`)"
    try:
        with zipfile.ZipFile(path) as zf:
            root = ElementTree.fromstring(zf.read("modelDescription.xml"))
    except (zipfile.BadZipFile, KeyError, ElementTree.ParseError, zlib.error) as exc:
        raise Cobot7ValueError(f"{arg} {path}: not a readable FMU ({type(exc).__name__}: {exc}); {need}") from None
    version, name = root.get("fmiVersion") or "?", root.get("modelName") or "?"
    if not version.startswith(f"{fmi_version}.") or name != spec.identifier:
        raise Cobot7ValueError(f"{arg} {path}: the FMI {version} FMU of {name}; {need}")
    return Path(path)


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


def cached_fmu_path(model: Model | None = None, spec: str | FmuSpec = DYNAMICS) -> Path:
    """Where the FMU of ``model`` (default: the model file's) is cached:
    ``<cache_dir()>/fmu/<guid>/Cobot7Dynamics.fmu``, the GUID without its braces. The GUID hashes
    the model and the C sources, so a file there is never stale."""
    model = model if model is not None else Model.default()
    spec = spec_of(spec)
    return cache_dir() / "fmu" / _guid(model, 2, spec).strip("{}") / spec.file_name


def ensure_fmu(
    path: str | os.PathLike | None = None, model: Model | None = None, spec: str | FmuSpec = DYNAMICS
) -> Path:
    """``path`` (default :func:`cached_fmu_path`), (re)built when missing or when its GUID is not
    the one the current model and sources generate (stale). The build is atomic (a temporary file
    renamed over ``path``): processes building the same FMU at once each see a whole one.

    A file at ``path`` that :func:`fmu_guid` cannot read (FmuBuildError: a truncated or corrupt
    archive, e.g. from an interrupted copy) is deliberately treated as stale and rebuilt in
    place; anything else it raises (e.g. an unreadable file, OSError) propagates.
    """
    model = model if model is not None else Model.default()
    path = Path(path) if path is not None else cached_fmu_path(model, spec)
    if path.is_file():
        try:
            if fmu_guid(path) == _guid(model, 2, spec):
                return path
        except FmuBuildError:
            pass  # unreadable: rebuilt below, as documented
    return build_fmu(path, model, spec=spec)
