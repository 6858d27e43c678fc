"""``modelDescription.xml`` of the FMI 3.0 FMU (Model Exchange and Co-Simulation), from the same
table of variables as the FMI 2.0 one (:mod:`.fmu_variables`), with the model's groups as FMI 3.0
arrays (:func:`.fmu_variables.fmi3_variables`: ``q`` [7], ``tau`` [7], ``ee_position`` [3],
``ee_rpy`` [3], ...). Built with :mod:`xml.etree.ElementTree`, like :mod:`.fmu_xml`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from .._version import __version__
from ..model.params import Model
from .fmu_spec import FmuSpec
from .fmu_variables import DEFAULT_STEP_SIZE, ArrayVariable, fmi3_variables, fmt_num, generic_description
from .fmu_xml import to_text, units_categories_experiment

_CAPABILITIES = {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true"}
#: The pose arrays' descriptions (the scalar rows describe one angle each).
_ARRAY_DESCRIPTIONS = {
    "ee_position": "end-effector position (x, y, z), base frame",
    "ee_rpy": "end-effector Z-Y-X angles (psi, theta, phi), R = Rz(psi) Ry(theta) Rx(phi); theta "
    "in [-pi/2, pi/2], phi set to 0 at theta = +-pi/2",
    "eta_d_position": "desired end-effector position (x, y, z), base frame (eq. 26)",
    "eta_d_rpy": "desired end-effector Z-Y-X angles (psi, theta, phi)",
}


def _interfaces(root: ET.Element, spec: FmuSpec) -> None:
    derivatives = str(spec.directional_derivatives).lower()
    caps = dict(_CAPABILITIES, providesDirectionalDerivatives=derivatives, providesAdjointDerivatives=derivatives)
    if spec.model_exchange:
        ET.SubElement(
            root, "ModelExchange", {"modelIdentifier": spec.identifier, "needsCompletedIntegratorStep": "false", **caps}
        )
    ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": spec.identifier,
            "canHandleVariableCommunicationStepSize": "true",
            "hasEventMode": "false",
            "maxOutputDerivativeOrder": "0",
            "fixedInternalStepSize": fmt_num(DEFAULT_STEP_SIZE),
            **caps,
        },
    )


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
        attrs = dict(
            name=a.name,
            valueReference=str(a.vr),
            description=_ARRAY_DESCRIPTIONS.get(a.name, generic_description(v)),
            causality=v.causality,
            variability=v.variability,
        )
        if v.initial:
            attrs["initial"] = v.initial
        if v.derivative_of:
            attrs["derivative"] = str(next(b.vr for b in arrays if v.derivative_of in (e.name for e in b.elements)))
        if v.unit:
            attrs["unit"] = v.unit
        for field in ("min", "max"):  # one bound for all elements (the table gives them alike)
            if getattr(v, field) is not None:
                attrs[field] = fmt_num(getattr(v, field))
        if (start := _values(a, "start")) is not None:
            attrs["start"] = start
        var = ET.SubElement(mv, "Float64", attrs)
        if len(a.elements) > 1:
            ET.SubElement(var, "Dimension", start=str(len(a.elements)))


def _dependencies(spec: FmuSpec, a: ArrayVariable, arrays: list[ArrayVariable]) -> list[int]:
    """The value references of the knowns any element of ``a`` depends on (the spec's
    dependencies of the scalars, lifted to the arrays that hold them)."""
    vs = [v for b in arrays for v in b.elements]
    owner = {v.name: b.vr for b in arrays for v in b.elements}
    deps: list[int] = []
    for v in a.elements:
        for name in spec.depends(v, vs):
            if owner[name] not in deps:
                deps.append(owner[name])
    return deps


def _model_structure(root: ET.Element, spec: FmuSpec, arrays: list[ArrayVariable]) -> None:
    structure = ET.SubElement(root, "ModelStructure")
    for tag, pick in (
        ("Output", lambda a: a.first.causality == "output"),
        ("ContinuousStateDerivative", lambda a: a.first.derivative_of is not None),
    ):
        for a in arrays:
            if pick(a):
                deps = _dependencies(spec, a, arrays)
                ET.SubElement(
                    structure,
                    tag,
                    valueReference=str(a.vr),
                    dependencies=" ".join(map(str, deps)),
                    dependenciesKind=" ".join(["dependent"] * len(deps)),
                )
    for a in arrays:  # no dependencies listed: each may depend on every start value
        if a.first.initial == "calculated":
            ET.SubElement(structure, "InitialUnknown", valueReference=str(a.vr))
    for a in arrays:  # no dependencies listed: each may depend on every known
        if a.first.event_indicator:
            ET.SubElement(structure, "EventIndicator", valueReference=str(a.vr))


def model_description(spec: FmuSpec, model: Model, token: str) -> str:
    """modelDescription.xml (FMI 3.0) of ``spec`` for ``model`` with the instantiation ``token``."""
    vs = spec.variables(model)
    arrays = fmi3_variables(vs)
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="3.0",
        modelName=spec.identifier,
        instantiationToken=token,
        description=spec.description,
        generationTool=f"cobot7_env.export.fmu {__version__}",
        version="1",
        variableNamingConvention="structured",
    )
    _interfaces(root, spec)
    units_categories_experiment(root, spec, vs)
    _model_variables(root, arrays)
    _model_structure(root, spec, arrays)
    return to_text(root)
