"""The robot's constant numbers (Pinocchio's `Model`): DH table, limits, inertial parameters.

The numbers live in ``data/cobot7.toml`` and nowhere else; this module loads and checks them
into an immutable :class:`Model`. Algorithms (kinematics, dynamics, ...) are free functions
that take a model as their first argument.

Checks. :meth:`Model.load` reads the file as UTF-8 TOML and refuses, naming the file and the
entry, an unknown table or key (with the nearest valid name), a missing one, a boolean or string
where a number belongs, a wrong length and a non-finite number; file indices count from 1, like
the paper's joints and links (``link[3].mass``, ``dh.d[1]``). ``[control]``, ``[clik]`` and
``[cases.*]`` are ``spec.py``'s. Every value is then checked against :data:`RANGES` by
:class:`Model`'s constructor, so ``replace(...)`` and direct construction are checked alike
(their messages name the field with its 0-based index, ``mass[2] (link 3)``). The table is in
the Model's units (rad where the file has degrees). "required" is physics and always holds;
"plausible" catches a slip of orders of magnitude and is lifted by ``check_ranges=False``:

    =================== ================================== ========= ======== =============
    field               file entry                         unit      required plausible
    =================== ================================== ========= ======== =============
    d[i]                dh.d[i]                            m                  -10 .. 10
    a[i]                dh.a[i]                            m                  -10 .. 10
    alpha[i]            dh.alpha_deg[i]                    rad                -2 pi .. 2 pi
    q_min[i]            limits.q_min_deg[i]                rad                -2 pi .. 2 pi
    q_max[i]            limits.q_max_deg[i]                rad                -2 pi .. 2 pi
    q_max[i] - q_min[i] limits.q_max_deg[i] - q_min_deg[i] rad       > 0      <= 2 pi
    tau_max[i]          limits.tau_max[i]                  N m       > 0
    qd_max[i]           limits.qd_max[i]                   rad/s     > 0
    qd_limit[i]         limits.qd_limit[i]                 rad/s     > 0
    mass[i]             link[i].mass                       kg        > 0      <= 1000
    com[i][k]           link[i].com[k]                     m                  -10 .. 10
    inertia[i] moment   link[i].inertia moment             kg m^2    > 0      <= 1000
    inertia[i] triangle link[i].inertia triangle           kg m^2    >= 0
    gravity[k]          gravity.g[k]                       m/s^2              -100 .. 100
    payload_mass        payload.mass                       kg        >= 0     <= 1000
    payload_offset[k]   payload.offset[k]                  m                  -10 .. 10
    damping[i]          damping.b[i]                       N m s/rad >= 0     <= 10000
    gear_ratio[i]       drives.gear_ratio[i]               1         > 0      <= 10000
    rotor_inertia[i]    drives.rotor_inertia[i]            kg m^2    >= 0     <= 1
    motor_tau_max[i]    drives.motor_tau_max[i]            N m       > 0
    gear_viscous[i]     drives.viscous[i]                  N m s/rad >= 0     <= 10000
    gear_coulomb[i]     drives.coulomb[i]                  N m       >= 0     <= 1000
    coulomb_velocity    drives.coulomb_velocity            rad/s     > 0      <= 10
    =================== ================================== ========= ======== =============

Every number is also finite (``qd_limit`` and ``motor_tau_max`` may be inf: no limit) and each inertia symmetric.
So is every number derived from several entries (``derived.DERIVED_NUMBERS``), whatever
``check_ranges``: the armature gear_ratio^2 rotor_inertia, the joint limit gear_ratio motor_tau_max,
the damping sum damping + gear_viscous and the Coulomb slope gear_coulomb / coulomb_velocity
(docs/model.md#drives).
"moment": its principal moments (the file gives them as the diagonal); "triangle": the two smaller
moments' sum less the largest, which no real body has negative (PyBullet zeroes such an inertia);
Table 3 as printed breaks it on links 2 and 3 (docs/model.md#robot), so the ``paper`` variant is
exempt from that row.
"""

from __future__ import annotations

import dataclasses
import difflib
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import Cobot7TypeError, ModelError, one_of_error, require_one_of
from . import derived, loading, modelfile
from .loading import tomllib  # noqa: F401  (re-exported: cobot7_env.model.tomllib)
from .modelfile import _SHAPES, DATA_FILE, N_JOINTS, RANGES, UNBOUNDED, VARIANTS, _check_ranges, _numbers, _read, _short  # noqa: F401  (RANGES: the table this docstring cites)


@dataclasses.dataclass(frozen=True, eq=False)
class Model:
    """Constant parameters of the 7-DOF arm (docs/model.md#robot). All arrays are read-only float64.

    Attributes:
        d, a, alpha: DH parameters (size 7), m, m, rad; theta_i = q_i (eq. 1).
        q_min, q_max: joint limits (size 7), rad.
        tau_max: the effective joint torque limits (size 7), N m, the one every plant and
            controller holds: the constructor's ``tau_max`` (the joints' own limits,
            ``limits.tau_max``), and where the motors have a limit min(that, gear_ratio *
            motor_tau_max).  joint_tau_max: the joints' own limits, as given (not an argument:
            ``replace`` passes them on as ``tau_max`` unless given one, so a changed motor limit
            or gear ratio raises the effective limit as well as lowering it).  qd_max: the joint
            speeds' scale in the observation (size 7), rad/s, not a limit.
        qd_limit: the hard joint-speed limit every plant holds (size 7), rad/s: at the end of
            every tick each joint's speed is clipped to [-qd_limit, qd_limit] and its travel over
            the tick to qd_limit dt; inf (the default): none.
        mass: link masses (size 7), kg.  com: centres of mass (7, 3), m, in DH frame i.
        inertia: inertia tensors about the centre of mass (7, 3, 3), kg m^2, DH frame i axes.
        gravity: (3,), m/s^2, base frame.
        payload_mass: kg, a point mass at ``payload_offset`` (3,), m, in frame 7.
        damping: viscous joint damping (size 7), N m s/rad.
        gear_ratio, rotor_inertia, motor_tau_max, gear_viscous, gear_coulomb: the drive trains
            (size 7; docs/model.md#drives): gear ratio (joint turns per rotor turn, inverted),
            rotor inertia kg m^2 (reflected as the armature ratio^2 rotor_inertia), motor torque
            limit N m (inf: none), viscous N m s/rad and Coulomb N m gear friction at the joint.
        coulomb_velocity: v_eps of the smoothed Coulomb law tau_c tanh(qd / v_eps), rad/s.
        variant: "default" (realisable inertias) or "paper" (Table 3 as printed).
        check_ranges: whether the "plausible" ranges of :data:`RANGES` are enforced (the
            "required" ones always are); ``replace`` keeps it unless given.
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
    qd_limit: np.ndarray = dataclasses.field(default_factory=lambda: np.full(N_JOINTS, np.inf))
    payload_mass: float = 0.0
    payload_offset: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    damping: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_JOINTS))
    gear_ratio: np.ndarray = dataclasses.field(default_factory=lambda: np.ones(N_JOINTS))
    rotor_inertia: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_JOINTS))
    motor_tau_max: np.ndarray = dataclasses.field(default_factory=lambda: np.full(N_JOINTS, np.inf))
    gear_viscous: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_JOINTS))
    gear_coulomb: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(N_JOINTS))
    coulomb_velocity: float = 0.01
    check_ranges: bool = True
    joint_tau_max: np.ndarray = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise ModelError(f"name = {_short(self.name)}: expected a string")
        if not isinstance(self.variant, str) or self.variant not in VARIANTS:
            raise one_of_error("variant", self.variant, VARIANTS, wording=": must be", error=ModelError)
        if not isinstance(self.check_ranges, bool):
            raise ModelError(f"check_ranges = {_short(self.check_ranges)}: expected True or False")
        for field, shape in _SHAPES.items():
            arr = _numbers(getattr(self, field), shape, field, inf=field in UNBOUNDED)
            object.__setattr__(self, field, float(arr) if field in modelfile.SCALARS else arr)
        object.__setattr__(self, "joint_tau_max", self.tau_max)
        asymmetric = np.abs(self.inertia - self.inertia.transpose(0, 2, 1)).max(axis=(1, 2)) > 1e-15
        if asymmetric.any():
            i = int(np.argmax(asymmetric))
            raise ModelError(f"inertia[{i}] (link {i + 1}) = {_short(self.inertia[i])}: expected a symmetric matrix")
        violation = _check_ranges(self) or derived.check(self)
        if violation is not None:
            err = ModelError(violation.message())
            err._violation = violation  # from_dict renames the entry in the file's terms
            raise err
        if np.isfinite(self.motor_tau_max).any():  # the joint limit the motor allows through its gear
            limit = np.minimum(self.tau_max, self.gear_ratio * self.motor_tau_max)
            limit.setflags(write=False)
            object.__setattr__(self, "tau_max", limit)

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path | None = None, variant: str = "default", *, check_ranges: bool = True) -> Model:
        """Load and check a model file (default: the package's ``data/cobot7.toml``); a bad file
        is a ModelError naming it and the entry; a file with a ``base`` builds on it
        (:mod:`.loading`). ``check_ranges=False`` lifts the plausible
        ranges of :data:`RANGES`."""
        path = Path(path) if path is not None else DATA_FILE
        raw = loading.read(path)  # a missing file: FileNotFoundError with its filename
        return cls.from_dict(raw, variant=variant, check_ranges=check_ranges, source=str(path))

    @classmethod
    def default(cls) -> Model:
        return cls.load()

    @classmethod
    def from_dict(
        cls, raw: dict, variant: str = "default", *, check_ranges: bool = True, source: str | None = None
    ) -> Model:
        """A model from a parsed model file; ``source`` (the file) prefixes every message."""
        inertia_key = "inertia_paper" if variant == "paper" else "inertia"
        try:
            require_one_of("variant", variant, VARIANTS, wording=": must be", error=ModelError)
            return cls(variant=variant, check_ranges=check_ranges, **_read(raw, inertia_key))
        except ModelError as exc:
            violation = getattr(exc, "_violation", None)
            text = violation.message(inertia_key) if violation else str(exc)
            raise ModelError(f"{source}: {text}" if source else text) from None

    def __setstate__(self, state: dict[str, Any]) -> None:
        # A Model pickled before joint_tau_max was kept (an env's pickle holds its model) lacks it,
        # and replace() reads it: its tau_max, the limit replace() kept then, stands in for it.
        state.setdefault("joint_tau_max", state["tau_max"])
        self.__dict__.update(state)

    def replace(self, **changes: Any) -> Model:
        """A checked copy with some fields changed, e.g. ``model.replace(payload_mass=2.0)``; its
        ``tau_max`` is the joints' own limit (this model's :attr:`joint_tau_max` unless given),
        limited by the drives as in the constructor."""
        unknown = [k for k in changes if k not in _FIELDS]
        if unknown:
            near = difflib.get_close_matches(unknown[0], _FIELDS, n=1)
            hint = f"did you mean {near[0]!r}?" if near else f"expected one of {', '.join(_FIELDS)}"
            raise Cobot7TypeError(f"replace: unknown field {unknown[0]!r} ({hint})")
        return dataclasses.replace(self, **{"tau_max": self.joint_tau_max, **changes})

    # --- derived quantities -----------------------------------------------------------------
    @property
    def q_mid(self) -> np.ndarray:
        return 0.5 * (self.q_min + self.q_max)

    @property
    def armature(self) -> np.ndarray:
        """The rotors' inertia reflected to the joints, gear_ratio^2 rotor_inertia (7,), kg m^2:
        added to M's diagonal (the rotor's own gyroscopic terms neglected, as MuJoCo's armature)."""
        return self.gear_ratio**2 * self.rotor_inertia

    @property
    def joint_damping(self) -> np.ndarray:
        """The joints' whole viscous friction, damping + gear_viscous (7,), N m s/rad."""
        return self.damping + self.gear_viscous

    @property
    def has_drives(self) -> bool:
        """Whether the drive trains change the dynamics (armature, gear friction) or the torque
        limit; a [drives] table of gear ratios alone does not."""
        return bool(
            self.rotor_inertia.any()
            or self.gear_viscous.any()
            or self.gear_coulomb.any()
            or np.isfinite(self.motor_tau_max).any()
        )

    def without_drives(self) -> Model:
        """This model without its drive trains (the paper's model): what a controller that does
        not know them computes with. Keeps this model's tau_max (the motor limit taken in: the one
        joint limit every plant and controller holds), not the file's limits.tau_max."""
        n = N_JOINTS
        return self.replace(
            tau_max=self.tau_max,
            gear_ratio=np.ones(n),
            rotor_inertia=np.zeros(n),
            motor_tau_max=np.full(n, np.inf),
            gear_viscous=np.zeros(n),
            gear_coulomb=np.zeros(n),
        )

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
            cached = np.ascontiguousarray(
                np.concatenate(
                    [
                        self.d,
                        self.a,
                        self.alpha,
                        mass,
                        com.ravel(),
                        inertia.ravel(),
                        self.gravity,
                        self.joint_damping,
                        self.armature,
                        self.gear_coulomb,
                        [self.coulomb_velocity],
                    ]
                ),
                dtype=np.float64,
            )
            cached.setflags(write=False)
            self.__dict__["_c_params"] = cached  # frozen dataclass: bypass __setattr__ for the cache
        return cached

    def __repr__(self) -> str:
        return (
            f"Model({self.name!r}, variant={self.variant!r}, total mass "
            f"{self.mass.sum():.2f} kg, payload {self.payload_mass:g} kg)"
        )


_FIELDS = tuple(f.name for f in dataclasses.fields(Model) if f.init)
