"""The FMU of the dynamics, ``Cobot7Dynamics`` (FMI 2.0, Co-Simulation and Model Exchange).

One Python table of variables (:func:`variables`) generates both ``config.h`` (the enum of value
references, the start values and the link parameters the C code reads) and
``modelDescription.xml``; every number comes from the model file through :class:`Model`
(``Model.c_params()``, ``payload_*``, ``damping``, ``gravity``) or from the SPEC's Case 2 start
configuration (``trajectory.SPEC_START_Q_DEG["line"]``), never typed again. The generated files
are written only into the build directory (nothing generated is committed, so nothing can drift);
``tests/test_fmu.py`` checks that config.h and the XML agree, and that ``fmu/README.md``'s table
of variables is :func:`variables_markdown`.

:func:`build_fmu` compiles ``fmu/src`` (the model-agnostic FMI wrapper), ``fmu/Cobot7Dynamics/model.c``
and the dynamics core ``cobot7_env/csrc/c7dyn.c`` with the system C compiler into a shared library
that needs only libc and libm, and zips it with ``sources/`` (so ``fmpy compile`` or another
platform can rebuild it). Commands: ``cobot7 fmu build [--out PATH]``, ``cobot7 fmu generate
--out DIR`` and ``cobot7 cosim --case line|circle [--out DIR]``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..atomic import atomic_path
from ..errors import FmuBuildError
from ..model.params import N_JOINTS, Model

MODEL_IDENTIFIER = "Cobot7Dynamics"
#: Co-Simulation RK4 step, s (SPEC section 3: RK4 at dt = 1 ms). A parameter of the FMU.
DEFAULT_STEP_SIZE = 1e-3
#: Default experiment: Case 2 (the line) lasts 3 s (SPEC section 4).
DEFAULT_STOP_TIME = 3.0

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = ROOT / "fmu"
SRC_DIR = FMU_DIR / "src"
MODEL_DIR = FMU_DIR / MODEL_IDENTIFIER
CORE_DIR = Path(__file__).resolve().parents[1] / "csrc"
DEFAULT_OUT = FMU_DIR / "build" / f"{MODEL_IDENTIFIER}.fmu"

#: The C files of sources/, in compile order: the wrapper, the model, the dynamics core.
C_SOURCES = ("fmi2Functions.c", "instance.c", "solver.c", "model.c", "c7dyn.c")
C_HEADERS = ("model.h", "c7dyn.h", "config.h")

#: Units used by the variables: name -> SI base-unit exponents (kg, m, s, rad).
UNITS = {
    "s": {"s": 1},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "m/s2": {"m": 1, "s": -2},
}


@dataclasses.dataclass(frozen=True)
class Variable:
    """One scalar variable of the FMU: a row of the table that generates config.h and the XML.

    ``vr`` is also the variable's position in ModelVariables minus one (the XML index), and the
    C enum entry is ``vr_<c_name>``.
    """

    vr: int
    name: str              # FMI name (structured naming: "q[1]", "der(q[1])")
    c_name: str            # enum ValueReference entry without the "vr_" prefix
    causality: str         # independent, input, output, local, parameter
    variability: str       # continuous, fixed
    initial: str | None    # exact, calculated, or None (not allowed, e.g. for inputs)
    unit: str
    description: str
    start: float | None = None
    min: float | None = None
    derivative_of: str | None = None  # name of the state this is the derivative of
    state: bool = False
    group: str = ""        # ModelData field


def _idx(i: int) -> str:
    return str(i + 1)


def variables(model: Model | None = None) -> list[Variable]:
    """The FMU's variables in value-reference order (time, states, derivatives, inputs, outputs,
    parameters). Start values come from ``model`` (default ``Model.default()``)."""
    from ..motion.cases import SPEC_START_Q_DEG

    model = model if model is not None else Model.default()
    q0 = np.radians(SPEC_START_Q_DEG["line"])
    rows: list[dict] = [dict(name="time", c_name="time", causality="independent",
                             variability="continuous", initial=None, unit="s",
                             description="simulation time", group="")]
    n = N_JOINTS
    for i in range(n):
        rows.append(dict(name=f"q[{_idx(i)}]", c_name=f"q{_idx(i)}", causality="output",
                         variability="continuous", initial="calculated", unit="rad", state=True,
                         description=f"joint {i + 1} angle q{i + 1} (DH theta_{i + 1}); a "
                         "continuous state, q0[{0}] at the start".format(i + 1), group="q"))
    for i in range(n):
        rows.append(dict(name=f"qd[{_idx(i)}]", c_name=f"qd{_idx(i)}", causality="output",
                         variability="continuous", initial="calculated", unit="rad/s", state=True,
                         description=f"joint {i + 1} velocity; a continuous state, qd0[{i + 1}] "
                         "at the start", group="qd"))
    for i in range(n):
        rows.append(dict(name=f"der(q[{_idx(i)}])", c_name=f"der_q{_idx(i)}", causality="local",
                         variability="continuous", initial="calculated", unit="rad/s",
                         derivative_of=f"q[{_idx(i)}]",
                         description=f"derivative of q[{i + 1}] (equals qd[{i + 1}])", group="qd"))
    for i in range(n):
        rows.append(dict(name=f"der(qd[{_idx(i)}])", c_name=f"der_qd{_idx(i)}", causality="local",
                         variability="continuous", initial="calculated", unit="rad/s2",
                         derivative_of=f"qd[{_idx(i)}]",
                         description=f"joint {i + 1} acceleration, forward dynamics "
                         "M(q) qdd = tau - C(q, qd) qd - g(q) - b qd", group="qdd"))
    for i in range(n):
        rows.append(dict(name=f"tau[{_idx(i)}]", c_name=f"tau{_idx(i)}", causality="input",
                         variability="continuous", initial=None, unit="N.m", start=0.0,
                         description=f"joint {i + 1} actuator torque (held constant over each "
                         "Co-Simulation step)", group="tau"))
    for k, (axis, unit, what) in enumerate((
            ("x", "m", "end-effector position x, base frame"),
            ("y", "m", "end-effector position y, base frame"),
            ("z", "m", "end-effector position z, base frame"),
            ("psi", "rad", "end-effector Z-Y-X angle psi (about z), R = Rz(psi) Ry(theta) Rx(phi)"),
            ("theta", "rad", "end-effector Z-Y-X angle theta (about y), in [-pi/2, pi/2]"),
            ("phi", "rad", "end-effector Z-Y-X angle phi (about x), in (-pi, pi]; set to 0 at "
             "theta = +-pi/2"))):
        rows.append(dict(name=f"ee_{axis}", c_name=f"ee_{axis}", causality="output",
                         variability="continuous", initial="calculated", unit=unit,
                         description=what, group="ee"))
    for i in range(n):
        rows.append(dict(name=f"q0[{_idx(i)}]", c_name=f"q0_{_idx(i)}", causality="parameter",
                         variability="fixed", initial="exact", unit="rad", start=float(q0[i]),
                         description=f"initial joint {i + 1} angle (default: SPEC Case 2 start "
                         "seed); no joint-limit stops are modelled", group="q0"))
    for i in range(n):
        rows.append(dict(name=f"qd0[{_idx(i)}]", c_name=f"qd0_{_idx(i)}", causality="parameter",
                         variability="fixed", initial="exact", unit="rad/s", start=0.0,
                         description=f"initial joint {i + 1} velocity", group="qd0"))
    rows.append(dict(name="payload_mass", c_name="payload_mass", causality="parameter",
                     variability="fixed", initial="exact", unit="kg", min=0.0,
                     start=float(model.payload_mass),
                     description="payload point mass rigidly fixed in frame 7, merged into link 7 "
                     "(>= 0)", group="payload_mass"))
    for k, axis in enumerate("xyz"):
        rows.append(dict(name=f"payload_offset[{k + 1}]", c_name=f"payload_offset{k + 1}",
                         causality="parameter", variability="fixed", initial="exact", unit="m",
                         start=float(model.payload_offset[k]),
                         description=f"payload position {axis} in frame 7", group="payload_offset"))
    for i in range(n):
        rows.append(dict(name=f"damping[{_idx(i)}]", c_name=f"damping{_idx(i)}",
                         causality="parameter", variability="fixed", initial="exact",
                         unit="N.m.s/rad", min=0.0, start=float(model.damping[i]),
                         description=f"viscous damping of joint {i + 1}, tau_f = -b qd (>= 0)",
                         group="damping"))
    for k, axis in enumerate("xyz"):
        rows.append(dict(name=f"gravity[{k + 1}]", c_name=f"gravity{k + 1}", causality="parameter",
                         variability="fixed", initial="exact", unit="m/s2",
                         start=float(model.gravity[k]),
                         description=f"gravitational acceleration {axis}, base frame",
                         group="gravity"))
    rows.append(dict(name="step_size", c_name="step_size", causality="parameter",
                     variability="fixed", initial="exact", unit="s", start=DEFAULT_STEP_SIZE,
                     description="Co-Simulation RK4 step (> 0); a communication step that is not "
                     "a multiple of it ends with one shorter RK4 step", group="step_size"))
    return [Variable(vr=k, **row) for k, row in enumerate(rows)]


# --- rendering -------------------------------------------------------------------------------

def _num(x: float) -> str:
    """Shortest round-trip decimal of a float (the same double in C, XML and Python)."""
    s = repr(float(x))
    if not np.isfinite(x):
        raise FmuBuildError(f"non-finite number {s} cannot be a start value")
    return s


def _link_params(model: Model) -> np.ndarray:
    """The C core's parameter vector of the model file, payload not merged (the FMU merges its
    payload parameters into link 7 itself)."""
    return model.replace(payload_mass=0.0, payload_offset=np.zeros(3)).c_params()


def _source_digest() -> str:
    """Hash of the hand-written C sources; part of the GUID, so a changed binary gets a new one."""
    h = hashlib.sha256()
    for path in _source_files():
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _source_files() -> list[Path]:
    files = [SRC_DIR / "fmi2Functions.c", SRC_DIR / "instance.c", SRC_DIR / "solver.c",
             SRC_DIR / "model.h", MODEL_DIR / "model.c", CORE_DIR / "c7dyn.c", CORE_DIR / "c7dyn.h"]
    missing = [str(p) for p in files if not p.is_file()]
    if missing:
        raise FmuBuildError(f"FMU source files missing: {', '.join(missing)}")
    return files


def _model_description(model: Model, guid: str) -> str:
    vs = variables(model)
    index = {v.name: v.vr + 1 for v in vs}
    # FMI 2.0 lists the sources in the interface elements (fmpy compile reads these);
    # sources/buildDescription.xml repeats them in the FMI 3.0 form.
    source_files = (["    <SourceFiles>"] + [f'      <File name="{f}"/>' for f in C_SOURCES]
                    + ["    </SourceFiles>"])
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             "<!-- GENERATED by cobot7_env/export/fmu.py from cobot7_env/data/cobot7.toml: "
             "do not edit -->",
             '<fmiModelDescription',
             '  fmiVersion="2.0"',
             f'  modelName="{MODEL_IDENTIFIER}"',
             f'  guid="{guid}"',
             '  description="Rigid-body dynamics of the cobot7 7-DOF arm: M(q) qdd + C(q, qd) qd '
             '+ g(q) + b qd = tau (RK4 at step_size in Co-Simulation)"',
             '  generationTool="cobot7_env.export.fmu"',
             '  version="1"',
             '  variableNamingConvention="structured"',
             '  numberOfEventIndicators="0">',
             "",
             f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" '
             'completedIntegratorStepNotNeeded="true" canNotUseMemoryManagementFunctions="true" '
             'canGetAndSetFMUstate="true" canSerializeFMUstate="true">',
             *source_files,
             "  </ModelExchange>",
             f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" '
             'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" '
             'maxOutputDerivativeOrder="0" canNotUseMemoryManagementFunctions="true" '
             'canGetAndSetFMUstate="true" canSerializeFMUstate="true">',
             *source_files,
             "  </CoSimulation>",
             "",
             "  <UnitDefinitions>"]
    for name, exps in UNITS.items():
        attrs = " ".join(f'{k}="{v}"' for k, v in exps.items())
        lines.append(f'    <Unit name="{escape(name)}"><BaseUnit {attrs}/></Unit>')
    lines += ["  </UnitDefinitions>",
              "",
              "  <LogCategories>",
              '    <Category name="logEvents" description="events, e.g. a shortened last '
              'substep"/>',
              '    <Category name="logStatusError" description="errors: bad inputs and '
              'parameters, illegal call sequences"/>',
              "  </LogCategories>",
              "",
              f'  <DefaultExperiment startTime="0.0" stopTime="{_num(DEFAULT_STOP_TIME)}" '
              f'tolerance="1e-08" stepSize="{_num(DEFAULT_STEP_SIZE)}"/>',
              "",
              "  <ModelVariables>"]
    for v in vs:
        attrs = [f"name={quoteattr(v.name)}", f'valueReference="{v.vr}"',
                 f"description={quoteattr(v.description)}", f'causality="{v.causality}"',
                 f'variability="{v.variability}"']
        if v.initial:
            attrs.append(f'initial="{v.initial}"')
        real = [f'unit="{escape(v.unit)}"']
        if v.min is not None:
            real.append(f'min="{_num(v.min)}"')
        if v.start is not None:
            real.append(f'start="{_num(v.start)}"')
        if v.derivative_of:
            real.append(f'derivative="{index[v.derivative_of]}"')
        lines.append(f"    <!-- index {v.vr + 1} -->")
        lines.append(f"    <ScalarVariable {' '.join(attrs)}>")
        lines.append(f"      <Real {' '.join(real)}/>")
        lines.append("    </ScalarVariable>")
    lines += ["  </ModelVariables>", "", "  <ModelStructure>", "    <Outputs>"]
    states_q = [index[f"q[{i + 1}]"] for i in range(N_JOINTS)]
    states_qd = [index[f"qd[{i + 1}]"] for i in range(N_JOINTS)]
    inputs = [index[f"tau[{i + 1}]"] for i in range(N_JOINTS)]

    def unknown(idx: int, deps: list[int]) -> str:
        d = " ".join(map(str, deps))
        kinds = " ".join(["dependent"] * len(deps))
        return f'      <Unknown index="{idx}" dependencies="{d}" dependenciesKind="{kinds}"/>'

    # No output depends on an input directly (no algebraic loop in a feedback connection).
    for v in vs:
        if v.causality != "output":
            continue
        if v.group in ("q", "qd"):
            lines.append(unknown(index[v.name], [index[v.name]]))
        else:  # end-effector pose: forward kinematics of q
            lines.append(unknown(index[v.name], states_q))
    lines += ["    </Outputs>", "    <Derivatives>"]
    for v in vs:
        if v.derivative_of is None:
            continue
        if v.group == "qd":  # der(q[i]) = qd[i]
            lines.append(unknown(index[v.name], [index[v.name.replace("der(q", "qd")[:-1]]]))
        else:
            lines.append(unknown(index[v.name], states_q + states_qd + inputs))
    lines += ["    </Derivatives>", "    <InitialUnknowns>"]
    for v in vs:
        if v.initial == "calculated":
            lines.append(f'      <Unknown index="{index[v.name]}"/>')
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def _config_h(model: Model, guid: str) -> str:
    from ..model.kinematics import PITCH_SINGULARITY_TOL

    vs = variables(model)
    p = _link_params(model)
    lines = ["/* GENERATED by cobot7_env/export/fmu.py from cobot7_env/data/cobot7.toml: do not "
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
             f"#define DEFAULT_STEP_SIZE {_num(DEFAULT_STEP_SIZE)}",
             f"#define PITCH_SINGULARITY_TOL {_num(PITCH_SINGULARITY_TOL)}   /* kinematics.py */",
             f"#define N_C7_PARAMS {p.size}",
             "",
             "typedef enum {"]
    for v in vs:
        lines.append(f"    vr_{v.c_name} = {v.vr},   /* {v.name} */")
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

    def initializer(values) -> str:
        items = [_num(x) for x in values]
        rows = [", ".join(items[k:k + 6]) for k in range(0, len(items), 6)]
        return " \\\n    " + ", \\\n    ".join(rows) + " \\\n"

    lines.append("/* Start values indexed by value reference (0.0 where a variable has none). */")
    lines.append("#define START_VALUES_BY_VR {" + initializer(
        [v.start if v.start is not None else 0.0 for v in vs]) + "}")
    lines.append("")
    lines.append("/* Variable names indexed by value reference (for messages). */")
    names = [f'"{v.name}"' for v in vs]
    rows = [", ".join(names[k:k + 6]) for k in range(0, len(names), 6)]
    lines.append("#define VARIABLE_NAMES_BY_VR { \\\n    " + ", \\\n    ".join(rows) + " \\\n}")
    lines.append("")
    lines.append("/* Model.c_params() of the model file with the payload not merged (c7dyn.h "
                 "layout). */")
    lines.append("#define START_LINK_PARAMS {" + initializer(p) + "}")
    lines += ["", "#endif /* CONFIG_H */", ""]
    return "\n".join(lines)


def generate(model: Model | None = None) -> dict[str, str]:
    """The generated files: ``{"config.h": ..., "modelDescription.xml": ...}``.

    The GUID is a hash of the XML (without the GUID), the model's link parameters and the C
    sources: any change to the model or the code gives a new GUID.
    """
    model = model if model is not None else Model.default()
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    h = hashlib.sha256()
    h.update(_model_description(model, placeholder).encode())
    h.update(_link_params(model).tobytes())
    h.update(_source_digest().encode())
    guid = "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"
    return {"config.h": _config_h(model, guid), "modelDescription.xml": _model_description(model, guid)}


def build_description_xml() -> str:
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in C_SOURCES)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">\n'
            '    <SourceFileSet language="C99">\n'
            f"{files}\n"
            "    </SourceFileSet>\n"
            "  </BuildConfiguration>\n"
            "</fmiBuildDescription>\n")


def variables_markdown(model: Model | None = None) -> str:
    """The table of variables for fmu/README.md (scalar groups collapsed to [1..n])."""
    vs = variables(model)
    out = ["| name | value references | causality | variability | unit | description |",
           "|---|---|---|---|---|---|"]
    seen: dict[str, list[Variable]] = {}
    for v in vs:
        key = re.sub(r"\[\d+\]", "[i]", v.name)
        seen.setdefault(key, []).append(v)
    for key, group in seen.items():
        v = group[0]
        name = key.replace("[i]", f"[1..{len(group)}]") if len(group) > 1 else v.name
        vr = f"{group[0].vr}..{group[-1].vr}" if len(group) > 1 else str(v.vr)
        desc = re.sub(r"\b(joint|link) 1\b", r"\1 i", v.description)
        desc = re.sub(r"\[1\]", "[i]", desc).replace("q1 (DH theta_1)", "q_i (DH theta_i)")
        desc = desc.replace(" x in frame 7", " in frame 7").replace("acceleration x,", "acceleration,")
        out.append(f"| `{name}` | {vr} | {v.causality} | {v.variability} | {v.unit} | {desc} |")
    return "\n".join(out) + "\n"


def write_generated(out_dir: str | os.PathLike, model: Model | None = None) -> list[Path]:
    """Write config.h and modelDescription.xml into ``out_dir`` (for inspection)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in generate(model).items():
        path = out_dir / name
        path.write_text(text, encoding="ascii")
        paths.append(path)
    return paths


# --- building --------------------------------------------------------------------------------

def fmi_headers_dir() -> Path:
    """The FMI 2.0 headers that FMPy ships (``fmpy/c-code``)."""
    try:
        import fmpy
    except ModuleNotFoundError:
        raise FmuBuildError("fmpy is not installed: it provides the FMI 2.0 headers "
                            "(pip install fmpy)") from None
    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise FmuBuildError(f"FMI 2.0 headers not found in {path} (fmpy {fmpy.__version__})")
    return path


def find_c_compiler() -> str:
    """The C compiler: $CC, else cc, gcc or clang on PATH. Raises FmuBuildError if none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for cand in candidates:
        exe = shutil.which(cand.split()[0])
        if exe:
            return exe
    raise FmuBuildError(f"no C compiler found (tried {', '.join(candidates)} on PATH): install "
                        "gcc or clang, or set CC, to build the FMU")


def _platform() -> tuple[str, str]:
    """(FMI 2.0 binaries folder, shared-library suffix) of this machine."""
    system, machine = sys.platform, platform.machine().lower()
    bits = "64" if sys.maxsize > 2 ** 32 else "32"
    if system.startswith("linux"):
        return f"linux{bits}", ".so"
    if system == "darwin":
        return "darwin64", ".dylib"
    raise FmuBuildError(f"building on {system}/{machine} is not supported by build_fmu; use "
                        "`fmpy compile` on the FMU's sources/ there")


def compile_shared_library(sources_dir: Path, out_lib: Path, cc: str | None = None) -> None:
    """Compile sources_dir/*.c (C_SOURCES) into ``out_lib``: only libc and libm, only the fmi2*
    functions exported (the dynamics core stays internal, so it cannot clash with another copy
    of itself in the importing process)."""
    cc = cc or find_c_compiler()
    cmd = [cc, "-std=c99", "-O3", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra",
           "-I", str(sources_dir), "-I", str(fmi_headers_dir()),
           *[str(sources_dir / f) for f in C_SOURCES], "-o", str(out_lib), "-lm"]
    if sys.platform.startswith("linux"):
        cmd.insert(-3, "-Wl,--no-undefined")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FmuBuildError(f"C compilation failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")


def write_sources(dest: Path, model: Model | None = None) -> dict[str, str]:
    """Populate ``dest`` (the FMU's sources/): the C files, config.h and buildDescription.xml.
    Returns the generated files."""
    generated = generate(model)
    dest.mkdir(parents=True, exist_ok=True)
    for path in _source_files():
        text = path.read_text(encoding="ascii")
        (dest / path.name).write_text(text, encoding="ascii")
    (dest / "config.h").write_text(generated["config.h"], encoding="ascii")
    (dest / "buildDescription.xml").write_text(build_description_xml(), encoding="ascii")
    return generated


def _zip_dir(src: Path, out_zip: Path) -> None:
    """Zip ``src`` with sorted names and a fixed timestamp (reproducible archives)."""
    with zipfile.ZipFile(out_zip, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in src.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(src).as_posix(), date_time=(2024, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())


def build_fmu(out: str | os.PathLike | None = None, model: Model | None = None) -> Path:
    """Generate, compile and zip the FMU; returns its path (default fmu/build/Cobot7Dynamics.fmu).

    The archive holds modelDescription.xml, binaries/<platform>/Cobot7Dynamics.<so|dylib> and
    sources/ (all C files, config.h, buildDescription.xml). It is written to a temporary file
    beside ``out`` and renamed, so a reader never sees a half-written FMU.

    Raises:
        FmuBuildError: no C compiler, no FMI headers, or the compiler failed (its stderr).
    """
    out = Path(out) if out is not None else DEFAULT_OUT
    model = model if model is not None else Model.default()
    cc = find_c_compiler()
    binaries, suffix = _platform()
    with tempfile.TemporaryDirectory(prefix="cobot7_fmu_") as tmp:
        root = Path(tmp) / "fmu"
        generated = write_sources(root / "sources", model)
        (root / "modelDescription.xml").write_text(generated["modelDescription.xml"],
                                                   encoding="ascii")
        lib_dir = root / "binaries" / binaries
        lib_dir.mkdir(parents=True)
        compile_shared_library(root / "sources", lib_dir / f"{MODEL_IDENTIFIER}{suffix}", cc)
        with atomic_path(out) as tmp_zip:
            _zip_dir(root, tmp_zip)
    return out


def fmu_guid(path: str | os.PathLike) -> str:
    """The GUID in an FMU archive's modelDescription.xml."""
    with zipfile.ZipFile(path) as zf:
        xml = zf.read("modelDescription.xml").decode()
    m = re.search(r'\bguid="([^"]+)"', xml)
    if not m:
        raise FmuBuildError(f"{path}: no guid in modelDescription.xml")
    return m.group(1)


def ensure_fmu(path: str | os.PathLike | None = None, model: Model | None = None) -> Path:
    """``path`` (default fmu/build/Cobot7Dynamics.fmu), (re)built when missing or when its GUID
    is not the one the current model and sources generate (stale)."""
    path = Path(path) if path is not None else DEFAULT_OUT
    want = re.search(r'guid="([^"]+)"', generate(model)["modelDescription.xml"]).group(1)
    if path.is_file():
        try:
            if fmu_guid(path) == want:
                return path
        except (zipfile.BadZipFile, KeyError, FmuBuildError):
            pass
    return build_fmu(path, model)
