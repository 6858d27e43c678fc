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
"""

from __future__ import annotations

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
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
#: The components' names in the system, and their FMUs.
COMPONENTS = {"Controller": CONTROLLER, "Arm": DYNAMICS}
SSV = "resources/Cobot7Loop.ssv"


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


def parameters(case: str, model: Model | None = None) -> dict[str, float]:
    """The system's parameters for a paper case: ``Controller.<name>`` and ``Arm.q0[i]``."""
    if case not in CASES:
        raise Cobot7ValueError(f"case = {case!r}: expected one of {', '.join(CASES)}")
    model = model if model is not None else Model.default()
    values = {f"Controller.{k}": v for k, v in case_parameters(case).items()}
    q0 = start_configuration(model, case)
    values.update({f"Arm.q0[{i + 1}]": float(q0[i]) for i in range(N_JOINTS)})
    return values


def system_structure(case: str) -> str:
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
        description="The paper's controller closed around the arm (computed torque on the CLIK reference, 1 kHz)",
    )
    bindings = ET.SubElement(system, _q("ssd:ParameterBindings"))
    ET.SubElement(bindings, _q("ssd:ParameterBinding"), source=SSV)
    elements = ET.SubElement(system, _q("ssd:Elements"))
    used: dict[str, list[tuple[str, str]]] = {name: [] for name in COMPONENTS}
    for a, ca, b, cb in connections():
        used[a].append((ca, "output"))
        used[b].append((cb, "input"))
    used["Controller"].append(("position_error", "output"))
    for name, spec in COMPONENTS.items():
        component = ET.SubElement(
            elements,
            _q("ssd:Component"),
            name=name,
            type="application/x-fmu-sharedlibrary",
            source=f"resources/{spec.file_name}",
        )
        _connectors(component, sorted(set(used[name]), key=used[name].index))
    links = ET.SubElement(system, _q("ssd:Connections"))
    for a, ca, b, cb in connections():
        ET.SubElement(links, _q("ssd:Connection"), startElement=a, startConnector=ca, endElement=b, endConnector=cb)
    ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime="0.0", stopTime=fmt_num(CASE_DURATION_S[case]))
    return _to_text(root)


def parameter_values(case: str, model: Model | None = None) -> str:
    """resources/Cobot7Loop.ssv: :func:`parameters` of the case."""
    root = ET.Element(_q("ssv:ParameterSet"), version="1.0", name=case)
    params = ET.SubElement(root, _q("ssv:Parameters"))
    for name, value in parameters(case, model).items():
        ET.SubElement(ET.SubElement(params, _q("ssv:Parameter"), name=name), _q("ssv:Real"), value=fmt_num(value))
    return _to_text(root)


def build_ssp(out: str | os.PathLike = SSP_NAME, case: str = "line", model: Model | None = None) -> Path:
    """Write the SSP of ``case`` to ``out`` (atomically): both FMUs (built here for this
    machine), the SSD and the SSV."""
    ssv = parameter_values(case, model)  # checks the case before anything is built
    out = check_out_file(out)  # before the FMUs are built
    with tempfile.TemporaryDirectory(prefix="cobot7_ssp_") as tmp:
        fmus = {spec.file_name: build_fmu(Path(tmp) / spec.file_name, model, spec=spec) for spec in COMPONENTS.values()}
        with atomic_path(out) as tmp_zip, zipfile.ZipFile(tmp_zip, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", system_structure(case))
            for name, path in sorted(fmus.items()):
                zf.write(path, f"resources/{name}")
            zf.writestr(SSV, ssv)
    return out


__all__ = ["SSP_NAME", "COMPONENTS", "connections", "parameters", "system_structure", "parameter_values", "build_ssp"]
