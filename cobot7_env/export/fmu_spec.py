"""What makes one FMU of the project (:class:`FmuSpec`): its identifier, its table of variables,
its C files beside the shared FMI wrappers, its interfaces and the dependencies of its outputs.
The exporter (:mod:`.fmu`) and the XML writers (:mod:`.fmu_xml`, :mod:`.fmu_xml3`) read nothing
else of a model, so a new FMU is a spec plus its ``model.c`` (the Reference-FMUs' layout).
The specs: ``DYNAMICS`` (:mod:`.fmu_variables`, the arm) and ``CONTROLLER``
(:mod:`.fmu_controller`, the paper's controller); a trained policy's spec is made per run
(:func:`.fmu_policy.policy_spec`), its network and references among its generated sources.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from ..model.params import Model

#: The model-agnostic C files every FMU compiles (fmu/src), after its FMI version's wrapper.
WRAPPER_SOURCES = ("instance.c", "state.c", "solver.c")
WRAPPER_HEADERS = ("model.h", "api.h")
FMI_WRAPPERS = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}


@dataclasses.dataclass(frozen=True)
class FmuSpec:
    """One FMU: ``variables(model)`` is its table (value-reference order); ``sources`` its C files
    besides the wrapper (its model.c first, then the cores of cobot7_env/csrc); ``depends(v, vs)``
    the names of the knowns (states, inputs) an output or a derivative depends on."""

    identifier: str
    description: str
    variables: Callable[[Model], list]
    sources: tuple[str, ...]
    headers: tuple[str, ...]
    depends: Callable[[Any, list], list[str]]  # (Variable, its table) -> names
    config_lines: Callable[[Model], list[str]]
    stop_time: float
    nx: int
    nz: int = 0  # event indicators
    model_exchange: bool = True
    directional_derivatives: bool = True
    fmi_versions: tuple[int, ...] = (2, 3)
    model_data_fields: tuple[str, ...] = ()  # C declarations of derived ModelData fields
    #: (name, text) of C files generated for this one FMU besides config.h (the policy FMU's network
    #: and references): written into sources/, compiled in ``sources``' order, hashed into the GUID.
    generated_sources: tuple[tuple[str, str], ...] = ()

    def c_sources(self, fmi_version: int) -> tuple[str, ...]:
        """The C files of sources/ in compile order."""
        return (FMI_WRAPPERS[fmi_version],) + WRAPPER_SOURCES + self.sources

    @property
    def c_headers(self) -> tuple[str, ...]:
        return WRAPPER_HEADERS + self.headers + ("config.h",)

    @property
    def file_name(self) -> str:
        return f"{self.identifier}.fmu"
