"""The model file's numbers that are not the robot's: controller gains and the paper's two cases.

They live in ``data/cobot7.toml`` beside the robot's numbers ([control], [clik], [cases.*]);
:data:`SPEC` is that file's, loaded and checked once. ``motion.control``, ``motion.clik`` and
``motion.cases`` take their defaults from it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import ModelError
from .params import DATA_FILE, N_JOINTS, tomllib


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
    def load(cls, path: str | Path | None = None) -> Spec:
        path = Path(path) if path is not None else DATA_FILE
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
        return cls.from_dict(raw, str(path))

    @classmethod
    def from_dict(cls, raw: dict, source: str = "model file") -> Spec:
        def number(table: str, key: str, positive: bool = True) -> float:
            value = _entry(raw, source, *table.split("."), key)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or (positive and value <= 0)
            ):
                raise ModelError(f"{source}: {table}.{key} = {value!r}: expected a finite number > 0")
            return float(value)

        def vector(table: str, key: str, n: int) -> np.ndarray:
            value = _entry(raw, source, *table.split("."), key)
            arr = (
                np.array(value, dtype=np.float64)
                if isinstance(value, list) and not any(isinstance(x, bool) for x in value)
                else None
            )
            if arr is None or arr.shape != (n,) or not np.isfinite(arr).all():
                raise ModelError(f"{source}: {table}.{key} = {value!r}: expected {n} finite numbers")
            arr.setflags(write=False)
            return arr

        cases = {}
        for name in _entry(raw, source, "cases"):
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
            clik_alpha=number("clik", "alpha", positive=False),
            dls_threshold=number("clik", "dls_threshold"),
            dls_lambda_max=number("clik", "dls_lambda_max"),
            cases=MappingProxyType(cases),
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
