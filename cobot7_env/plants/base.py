"""The plant interface every engine implements, and the registry that names them.

A plant is the simulated arm a controller drives at a fixed tick ``dt``::

    plant.dt                      # the tick, s
    plant.reset(q0, qd0=None)     # at q0 (rad), at rest unless qd0 (rad/s), time 0
    plant.step(tau)               # one tick with the joint torque tau (7,), N m, held
    plant.step_many(tau, n)       # n ticks under one constant tau (an engine may do it faster)
    plant.state() -> (q, qd)      # fresh arrays (7,), rad and rad/s
    plant.close()                 # idempotent

and optionally ``plant.set_damping(b)``: the joints' viscous damping b (7,), N m s/rad, from the
next tick on, integrated inside the engine's physics (the envs pass the model's damping plus the
mismatch's friction at every reset; a plant without it gets that friction as an explicit torque).

``make_plant(name, model, dt=..., **opts)`` builds a registered one. The registry is the one list
of plants: each is a :class:`PlantInfo` (its factory, and the words help texts, logs and the bench
name it by), which the envs' ``plant=``, the CLI's choices, ``cobot7 bench --engines``,
``cobot7 reproduce`` and the generated docstrings read. Adding an engine is one module with its
class plus one record in :data:`BUILTIN` (or a call to :func:`register_plant`); tasks, envs and
the controller only ever see this protocol. A plant that can draw itself offers ``renderer`` (see
:class:`cobot7_env.plants.pybullet.PyBulletPlant`); the protocol does not require it.

Plants of other packages. A distribution adds a plant through the entry-point group
``cobot7.plants`` (as Gymnasium's plugins add envs), in its ``pyproject.toml``::

    [project.entry-points."cobot7.plants"]
    toy = "toyplant:PLANT"

``toyplant.PLANT`` is a :class:`PlantInfo` named ``"toy"`` (its factory best a "module:attribute"
string, so that describing the plant imports no engine) or the factory itself. Listing the plants
(:func:`plant_names`, ``cobot7 --help``, an env's check of ``plant=``) reads the entry points'
names from the installed metadata and imports nothing; an entry point is loaded, once, when its
plant is first used or described (:func:`plant_info`), and one that does not load is a one-line
:class:`~cobot7_env.errors.PluginError` naming it and its distribution. A name registered in this
process (the built-ins included) wins over an entry point of the same name; of two distributions
declaring one name, the first on ``sys.path`` wins, as for imports.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import numbers
from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, PluginError, short_repr
from ..export.fmu_variables import RUNAWAY_Q, RUNAWAY_QD
from ..model.kinematics import as_real_array
from ..model.modelfile import RANGES

__all__ = [
    "Plant",
    "PlantBase",
    "PlantInfo",
    "ENTRY_POINT_GROUP",
    "BUILTIN",
    "register_plant",
    "plant_names",
    "plant_info",
    "plant_factory",
    "make_plant",
    "MAX_IMAGE_SIZE",
    "MAX_DAMPING",
    "check_image_size",
    "check_damping",
    "runaway",
    "speed_limit",
    "hold_speed_limit",
]

#: Largest image side a plant's renderer draws (and an env's rgb_array frame), pixels: PyBullet's
#: TinyRenderer aborts the whole process (``std::bad_alloc``, exit 134) on a non-positive size or
#: one it cannot allocate.
MAX_IMAGE_SIZE = 8192


def check_image_size(name: str, value) -> int:
    """An image side: an int (numpy integers too, not bool) in [1, MAX_IMAGE_SIZE]."""
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        raise Cobot7TypeError(
            f"{name}: expected an int number of pixels in [1, {MAX_IMAGE_SIZE}], "
            f"got {short_repr(value)} ({type(value).__name__})"
        )
    if not 1 <= int(value) <= MAX_IMAGE_SIZE:
        raise Cobot7ValueError(f"{name}: expected a number of pixels in [1, {MAX_IMAGE_SIZE}], got {value!r}")
    return int(value)


def runaway(q: np.ndarray, qd: np.ndarray | None = None) -> bool:
    """Whether a plant's state has diverged: a NaN or inf, or a joint beyond the runaway bounds
    ``RUNAWAY_Q`` rad, ``RUNAWAY_QD`` rad/s (the FMU's, export/fmu_variables.py: no motion of the
    arm comes near them). The one test of every engine's state: the envs end the episode on it
    (``termination_reason`` "non_finite_state"), whichever plant ran. ``q`` alone when ``qd`` is
    None (a speed runs away first: the per-tick test)."""
    for x, bound in ((q, RUNAWAY_QD if qd is None else RUNAWAY_Q), (qd, RUNAWAY_QD)):
        if x is None:
            continue
        v = x.tolist()  # lists: ~4x cheaper than numpy's reductions on 7 numbers, and no warnings
        if not (max(v) < bound and min(v) > -bound and math.isfinite(sum(v))):  # NaN fails the sum
            return True
    return False


def speed_limit(model) -> np.ndarray | None:
    """The model's hard joint-speed limit ``qd_limit`` (7,) rad/s, or None where it has none (all
    inf): what a plant holds at the end of every tick (:func:`hold_speed_limit`)."""
    limit = np.asarray(model.qd_limit, dtype=np.float64)
    return limit.copy() if np.isfinite(limit).any() else None


def hold_speed_limit(qd_limit: np.ndarray, dt: float, q_start: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """The speed limit held over a tick of ``dt`` from ``q_start`` (csrc/c7plant.c's
    c7_hold_speed_limit, for the plants outside C), in place: each joint's speed clipped to
    [-qd_limit, qd_limit] and its displacement ``q - q_start`` to [-qd_limit dt, qd_limit dt] (an
    engine integrates the position with the speeds inside the tick, which full torques take past
    the limit: a wrist joint gains 20 rad/s in a 1 ms tick). Returns the joints it changed (7,)
    bool."""
    step = qd_limit * dt
    over = (np.abs(qd) > qd_limit) | (np.abs(q - q_start) > step)
    if over.any():
        np.clip(qd, -qd_limit, qd_limit, out=qd)
        np.clip(q, q_start - step, q_start + step, out=q)
    return over


#: The largest joint damping a plant takes, N m s/rad: the model file's range of damping.b.
MAX_DAMPING = next(r.hi for r in RANGES if r.name == "damping[i]")


def check_damping(b) -> np.ndarray:
    """A joint damping ``b``: 7 real numbers in [0, MAX_DAMPING] N m s/rad, as a new float64 array."""
    arr = as_real_array(b, "damping").copy()
    if not ((arr >= 0).all() and (arr <= MAX_DAMPING).all()):
        raise Cobot7ValueError(f"damping: expected values in [0, {MAX_DAMPING:g}] N m s/rad, got {arr.tolist()}")
    return arr


@runtime_checkable
class Plant(Protocol):
    """What a controller needs of a simulated arm (see the module docstring)."""

    dt: float

    def reset(self, q0, qd0=None) -> None: ...

    def step(self, tau) -> None: ...

    def step_many(self, tau, n: int) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray]: ...

    def close(self) -> None: ...


class PlantBase:
    """Defaults for a plant: ``step_many`` as ``n`` calls of ``step``, and a context manager."""

    if TYPE_CHECKING:  # what each plant defines (Plant); declared for the type checker only

        def step(self, tau) -> None: ...

        def close(self) -> None: ...

    def step_many(self, tau, n: int) -> None:
        for _ in range(n):
            self.step(tau)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: The group of the entry points other distributions declare their plants in.
ENTRY_POINT_GROUP = "cobot7.plants"


@dataclasses.dataclass(frozen=True)
class PlantInfo:
    """One registered plant.

    Attributes:
        name: what ``plant=``, ``--plant`` and ``--engines`` call it.
        factory: ``factory(model, *, dt, **opts) -> Plant``, or its "module:attribute" (imported on
            first use, so that naming or listing a plant imports no engine).
        label: how the reproduce log, Fig. 5 and report.md name it (default: ``name``).
        description: one sentence for the files that name it (bench.json's ``engines``, the bench
            tables' header; default: ``label``).
        note: the words in brackets after its name in help texts (default: "the X extra" for a
            plant that needs the extra X, else none).
        extra: the pip extra it needs beyond the base install (None: none).
        module: the module that extra installs, imported to check it (default: ``extra``).
        bench: whether ``cobot7 bench --engines`` offers it.
    """

    name: str
    factory: str | Callable[..., Plant]
    label: str = ""
    description: str = ""
    note: str = ""
    extra: str | None = None
    module: str | None = None
    bench: bool = True

    def __post_init__(self) -> None:
        _check_entry("PlantInfo", self.name, self.factory)
        for field in ("label", "description", "note"):
            if not isinstance(getattr(self, field), str):
                raise Cobot7TypeError(
                    f"PlantInfo: {field} of {self.name!r} must be a str, got {getattr(self, field)!r}"
                )
        for field in ("extra", "module"):
            value = getattr(self, field)
            if value is not None and not (isinstance(value, str) and value):
                raise Cobot7TypeError(
                    f"PlantInfo: {field} of {self.name!r} must be None or a non-empty str, got {value!r}"
                )
        if not isinstance(self.bench, bool):
            raise Cobot7TypeError(f"PlantInfo: bench of {self.name!r} must be a bool, got {self.bench!r}")
        object.__setattr__(self, "label", self.label or self.name)
        object.__setattr__(self, "description", self.description or self.label)
        object.__setattr__(self, "module", self.module or self.extra)
        if not self.note and self.extra:
            object.__setattr__(self, "note", f"the {self.extra} extra")


def _check_entry(where: str, name, factory) -> None:
    if not isinstance(name, str) or not name:
        raise Cobot7TypeError(f"{where}: name must be a non-empty str, got {name!r}")
    if not (callable(factory) or (isinstance(factory, str) and factory.count(":") == 1)):
        raise Cobot7TypeError(f"{where}: factory for {name!r} must be callable or 'module:attribute', got {factory!r}")


#: The engines this package ships, in the order help texts list them.
BUILTIN = (
    PlantInfo(
        "pybullet",
        "cobot7_env.plants.pybullet:PyBulletPlant",
        label="PyBullet",
        description="PyBullet (the envs' default plant; the shipped configs train on it)",
    ),
    PlantInfo(
        "mujoco",
        "cobot7_env.plants.mujoco:MujocoPlant",
        label="MuJoCo",
        description="MuJoCo, generated from the same model file (the mujoco extra)",
        extra="mujoco",
    ),
    PlantInfo(
        "ideal",
        "cobot7_env.plants.ideal:IdealPlant",
        description="the model's own dynamics eq. (20), RK4 in C",
        note="the model's own RK4",
    ),
    # Not offered by the bench: each env would build (or find) the FMU with a C compiler.
    PlantInfo(
        "fmu",
        "cobot7_env.plants.fmu:FmuPlant",
        label="FMU",
        description="the dynamics FMU (Cobot7Dynamics.fmu) co-simulated through FMPy",
        note="the FMU via FMPy",
        bench=False,
    ),
)
#: name -> its record (or, as registered by hand, a bare factory or "module:attribute").
_REGISTRY: dict[str, PlantInfo | str | Callable[..., Plant]] = {p.name: p for p in BUILTIN}
#: name -> entry point of ``cobot7.plants``, read once from the installed metadata (None: not yet).
_ENTRY_POINTS: dict[str, EntryPoint] | None = None
#: name -> the record an entry point gave, once loaded.
_LOADED: dict[str, PlantInfo] = {}


def register_plant(
    name: str,
    factory: str | Callable[..., Plant],
    *,
    label: str = "",
    description: str = "",
    note: str = "",
    extra: str | None = None,
    module: str | None = None,
    bench: bool = True,
) -> PlantInfo:
    """Register ``factory(model, *, dt, **opts) -> Plant`` (or its "module:attribute") as ``name``,
    with :class:`PlantInfo`'s other fields; returns the record (a name registered again is replaced)."""
    _check_entry("register_plant", name, factory)
    info = _REGISTRY[name] = PlantInfo(
        name, factory, label=label, description=description, note=note, extra=extra, module=module, bench=bench
    )
    return info


def _entry_points() -> dict[str, EntryPoint]:
    global _ENTRY_POINTS  # noqa: PLW0603  (the entry points, read once on first use; tests reset it)
    if _ENTRY_POINTS is None:
        found: dict[str, EntryPoint] = {}
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            found.setdefault(ep.name, ep)
        _ENTRY_POINTS = found
    return _ENTRY_POINTS


def plant_names(*, bench: bool = False) -> tuple[str, ...]:
    """The registered names (the built-ins first), then those of installed entry points; nothing is
    imported. ``bench=True``: those ``cobot7 bench --engines`` offers (an installed plant not
    loaded yet counts until its record says otherwise)."""
    names = list(_REGISTRY) + [n for n in _entry_points() if n not in _REGISTRY]
    if bench:
        names = [n for n in names if getattr(_peek(n), "bench", True)]
    return tuple(names)


def _unknown(name) -> Cobot7ValueError:
    return Cobot7ValueError(f"plant: unknown name {name!r}; expected one of {plant_names()}")


def _peek(name: str) -> PlantInfo | None:
    """The record of ``name`` if it is known without importing anything, else None."""
    value = _REGISTRY.get(name)
    if value is None:
        return _LOADED.get(name)
    return value if isinstance(value, PlantInfo) else PlantInfo(name, value)


def plant_info(name: str) -> PlantInfo:
    """The record of the plant ``name`` (an installed plant's entry point loaded now, once)."""
    if not isinstance(name, str):
        raise _unknown(name)
    info = _peek(name)
    if info is not None:
        return info
    ep = _entry_points().get(name)
    if ep is None:
        raise _unknown(name)
    info = _LOADED[name] = _load(ep)
    return info


def _where(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    of = f"distribution {dist.name} {dist.version}" if dist is not None else "an unknown distribution"
    return f"plant {ep.name!r}: entry point '{ep.name} = {ep.value}' (group {ENTRY_POINT_GROUP}) of {of}"


def _failed(what: str, exc: BaseException) -> PluginError:
    first = (str(exc).splitlines() or [""])[0]
    return PluginError(f"{what} does not load: {type(exc).__name__}: {first}".rstrip(": "))


def _load(ep: EntryPoint) -> PlantInfo:
    try:
        obj = ep.load()
    except Exception as exc:  # whatever a third party's import raises, said in one line
        raise _failed(_where(ep), exc) from exc
    if isinstance(obj, PlantInfo):
        if obj.name != ep.name:
            raise PluginError(f"{_where(ep)} gives the plant {obj.name!r}, not {ep.name!r}")
        return obj
    if callable(obj):
        return PlantInfo(ep.name, obj)
    raise PluginError(f"{_where(ep)} gives {obj!r} ({type(obj).__name__}), neither a PlantInfo nor a plant factory")


def plant_factory(name: str) -> Callable[..., Plant]:
    """The factory registered as ``name`` (imported now if it was a "module:attribute")."""
    info = plant_info(name)
    if callable(info.factory):
        return info.factory
    module, attr = info.factory.split(":")
    if name in _REGISTRY:  # an engine of this process: its import errors are its own
        factory = getattr(importlib.import_module(module), attr)
        _REGISTRY[name] = dataclasses.replace(info, factory=factory)
        return factory
    try:
        factory = getattr(importlib.import_module(module), attr)
    except Exception as exc:  # an installed plant's: named with its entry point
        raise _failed(f"{_where(_entry_points()[name])}: its factory {info.factory!r}", exc) from exc
    _LOADED[name] = dataclasses.replace(info, factory=factory)
    return factory


def make_plant(name: str, model, dt: float = 1e-3, **opts) -> Plant:
    """A new plant of engine ``name`` for ``model`` at tick ``dt`` (s); ``opts`` go to its factory."""
    return plant_factory(name)(model, dt=dt, **opts)


def listing(names=None, *, quote: bool = False, last: str = " or ") -> str:
    """``pybullet, mujoco (the mujoco extra), ideal (the model's own RK4) or fmu (the FMU via FMPy)``:
    ``names`` (default: :func:`plant_names`) for a help text, each with its note where it is known
    without importing (an installed plant not loaded yet goes by its name); ``quote``: "names"."""
    parts = []
    for name in plant_names() if names is None else names:
        info, word = _peek(name), f'"{name}"' if quote else name
        parts.append(f"{word} ({info.note})" if info is not None and info.note else word)
    return last.join([", ".join(parts[:-1]), parts[-1]]) if len(parts) > 1 else "".join(parts)
