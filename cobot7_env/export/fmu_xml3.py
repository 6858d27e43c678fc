"""``modelDescription.xml`` of the FMI 3.0 FMU (Model Exchange and Co-Simulation), from the same
table of variables as the FMI 2.0 one (:mod:`.fmu_variables`), with the model's groups as FMI 3.0
arrays (:func:`.fmu_variables.fmi3_variables`: ``q`` [7], ``tau`` [7], ``ee_position`` [3],
``ee_rpy`` [3], ...). Built with :mod:`xml.etree.ElementTree`, like :mod:`.fmu_xml`.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

from .._version import __version__
from ..model.params import Model
from .fmu_variables import (DEFAULT_STEP_SIZE, MODEL_IDENTIFIER, ArrayVariable, fmi3_variables,
                            fmt_num, generic_description)
from .fmu_xml import DESCRIPTION, to_text, units_categories_experiment

_CAPABILITIES = {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
                 "providesDirectionalDerivatives": "true", "providesAdjointDerivatives": "true"}
#: The pose arrays' descriptions (the scalar rows describe one angle each).
_ARRAY_DESCRIPTIONS = {
    "ee_position": "end-effector position (x, y, z), base frame",
    "ee_rpy": "end-effector Z-Y-X angles (psi, theta, phi), R = Rz(psi) Ry(theta) Rx(phi); theta "
              "in [-pi/2, pi/2], phi set to 0 at theta = +-pi/2",
}


def _interfaces(root: ET.Element) -> None:
    ET.SubElement(root, "ModelExchange", modelIdentifier=MODEL_IDENTIFIER,
                  needsCompletedIntegratorStep="false", **_CAPABILITIES)
    ET.SubElement(root, "CoSimulation", modelIdentifier=MODEL_IDENTIFIER,
                  canHandleVariableCommunicationStepSize="true", hasEventMode="false",
                  maxOutputDerivativeOrder="0", fixedInternalStepSize=fmt_num(DEFAULT_STEP_SIZE),
                  **_CAPABILITIES)


def _values(a: ArrayVariable, field: str) -> str | None:
    """The attribute of all elements (space-separated for an array), or None if unset."""
    values = [getattr(v, field) for v in a.elements]
    if values[0] is None:
        return None
    return " ".join(fmt_num(x) for x in values)


def _model_variables(root: ET.Element, arrays: list[ArrayVariable]) -> None:
    mv = ET.SubElement(root, "ModelVariables")
    for a in arrays:
        v = a.first
        attrs = dict(name=a.name, valueReference=str(a.vr),
                     description=_ARRAY_DESCRIPTIONS.get(a.name, generic_description(v)),
                     causality=v.causality, variability=v.variability)
        if v.initial:
            attrs["initial"] = v.initial
        if v.derivative_of:
            attrs["derivative"] = str(next(b.vr for b in arrays if v.derivative_of in
                                           (e.name for e in b.elements)))
        attrs["unit"] = v.unit
        for field in ("min", "max", "start"):
            value = _values(a, field) if field == "start" else (
                fmt_num(getattr(v, field)) if getattr(v, field) is not None else None)
            if value is not None:
                attrs[field] = value
        var = ET.SubElement(mv, "Float64", attrs)
        if len(a.elements) > 1:
            ET.SubElement(var, "Dimension", start=str(len(a.elements)))


def _dependencies(a: ArrayVariable, arrays: list[ArrayVariable]) -> list[int]:
    """The knowns (states, inputs) an unknown depends on, by value reference: q, qd themselves,
    der(q) on qd, der(qd) on q, qd, tau, the pose on q. No output depends on an input."""
    by_name = {b.name: b.vr for b in arrays}
    group = a.first.group
    if a.name in ("q", "qd"):
        return [a.vr]
    if a.name == "der(q)":
        return [by_name["qd"]]
    if a.name == "der(qd)":
        return [by_name["q"], by_name["qd"], by_name["tau"]]
    if group == "ee":
        return [by_name["q"]]
    raise ValueError(f"no dependencies defined for {a.name}")


def _model_structure(root: ET.Element, arrays: list[ArrayVariable]) -> None:
    structure = ET.SubElement(root, "ModelStructure")
    for tag, pick in (("Output", lambda a: a.first.causality == "output"),
                      ("ContinuousStateDerivative", lambda a: a.first.derivative_of is not None)):
        for a in arrays:
            if pick(a):
                deps = _dependencies(a, arrays)
                ET.SubElement(structure, tag, valueReference=str(a.vr),
                              dependencies=" ".join(map(str, deps)),
                              dependenciesKind=" ".join(["dependent"] * len(deps)))
    for a in arrays:  # no dependencies listed: each may depend on every start value
        if a.first.initial == "calculated":
            ET.SubElement(structure, "InitialUnknown", valueReference=str(a.vr))


def model_description(model: Model, token: str) -> str:
    """modelDescription.xml (FMI 3.0) of ``model`` with the instantiation ``token``."""
    arrays = fmi3_variables(model)
    root = ET.Element("fmiModelDescription", fmiVersion="3.0", modelName=MODEL_IDENTIFIER,
                      instantiationToken=token, description=DESCRIPTION,
                      generationTool=f"cobot7_env.export.fmu {__version__}", version="1",
                      variableNamingConvention="structured")
    _interfaces(root)
    units_categories_experiment(root)
    _model_variables(root, arrays)
    _model_structure(root, arrays)
    return to_text(root)
