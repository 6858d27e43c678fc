"""The model file's checks, in one table (:data:`RANGES`) that :mod:`cobot7_env.model.params`'s
docstring prints: the ranges, the value checks every :class:`~cobot7_env.model.params.Model`
runs, and the reading of the file's layout (tables, keys, nearest names)."""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..errors import ModelError

#: A :class:`~cobot7_env.model.params.Model` in the annotations below (params imports this module).
_Model = Any

N_JOINTS = 7
DATA_FILE = Path(__file__).resolve().parents[1] / "data" / "cobot7.toml"
#: The shipped example with drive trains (docs/model.md#drives): a [drives] table on the base DATA_FILE.
DRIVES_FILE = DATA_FILE.with_name("cobot7_drives.toml")
VARIANTS = ("default", "paper")
_INF, _2PI = math.inf, 2 * math.pi


class Range(NamedTuple):
    """One row of :data:`RANGES`: ``name`` is the Model field ([i] a joint or link, [k] x/y/z),
    ``entry`` the file's; values must be > ``low`` (``>=`` unless ``open_low``) always, and within
    ``lo .. hi`` unless ``check_ranges=False``."""

    name: str
    entry: str
    unit: str
    low: float = -_INF
    open_low: bool = False
    lo: float = -_INF
    hi: float = _INF


#: The one table of value ranges: the checks and the module docstring's table are made from it.
RANGES = (
    Range("d[i]", "dh.d[i]", "m", lo=-10, hi=10),
    Range("a[i]", "dh.a[i]", "m", lo=-10, hi=10),
    Range("alpha[i]", "dh.alpha_deg[i]", "rad", lo=-_2PI, hi=_2PI),
    Range("q_min[i]", "limits.q_min_deg[i]", "rad", lo=-_2PI, hi=_2PI),
    Range("q_max[i]", "limits.q_max_deg[i]", "rad", lo=-_2PI, hi=_2PI),
    Range("q_max[i] - q_min[i]", "limits.q_max_deg[i] - q_min_deg[i]", "rad", 0, True, hi=_2PI),
    Range("tau_max[i]", "limits.tau_max[i]", "N m", 0, True),
    Range("qd_max[i]", "limits.qd_max[i]", "rad/s", 0, True),
    Range("qd_limit[i]", "limits.qd_limit[i]", "rad/s", 0, True),
    Range("mass[i]", "link[i].mass", "kg", 0, True, hi=1000),
    Range("com[i][k]", "link[i].com[k]", "m", lo=-10, hi=10),
    Range("inertia[i] moment", "link[i].inertia moment", "kg m^2", 0, True, hi=1000),
    Range("inertia[i] triangle", "link[i].inertia triangle", "kg m^2", 0),
    Range("gravity[k]", "gravity.g[k]", "m/s^2", lo=-100, hi=100),
    Range("payload_mass", "payload.mass", "kg", 0, hi=1000),
    Range("payload_offset[k]", "payload.offset[k]", "m", lo=-10, hi=10),
    Range("damping[i]", "damping.b[i]", "N m s/rad", 0, hi=1e4),
    Range("gear_ratio[i]", "drives.gear_ratio[i]", "1", 0, True, hi=1e4),
    Range("rotor_inertia[i]", "drives.rotor_inertia[i]", "kg m^2", 0, hi=1),
    Range("motor_tau_max[i]", "drives.motor_tau_max[i]", "N m", 0, True),
    Range("gear_viscous[i]", "drives.viscous[i]", "N m s/rad", 0, hi=1e4),
    Range("gear_coulomb[i]", "drives.coulomb[i]", "N m", 0, hi=1000),
    Range("coulomb_velocity", "drives.coulomb_velocity", "rad/s", 0, True, hi=10),
)


def _triangle_margin(model: _Model) -> np.ndarray:
    """Per link, the two smaller principal moments' sum less the largest (relative slack 1e-12);
    zeros for the ``paper`` variant (Table 3 breaks it on links 2 and 3)."""
    moments = np.linalg.eigvalsh(model.inertia)
    margin = moments.sum(axis=1) * (1 + 1e-12) - 2 * moments[:, -1]
    return np.zeros(N_JOINTS) if model.variant == "paper" else margin


#: What each row checks, computed from a model (default: the field its name starts with).
_DERIVED: dict[str, Callable[[_Model], np.ndarray]] = {
    "q_max[i] - q_min[i]": lambda m: m.q_max - m.q_min,
    "inertia[i] moment": lambda m: np.linalg.eigvalsh(m.inertia),
    "inertia[i] triangle": _triangle_margin,
}


#: Model array fields and their shapes.
_SHAPES = {
    "d": (7,),
    "a": (7,),
    "alpha": (7,),
    "q_min": (7,),
    "q_max": (7,),
    "tau_max": (7,),
    "qd_max": (7,),
    "qd_limit": (7,),
    "mass": (7,),
    "com": (7, 3),
    "inertia": (7, 3, 3),
    "gravity": (3,),
    "payload_mass": (),
    "payload_offset": (3,),
    "damping": (7,),
    "gear_ratio": (7,),
    "rotor_inertia": (7,),
    "motor_tau_max": (7,),
    "gear_viscous": (7,),
    "gear_coulomb": (7,),
    "coulomb_velocity": (),
}
#: Model fields that are one number, not an array.
SCALARS = ("payload_mass", "coulomb_velocity")


def _num(x: float, deg: bool = False) -> str:
    if deg:
        return f"{math.degrees(x):.12g}"
    if x and abs(x) == _2PI:
        return "-2 pi" if x < 0 else "2 pi"
    return f"{x:.12g}"


def _bounds(row: Range, plausible: bool, deg: bool = False) -> str:
    if not plausible:
        return "" if row.low == -_INF else f"{'>' if row.open_low else '>='} {_num(row.low, deg)}"
    hi = "" if row.hi == _INF else _num(row.hi, deg)
    return f"{_num(row.lo, deg)} .. {hi}" if row.lo != -_INF else f"<= {hi}" if hi else ""


def ranges_table() -> str:
    """:data:`RANGES` as the reStructuredText table in this module's docstring."""
    head = ("field", "file entry", "unit", "required", "plausible")
    rows = [(r.name, r.entry, r.unit, _bounds(r, False), _bounds(r, True)) for r in RANGES]
    widths = [max(len(row[c]) for row in [head, *rows]) for c in range(5)]
    rule = tuple("=" * w for w in widths)
    lines = [" ".join(s.ljust(w) for s, w in zip(ln, widths)) for ln in [rule, head, rule, *rows, rule]]
    return "\n".join("    " + ln.rstrip() for ln in lines)


def _label(row: Range, idx: tuple[int, ...], file_key: str | None = None) -> str:
    """The entry ``row`` at index ``idx`` names: the file's (1-based) if ``file_key`` (the inertia
    key read) is given, else the Model field (0-based)."""
    i = idx[0] if "[i]" in row.name else 0
    k = idx[-1] if "[k]" in row.name else 0
    if file_key is None:
        where = f" ({'link' if row.entry.startswith('link') else 'joint'} {i + 1})" if "[i]" in row.name else ""
        return row.name.replace("[i]", f"[{i}]").replace("[k]", f"[{k}]") + where
    label = row.entry.replace("[i]", f"[{i + 1}]").replace("[k]", f"[{k + 1}]")
    return label.replace(".inertia", f".{file_key}")


class _RangeViolation(NamedTuple):
    row: Range
    idx: tuple[int, ...]
    value: float
    plausible: bool

    def message(self, file_key: str | None = None) -> str:
        deg = file_key is not None and self.row.unit == "rad"  # the file's angles are degrees
        unit = "deg" if deg else self.row.unit
        what = "a plausible value" if self.plausible else "a value"
        hint = "; check_ranges=False lifts this bound" if self.plausible else ""
        if 0 < self.value < _TINY:
            hint = f" (a subnormal number, below {_TINY:.3g}: its inverse overflows)"
        unit = "" if unit == "1" else f" {unit}"  # a ratio: no unit to print
        return (
            f"{_label(self.row, self.idx, file_key)} = {_num(self.value, deg)}{unit}: expected "
            f"{what} {_bounds(self.row, self.plausible, deg)}{unit}{hint}"
        )


def _non_number(x: Any, idx: tuple[int, ...] = ()) -> tuple[tuple[int, ...], Any] | None:
    """The index and value of the first leaf of ``x`` that is not a real number (bools and
    strings are not), or None."""
    if isinstance(x, np.ndarray):
        if x.dtype.kind in "iuf":
            return None
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        for j, item in enumerate(x):
            bad = _non_number(item, idx + (j,))
            if bad is not None:
                return bad
        return None
    ok = isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))
    return None if ok else (idx, x)


def _short(x: Any) -> str:
    text = repr(x.tolist() if isinstance(x, np.ndarray) else x)
    return text if len(text) <= 80 else text[:77] + "..."


def _numbers(x: Any, shape: tuple[int, ...], name: str, base: int = 0, inf: bool = False) -> np.ndarray:
    """``x`` as a read-only float64 array of ``shape``, or a ModelError naming ``name`` (indices
    from ``base``), the value and what was expected; finite, or with ``inf`` finite or +inf."""
    want = "a number" if not shape else " x ".join(map(str, shape)) + " numbers"
    bad = _non_number(x)
    if bad is not None:
        idx, leaf = bad
        kind = {bool: "boolean", np.bool_: "boolean", str: "string"}.get(type(leaf), type(leaf).__name__)
        where = name + "".join(f"[{j + base}]" for j in idx)
        raise ModelError(f"{where} = {_short(leaf)}: expected {'a number' if idx else want}, not a {kind}")
    try:
        arr = np.array(x, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ModelError(f"{name} = {_short(x)}: expected {want} ({exc})") from None
    if arr.shape != shape:
        raise ModelError(f"{name} = {_short(x)}: expected {want}, got shape {arr.shape}")
    nonfinite = ~(np.isfinite(arr) | (arr == math.inf)) if inf else ~np.isfinite(arr)
    if nonfinite.any():
        idx = tuple(int(j) for j in np.argwhere(nonfinite)[0])
        where = name + "".join(f"[{j + base}]" for j in idx)
        raise ModelError(f"{where} = {arr[idx]}: expected a finite number{' or inf (none)' if inf else ''}")
    arr.setflags(write=False)
    return arr


#: The smallest normal float64: a quantity that must be > 0 (a mass, a moment of inertia, a limit)
#: must be at least this, since the dynamics divide by it (1 / 5e-324 is inf).
_TINY = float(np.finfo(np.float64).tiny)


def _check_ranges(model: _Model) -> _RangeViolation | None:
    """The first value of ``model`` outside :data:`RANGES`, or None."""
    for row in RANGES:
        getter = _DERIVED.get(row.name)
        values = np.asarray(getter(model) if getter else getattr(model, row.name.split("[")[0]))
        low_ok = (values >= _TINY if row.low == 0 else values > row.low) if row.open_low else values >= row.low
        checks = [(False, ~low_ok)]
        if model.check_ranges:
            checks.append((True, (values < row.lo) | (values > row.hi)))
        for plausible, bad in checks:
            if np.any(bad):
                idx = tuple(int(j) for j in np.argwhere(bad)[0])
                return _RangeViolation(row, idx, float(values[idx]), plausible)
    return None


# --- the file's layout -------------------------------------------------------------------------
#: Model field -> (table, key) of the file; keys ending in _deg hold degrees.
_FILE = {
    "d": ("dh", "d"),
    "a": ("dh", "a"),
    "alpha": ("dh", "alpha_deg"),
    "q_min": ("limits", "q_min_deg"),
    "q_max": ("limits", "q_max_deg"),
    "tau_max": ("limits", "tau_max"),
    "qd_max": ("limits", "qd_max"),
    "qd_limit": ("limits", "qd_limit"),
    "gravity": ("gravity", "g"),
    "payload_mass": ("payload", "mass"),
    "payload_offset": ("payload", "offset"),
    "damping": ("damping", "b"),
    "gear_ratio": ("drives", "gear_ratio"),
    "rotor_inertia": ("drives", "rotor_inertia"),
    "motor_tau_max": ("drives", "motor_tau_max"),
    "gear_viscous": ("drives", "viscous"),
    "gear_coulomb": ("drives", "coulomb"),
    "coulomb_velocity": ("drives", "coulomb_velocity"),
}
_TABLES = {t: tuple(k for tt, k in _FILE.values() if tt == t) for t, _ in _FILE.values()}
_DEFAULTS: dict[str, dict[str, Any]] = {
    "payload": {"mass": 0.0, "offset": [0.0] * 3},
    "damping": {"b": [0.0] * N_JOINTS},
    # No drive trains (the paper's model): direct drives without rotor, limit or friction.
    "drives": {"gear_ratio": [1.0] * N_JOINTS, "rotor_inertia": [0.0] * N_JOINTS},
}
#: Keys a table may leave out, with their values (the table itself is required, or in _DEFAULTS).
#: coulomb_velocity: the smoothing speed v_eps of the Coulomb law tau_c tanh(qd / v_eps)
#: (docs/model.md#drives): 0.01 rad/s, a hundredth of the paths' joint speeds, so that the law is
#: within 2 % of tau_c sign(qd) beyond 0.023 rad/s.
_OPTIONAL: dict[str, dict[str, Any]] = {
    "limits": {"qd_limit": [math.inf] * N_JOINTS},
    "drives": {
        "motor_tau_max": [math.inf] * N_JOINTS,
        "viscous": [0.0] * N_JOINTS,
        "coulomb": [0.0] * N_JOINTS,
        "coulomb_velocity": 0.01,
    },
}
#: Keys a table must give where the file has it (its absence defaults them).
_GIVEN = {"drives": ("gear_ratio", "rotor_inertia")}
#: Fields whose entries may be +inf (none): every other number must be finite.
UNBOUNDED = ("qd_limit", "motor_tau_max")
_TOP_KEYS = ("name", "version", "link", *_TABLES, "control", "clik", "cases")  # last 3: spec.py's
_LINK_KEYS = ("mass", "com", "inertia", "inertia_paper")


def _known(table: dict, known: tuple[str, ...], where: str) -> None:
    """Refuse a key of ``table`` not in ``known``, naming it and the nearest known one."""
    for key in table:
        if key not in known:
            near = difflib.get_close_matches(str(key), known, n=1)
            hint = f"did you mean {near[0]!r}?" if near else f"expected one of {', '.join(known)}"
            raise ModelError(f"unknown {'table' if isinstance(table[key], dict) else 'key'} '{where}{key}' ({hint})")


def _links(raw: dict, inertia_key: str) -> dict[str, list]:
    links = raw.get("link")
    if not isinstance(links, list) or len(links) != N_JOINTS or not all(isinstance(x, dict) for x in links):
        got = f"{len(links)} items" if isinstance(links, list) else _short(links)
        raise ModelError(f"link: expected {N_JOINTS} [[link]] tables, got {got}")
    out: dict[str, list] = {"mass": [], "com": [], "inertia": []}
    for i, link in enumerate(links, start=1):
        _known(link, _LINK_KEYS, f"link[{i}].")
        for key in ("mass", "com", inertia_key):
            if key not in link:
                raise ModelError(f"missing key 'link[{i}].{key}'")
        out["mass"].append(_numbers(link["mass"], (), f"link[{i}].mass"))
        out["com"].append(_numbers(link["com"], (3,), f"link[{i}].com", base=1))
        for key in ("inertia", "inertia_paper"):  # both must be numbers; the variant's is used
            if key in link:
                moments = _numbers(link[key], (3,), f"link[{i}].{key}", base=1)
                if key == inertia_key:
                    out["inertia"].append(np.diag(moments))
    return out


def _read(raw: Any, inertia_key: str) -> dict[str, Any]:
    """The Model's fields (but variant) from a parsed model file: its layout and the type and
    shape of each entry are checked here, the values by the Model."""
    if not isinstance(raw, dict):
        raise ModelError(f"expected a table of the model file's tables, got {_short(raw)}")
    _known(raw, _TOP_KEYS, "")
    version, name = raw.get("version", 1), raw.get("name", "cobot7")
    if type(version) is not int or version != 1:
        raise ModelError(f"version = {_short(version)}: expected 1")
    if not isinstance(name, str):
        raise ModelError(f"name = {_short(name)}: expected a string")
    tables = {}
    for t, keys in _TABLES.items():
        table = raw.get(t, _DEFAULTS.get(t))
        if not isinstance(table, dict):
            raise ModelError(
                f"missing table [{t}]" if table is None else f"{t} = {_short(table)}: expected a [{t}] table"
            )
        _known(table, keys, f"{t}.")
        if t in raw:
            for key in _GIVEN.get(t, ()):
                if key not in table:
                    raise ModelError(f"missing key '{t}.{key}'")
        tables[t] = {**_DEFAULTS.get(t, {}), **_OPTIONAL.get(t, {}), **table}
    fields: dict[str, Any] = {"name": name, **_links(raw, inertia_key)}
    for field, (t, key) in _FILE.items():
        if key not in tables[t]:
            raise ModelError(f"missing key '{t}.{key}'")
        value = _numbers(tables[t][key], _SHAPES[field], f"{t}.{key}", base=1, inf=field in UNBOUNDED)
        fields[field] = np.deg2rad(value) if key.endswith("_deg") else value
    return fields
