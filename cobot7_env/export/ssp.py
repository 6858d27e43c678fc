"""``Cobot7Loop.ssp``: the closed loop of the paper as an SSP 1.0 system (Modelica Association's
System Structure and Parameterization): the controller FMU and the dynamics FMU (both FMI 2.0
Co-Simulation, the FMUs FMPy's SSP master runs), wired as a Simulink model would wire them
(Arm.q, Arm.qd -> Controller.q_meas, Controller.qd_meas; Controller.tau -> Arm.tau), with the
parameters of one paper case in ``resources/Cobot7Loop.ssv``: the controller's path, and the
arm's start configuration (the IK start of that path, so that the loop starts on the reference).

The archive::

    SystemStructure.ssd
    resources/Cobot7Controller.fmu  resources/Cobot7Dynamics.fmu  resources/Cobot7Loop.ssv

Built with :mod:`xml.etree.ElementTree`; FMPy's ``read_ssd`` validates it against the SSP schema
(tests/export/test_ssp.py). Command: ``cobot7 fmu ssp --out PATH.ssp [--case line|circle]``.

The same loop with a trained policy's FMU as the controller (``cobot7 fmu ssp --policy RUN``,
:class:`Controller` of ``Cobot7Policy.fmu``, built by the agents package): the element is still
``Controller`` (the wiring, the hosts and the SSV's names are the same), its FMU
``resources/Cobot7Policy.fmu``, its parameter the case (``Controller.case``). ``arm`` parameters
(a plant mismatch: payload, damping) go into the SSV as ``Arm.<name>``.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from .._version import __version__
from ..atomic import atomic_path, check_out_file
from ..errors import Cobot7ValueError
from ..model.params import N_JOINTS, Model
from ..motion.cases import CASE_DURATION_S, CASES, start_configuration
from .fmu import build_fmu
from .fmu_controller import CONTROLLER, case_parameters
from .fmu_variables import DYNAMICS, fmt_num

SSP_NAME = "Cobot7Loop.ssp"
#: ``cobot7 fmu ssp --policy RUN``'s default file.
POLICY_SSP_NAME = "Cobot7PolicyLoop.ssp"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
#: The components' names in the system, and their FMUs.
COMPONENTS = {"Controller": CONTROLLER, "Arm": DYNAMICS}
SSV = "resources/Cobot7Loop.ssv"
PAPER = "The paper's controller closed around the arm (computed torque on the CLIK reference, 1 kHz)"


@dataclasses.dataclass(frozen=True)
class Controller:
    """The loop's controller when it is not the paper's: an FMU already built (``path``, put into
    the archive as ``resources/<its file name>``), its parameters for the case (by variable
    name), and the system's description."""

    path: Path
    parameters: dict
    description: str


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def _to_text(root: ET.Element) -> str:
    """The document, indented, with the SSP namespaces' usual prefixes."""
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def connections() -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) of the loop."""
    out = []
    for i in range(1, N_JOINTS + 1):
        out.append(("Arm", f"q[{i}]", "Controller", f"q_meas[{i}]"))
        out.append(("Arm", f"qd[{i}]", "Controller", f"qd_meas[{i}]"))
        out.append(("Controller", f"tau[{i}]", "Arm", f"tau[{i}]"))
    return out


def _connectors(component: ET.Element, names: list[tuple[str, str]]) -> None:
    parent = ET.SubElement(component, _q("ssd:Connectors"))
    for name, kind in names:
        ET.SubElement(ET.SubElement(parent, _q("ssd:Connector"), name=name, kind=kind), _q("ssc:Real"))


def parameters(
    case: str, model: Model | None = None, controller: Controller | None = None, arm: dict | None = None
) -> dict[str, float]:
    """The system's parameters for a paper case: ``Controller.<name>`` (the paper's controller's
    path, or ``controller``'s parameters), ``Arm.q0[i]`` and ``Arm.<name>`` of ``arm``."""
    if case not in CASES:
        raise Cobot7ValueError(f"case = {case!r}: expected one of {', '.join(CASES)}")
    model = model if model is not None else Model.default()
    own = case_parameters(case) if controller is None else controller.parameters
    values = {f"Controller.{k}": float(v) for k, v in own.items()}
    q0 = start_configuration(model, case)
    values.update({f"Arm.q0[{i + 1}]": float(q0[i]) for i in range(N_JOINTS)})
    values.update({f"Arm.{k}": float(v) for k, v in (arm or {}).items()})
    return values


def system_structure(case: str, controller: Controller | None = None) -> str:
    """SystemStructure.ssd: the two components, their connectors and connections."""
    root = ET.Element(
        _q("ssd:SystemStructureDescription"),
        version="1.0",
        name="Cobot7Loop",
        generationTool=f"cobot7_env.export.ssp {__version__}",
    )
    system = ET.SubElement(
        root,
        _q("ssd:System"),
        name="Cobot7Loop",
        description=PAPER if controller is None else controller.description,
    )
    bindings = ET.SubElement(system, _q("ssd:ParameterBindings"))
    ET.SubElement(bindings, _q("ssd:ParameterBinding"), source=SSV)
    elements = ET.SubElement(system, _q("ssd:Elements"))
    used: dict[str, list[tuple[str, str]]] = {name: [] for name in COMPONENTS}
    for a, ca, b, cb in connections():
        used[a].append((ca, "output"))
        used[b].append((cb, "input"))
    used["Controller"].append(("position_error", "output"))
    for name, file_name in _files(controller).items():
        component = ET.SubElement(
            elements,
            _q("ssd:Component"),
            name=name,
            type="application/x-fmu-sharedlibrary",
            source=f"resources/{file_name}",
        )
        _connectors(component, sorted(set(used[name]), key=used[name].index))
    links = ET.SubElement(system, _q("ssd:Connections"))
    for a, ca, b, cb in connections():
        ET.SubElement(links, _q("ssd:Connection"), startElement=a, startConnector=ca, endElement=b, endConnector=cb)
    ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime="0.0", stopTime=fmt_num(CASE_DURATION_S[case]))
    return _to_text(root)


def _files(controller: Controller | None) -> dict[str, str]:
    """The components' FMU file names under resources/."""
    files = {name: spec.file_name for name, spec in COMPONENTS.items()}
    if controller is not None:
        files["Controller"] = Path(controller.path).name
    return files


def parameter_values(
    case: str, model: Model | None = None, controller: Controller | None = None, arm: dict | None = None
) -> str:
    """resources/Cobot7Loop.ssv: :func:`parameters` of the case."""
    root = ET.Element(_q("ssv:ParameterSet"), version="1.0", name=case)
    params = ET.SubElement(root, _q("ssv:Parameters"))
    for name, value in parameters(case, model, controller, arm).items():
        ET.SubElement(ET.SubElement(params, _q("ssv:Parameter"), name=name), _q("ssv:Real"), value=fmt_num(value))
    return _to_text(root)


def build_ssp(
    out: str | os.PathLike = SSP_NAME,
    case: str = "line",
    model: Model | None = None,
    controller: Controller | None = None,
    arm: dict | None = None,
) -> Path:
    """Write the SSP of ``case`` to ``out`` (atomically): both FMUs (built here for this
    machine; ``controller``'s FMU as it is), the SSD and the SSV (with ``arm``'s parameters)."""
    ssv = parameter_values(case, model, controller, arm)  # checks the case before anything is built
    out = check_out_file(out)  # before the FMUs are built
    with tempfile.TemporaryDirectory(prefix="cobot7_ssp_") as tmp:
        specs = COMPONENTS if controller is None else {"Arm": DYNAMICS}
        fmus = {spec.file_name: build_fmu(Path(tmp) / spec.file_name, model, spec=spec) for spec in specs.values()}
        if controller is not None:
            fmus[Path(controller.path).name] = Path(controller.path)
        with atomic_path(out) as tmp_zip, zipfile.ZipFile(tmp_zip, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", system_structure(case, controller))
            for name, path in sorted(fmus.items()):
                zf.write(path, f"resources/{name}")
            zf.writestr(SSV, ssv)
    return out


__all__ = [
    "SSP_NAME",
    "POLICY_SSP_NAME",
    "COMPONENTS",
    "Controller",
    "connections",
    "parameters",
    "system_structure",
    "parameter_values",
    "build_ssp",
]
