"""The model file's numbers that are not the robot's: controller gains and the paper's two cases.

They live in ``data/cobot7.toml`` beside the robot's numbers ([control], [clik], [cases.*]);
:data:`SPEC` is that file's, loaded and checked once. ``motion.control``, ``motion.clik`` and
``motion.cases`` take their defaults from it.

Checks (as the robot's tables are, :mod:`cobot7_env.model.params`): an unknown key of each table
is refused with the nearest valid name; every entry is a finite number (or list of them) of the
sign it needs (gains, steps and durations > 0 and normal floats) and within a plausible range
(:data:`_SPEC_RANGES`, lifted by ``check_ranges=False``), e.g. a path of at most
``MAX_CASE_DURATION_S`` = 600 s, whose reference holds a sample per tick.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from ..errors import ModelError
from . import loading
from .modelfile import _TINY, _known
from .params import DATA_FILE, N_JOINTS


@dataclasses.dataclass(frozen=True)
class Case:
    """One of the paper's paths: from ``A`` to ``B`` (m, base frame) in ``duration_s``, starting
    at the IK solution nearest ``start_seed_deg``."""

    name: str
    A: np.ndarray
    B: np.ndarray
    duration_s: float
    start_seed_deg: np.ndarray


@dataclasses.dataclass(frozen=True)
class Spec:
    kp: float  # computed torque, eq. (25), 1/s^2
    kd: float  # 1/s
    dt: float  # control and physics step, s
    clik_K: float  # eq. (19) feedback gain, 1/s
    clik_alpha: float  # eq. (15) null-space gain
    dls_threshold: float  # manipulability below which DLS damping starts
    dls_lambda_max: float  # DLS damping at manipulability 0
    cases: Mapping[str, Case]

    @classmethod
    def load(cls, path: str | Path | None = None, *, check_ranges: bool = True) -> Spec:
        path = Path(path) if path is not None else DATA_FILE
        raw = loading.read(path)  # with its base, as Model.load reads it
        return cls.from_dict(raw, str(path), check_ranges=check_ranges)

    @classmethod
    def from_dict(cls, raw: dict, source: str = "model file", *, check_ranges: bool = True) -> Spec:
        def number(table: str, key: str) -> float:
            value = _entry(raw, source, *table.split("."), key)
            entry = f"{table.split('.')[0]}.*" if table.startswith("cases.") else table
            row = _SPEC_RANGES[f"{entry}.{key}"]
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                unit = f" ({row.unit})" if row.unit else ""
                raise ModelError(f"{source}: {table}.{key} = {value!r}: expected a finite number{unit}")
            _check_row(source, f"{table}.{key}", row, np.array([float(value)]), check_ranges)
            return float(value)

        def vector(table: str, key: str, n: int) -> np.ndarray:
            value = _entry(raw, source, *table.split("."), key)
            arr = (
                np.array(value, dtype=np.float64)
                if isinstance(value, list) and not any(isinstance(x, (bool, str, list, dict)) for x in value)
                else None
            )
            if arr is None or arr.shape != (n,) or not np.isfinite(arr).all():
                raise ModelError(f"{source}: {table}.{key} = {value!r}: expected {n} finite numbers")
            _check_row(source, f"{table}.{key}", _SPEC_RANGES[f"cases.*.{key}"], arr, check_ranges)
            arr.setflags(write=False)
            return arr

        tables = {**_SPEC_KEYS, "cases": CASE_NAMES}
        tables.update({f"cases.{name}": _CASE_KEYS for name in CASE_NAMES})
        for table, keys in tables.items():
            node = _entry(raw, source, *table.split("."))
            if not isinstance(node, dict):
                raise ModelError(f"{source}: {table} = {node!r}: expected a [{table}] table")
            try:
                _known(node, keys, f"{table}.")
            except ModelError as exc:
                raise ModelError(f"{source}: {exc}") from None
        cases = {}
        for name in CASE_NAMES:
            t = f"cases.{name}"
            cases[name] = Case(
                name,
                vector(t, "A", 3),
                vector(t, "B", 3),
                number(t, "duration_s"),
                vector(t, "start_seed_deg", N_JOINTS),
            )
        return cls(
            kp=number("control", "kp"),
            kd=number("control", "kd"),
            dt=number("control", "dt"),
            clik_K=number("clik", "K"),
            clik_alpha=number("clik", "alpha"),
            dls_threshold=number("clik", "dls_threshold"),
            dls_lambda_max=number("clik", "dls_lambda_max"),
            cases=MappingProxyType(cases),
        )


class _SpecRange(NamedTuple):
    """A row of :data:`_SPEC_RANGES`: ``required`` always holds (``"> 0"`` or None: any finite
    number); ``lo .. hi`` is plausible (a slip of orders of magnitude), lifted by check_ranges=False."""

    unit: str
    required: str | None
    lo: float
    hi: float


#: The [control], [clik] and [cases.*] entries' ranges, as modelfile.RANGES are the robot's.
_SPEC_RANGES = {
    "control.kp": _SpecRange("1/s^2", "> 0", 1e-3, 1e6),
    "control.kd": _SpecRange("1/s", "> 0", 1e-3, 1e4),
    "control.dt": _SpecRange("s", "> 0", 1e-6, 0.1),
    "clik.K": _SpecRange("1/s", "> 0", 1e-3, 1e4),
    "clik.alpha": _SpecRange("", None, 0.0, 1e4),  # a negative gain drives the joints into their limits
    "clik.dls_threshold": _SpecRange("", "> 0", 0.0, 1.0),
    "clik.dls_lambda_max": _SpecRange("", "> 0", 0.0, 1.0),
    "cases.*.A": _SpecRange("m", None, -10.0, 10.0),
    "cases.*.B": _SpecRange("m", None, -10.0, 10.0),
    # MAX_CASE_DURATION_S: a reference holds a sample per tick (600 s: 6 x 10^5 at 1 kHz)
    "cases.*.duration_s": _SpecRange("s", "> 0", 1e-3, 600.0),
    "cases.*.start_seed_deg": _SpecRange("deg", None, -720.0, 720.0),
}
#: The longest path duration the model file (and the controller FMU's t_f) accepts, s.
MAX_CASE_DURATION_S = _SPEC_RANGES["cases.*.duration_s"].hi
#: The paper's two cases, each a [cases.<name>] table.
CASE_NAMES = ("circle", "line")
_SPEC_KEYS = {"control": ("kp", "kd", "dt"), "clik": ("K", "alpha", "dls_threshold", "dls_lambda_max")}
_CASE_KEYS = ("A", "B", "duration_s", "start_seed_deg")


def _check_row(source: str, entry: str, row: _SpecRange, values: np.ndarray, check_ranges: bool) -> None:
    unit = f" {row.unit}" if row.unit else ""
    for i, x in enumerate(values.tolist()):
        where = entry if len(values) == 1 else f"{entry}[{i + 1}]"
        if row.required == "> 0" and not x >= _TINY:
            extra = f" (a subnormal number, below {_TINY:.3g})" if x > 0 else ""
            raise ModelError(f"{source}: {where} = {x!r}{unit}: expected a value > 0{extra}")
        if check_ranges and not row.lo <= x <= row.hi:
            raise ModelError(
                f"{source}: {where} = {x!r}{unit}: expected a plausible value {row.lo:g} .. {row.hi:g}"
                f"{unit}; check_ranges=False lifts this bound"
            )


def _entry(raw: dict, source: str, *keys: str) -> Any:
    node: Any = raw
    for depth, key in enumerate(keys):
        if not isinstance(node, dict) or key not in node:
            raise ModelError(f"{source}: missing entry {'.'.join(keys[: depth + 1])!r}")
        node = node[key]
    return node


#: The package's model file's numbers.
SPEC = Spec.load()
