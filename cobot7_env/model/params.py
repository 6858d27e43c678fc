"""The robot's constant numbers (Pinocchio's `Model`): DH table, limits, inertial parameters.

The numbers live in ``data/cobot7.toml`` and nowhere else; this module loads and checks them
into an immutable :class:`Model`. Algorithms (kinematics, dynamics, ...) are free functions
that take a model as their first argument.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ModelError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

N_JOINTS = 7
DATA_FILE = Path(__file__).resolve().parents[1] / "data" / "cobot7.toml"
VARIANTS = ("default", "paper")


def _frozen(x: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name}: not a numeric array ({exc})") from None
    if arr.shape != shape:
        raise ModelError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{name}: contains a non-finite number {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True, eq=False)
class Model:
    """Constant parameters of the 7-DOF arm (SPEC section 1). All arrays are read-only float64.

    Attributes:
        d, a, alpha: DH parameters (size 7), m, m, rad; theta_i = q_i (eq. 1).
        q_min, q_max: joint limits (size 7), rad.
        tau_max: torque limits (size 7), N m.  qd_max: velocity limits (size 7), rad/s.
        mass: link masses (size 7), kg.  com: centres of mass (7, 3), m, in DH frame i.
        inertia: inertia tensors about the centre of mass (7, 3, 3), kg m^2, DH frame i axes.
        gravity: (3,), m/s^2, base frame.
        payload_mass: kg, a point mass at ``payload_offset`` (3,), m, in frame 7.
        damping: viscous joint damping (size 7), N m s/rad.
        variant: "default" (realisable inertias) or "paper" (Table 3 as printed).
    """

    name: str
    variant: str
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    tau_max: np.ndarray
    qd_max: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    payload_mass: float = 0.0
    payload_offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    damping: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_JOINTS))

    def __post_init__(self) -> None:
        n = N_JOINTS
        for field, shape in (("d", (n,)), ("a", (n,)), ("alpha", (n,)), ("q_min", (n,)),
                             ("q_max", (n,)), ("tau_max", (n,)), ("qd_max", (n,)),
                             ("mass", (n,)), ("com", (n, 3)), ("inertia", (n, 3, 3)),
                             ("gravity", (3,)), ("payload_offset", (3,)), ("damping", (n,))):
            object.__setattr__(self, field, _frozen(getattr(self, field), shape, field))
        pm = float(self.payload_mass)
        if not math.isfinite(pm) or pm < 0:
            raise ModelError(f"payload_mass: must be finite and >= 0, got {self.payload_mass}")
        object.__setattr__(self, "payload_mass", pm)
        if self.variant not in VARIANTS:
            raise ModelError(f"variant: must be one of {VARIANTS}, got {self.variant!r}")
        for i in range(n):
            j = i + 1
            if self.mass[i] <= 0:
                raise ModelError(f"link {j} mass: must be > 0, got {self.mass[i]}")
            if self.q_min[i] >= self.q_max[i]:
                raise ModelError(f"joint {j} limits: lower {np.degrees(self.q_min[i]):.6g} deg is "
                                 f"not below upper {np.degrees(self.q_max[i]):.6g} deg")
            if self.tau_max[i] <= 0:
                raise ModelError(f"joint {j} tau_max: must be > 0, got {self.tau_max[i]}")
            if self.qd_max[i] <= 0:
                raise ModelError(f"joint {j} qd_max: must be > 0, got {self.qd_max[i]}")
            if self.damping[i] < 0:
                raise ModelError(f"joint {j} damping: must be >= 0, got {self.damping[i]}")
            inertia = self.inertia[i]
            if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-15):
                raise ModelError(f"link {j} inertia: not symmetric")
            moments = np.linalg.eigvalsh(inertia)
            if moments[0] <= 0:
                raise ModelError(f"link {j} inertia: not positive definite (moments {moments})")
            # Triangle inequality: every real body has Ia <= Ib + Ic. Table 3 breaks it on
            # links 2 and 3 (SPEC section 1), so only the "paper" variant may.
            if self.variant == "default" and 2 * moments[-1] > moments.sum() * (1 + 1e-12):
                raise ModelError(f"link {j} inertia: moments {moments} break the triangle "
                                 "inequality (no real body has them; PyBullet zeroes them)")

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path | None = None, variant: str = "default") -> "Model":
        """Load and check a model file (default: the package's ``data/cobot7.toml``)."""
        path = Path(path) if path is not None else DATA_FILE
        try:
            with open(path, "rb") as fh:
                raw = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ModelError(f"{path}: not valid TOML ({exc})") from None
        return cls.from_dict(raw, variant=variant)

    @classmethod
    def default(cls) -> "Model":
        return cls.load()

    @classmethod
    def from_dict(cls, raw: dict, variant: str = "default") -> "Model":
        if variant not in VARIANTS:
            raise ModelError(f"variant: must be one of {VARIANTS}, got {variant!r}")

        def get(*keys: str) -> Any:
            node: Any = raw
            for k in keys:
                if not isinstance(node, dict) or k not in node:
                    raise ModelError(f"missing key {'.'.join(keys)!r}")
                node = node[k]
            return node

        links = get("link")
        if not isinstance(links, list) or len(links) != N_JOINTS:
            raise ModelError(f"link: expected {N_JOINTS} [[link]] tables, got "
                             f"{len(links) if isinstance(links, list) else type(links).__name__}")
        inertia_key = "inertia" if variant == "default" else "inertia_paper"
        masses, coms, inertias = [], [], []
        for i, link in enumerate(links, start=1):
            for key in ("mass", "com", inertia_key):
                if key not in link:
                    raise ModelError(f"missing key 'link[{i}].{key}'")
            masses.append(link["mass"])
            coms.append(link["com"])
            moments = _frozen(link[inertia_key], (3,), f"link {i} {inertia_key}")
            inertias.append(np.diag(moments))
        payload = raw.get("payload", {"mass": 0.0, "offset": [0.0, 0.0, 0.0]})
        return cls(
            name=str(raw.get("name", "cobot7")),
            variant=variant,
            d=get("dh", "d"),
            a=get("dh", "a"),
            alpha=np.deg2rad(_frozen(get("dh", "alpha_deg"), (N_JOINTS,), "dh.alpha_deg")),
            q_min=np.deg2rad(_frozen(get("limits", "q_min_deg"), (N_JOINTS,), "limits.q_min_deg")),
            q_max=np.deg2rad(_frozen(get("limits", "q_max_deg"), (N_JOINTS,), "limits.q_max_deg")),
            tau_max=get("limits", "tau_max"),
            qd_max=get("limits", "qd_max"),
            mass=masses,
            com=coms,
            inertia=inertias,
            gravity=get("gravity", "g"),
            payload_mass=payload.get("mass", 0.0),
            payload_offset=payload.get("offset", [0.0, 0.0, 0.0]),
            damping=raw.get("damping", {}).get("b", [0.0] * N_JOINTS),
        )

    def replace(self, **changes: Any) -> "Model":
        """A checked copy with some fields changed, e.g. ``model.replace(payload_mass=2.0)``."""
        return dataclasses.replace(self, **changes)

    # --- derived quantities -----------------------------------------------------------------
    @property
    def q_mid(self) -> np.ndarray:
        return 0.5 * (self.q_min + self.q_max)

    def body_inertials(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Masses (7,), centres of mass (7, 3) and inertias about them (7, 3, 3), each link in its
        own DH frame, with the payload point mass merged into link 7 (parallel-axis theorem)."""
        mass, com, inertia = self.mass.copy(), self.com.copy(), self.inertia.copy()
        if self.payload_mass > 0:
            m7, mp = mass[6], self.payload_mass
            c_new = (m7 * com[6] + mp * self.payload_offset) / (m7 + mp)

            def shift(m: float, r: np.ndarray) -> np.ndarray:
                return m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))

            inertia[6] = inertia[6] + shift(m7, com[6] - c_new) + shift(mp, self.payload_offset - c_new)
            mass[6], com[6] = m7 + mp, c_new
        return mass, com, inertia

    def c_params(self) -> np.ndarray:
        """The flat parameter vector the C core reads (layout in ``csrc/c7dyn.h``); computed once
        per model (the model is immutable) and returned read-only."""
        cached = self.__dict__.get("_c_params")
        if cached is None:
            mass, com, inertia = self.body_inertials()
            cached = np.ascontiguousarray(np.concatenate([
                self.d, self.a, self.alpha, mass, com.ravel(), inertia.ravel(), self.gravity,
                self.damping]), dtype=np.float64)
            cached.setflags(write=False)
            self.__dict__["_c_params"] = cached  # frozen dataclass: bypass __setattr__ for the cache
        return cached

    def __repr__(self) -> str:
        return (f"Model({self.name!r}, variant={self.variant!r}, total mass "
                f"{self.mass.sum():.2f} kg, payload {self.payload_mass:g} kg)")
