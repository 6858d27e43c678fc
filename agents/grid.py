"""The grid file of ``cobot7 sweep``: its keys, its product, and the cells it resolves to.

A grid is a YAML mapping whose keys are ``cobot7 train``'s options by name (:data:`TRAIN_KEYS`).
A list is an axis and a scalar is shared by every cell; ``hyperparams`` and ``env_kwargs`` take a
mapping, so for them a mapping is shared and a *list of mappings* is an axis (dotted keys nest, as
in ``--hyperparams``); ``engines`` takes a list of engines (trained on at once), so a *list of
lists* is its axis. ``exclude`` lists partial combinations to drop (a value may be a list: any
of them), ``eval`` sets the evaluation of every cell (:data:`EVAL_DEFAULTS`). ``config`` is a
hyperparameter YAML, relative to the grid file's folder (default: the shipped one).

Every cell is resolved as ``cobot7 train`` resolves a run (:func:`cobot7_agents.rundir.new_config`),
which checks every hyperparameter and env kwarg, so a bad grid is one error (naming the key and
the value, or the cell and what is wrong with it) before anything is trained. A cell is keyed by
:func:`cell_hash`: the SHA-256 of its resolved config (without the command line and the config
file's path), the config file's contents and the evaluation settings.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
from pathlib import Path

from cobot7_env.errors import Cobot7ValueError

from . import ALGOS, bounds, runs

#: ``cobot7 train``'s options a grid may set (``env`` is ``--env``), in the order cells are named.
TRAIN_KEYS = (
    "algo",
    "env",
    "control",
    "mismatch",
    "randomize",
    "seed",
    "steps",
    "hyperparams",
    "env_kwargs",
    "config",
    "checkpoint_freq",
    "engines",
)
#: Options whose value is a mapping: a list of mappings is their axis.
MAPPING_KEYS = ("hyperparams", "env_kwargs")
#: Options whose value is a list (``engines``: a name or a list of names): a list of lists is their axis.
LIST_KEYS = ("engines",)
#: The keys that are not training options.
SWEEP_KEYS = ("exclude", "eval")
#: The evaluation of every cell (final model and each checkpoint): deterministic episodes with
#: reset seeds seed, seed + 1, ... on the cell's plant; max_episode_steps None is the env's own.
EVAL_DEFAULTS = {"episodes": 10, "seed": 1000, "max_episode_steps": None, "checkpoints": True}
#: Optional eval keys (a grid without them hashes as before): ``engines``, the engines the final
#: model is also evaluated on, each on ``plants`` ("nominal", "mismatch"; default: the cell's own).
EVAL_OPTIONAL = ("engines", "plants")
PLANTS = ("nominal", "mismatch")
CONTROLS = ("torque", "residual", "task")
#: Bumped when the hash input changes meaning (every cell is then new).
HASH_VERSION = 1


@dataclasses.dataclass
class Cell:
    """One resolved cell: ``params`` (its grid values), ``options`` (TrainOptions fields),
    ``cfg`` (the resolved config), ``hash`` (:func:`cell_hash`) and ``name`` (its directory)."""

    params: dict
    options: dict
    cfg: dict
    hash: str
    name: str
    evaluation: dict

    @property
    def target(self) -> int:
        return int(self.cfg["n_timesteps"])

    def label(self, axes: tuple) -> str:
        return " ".join(f"{k}={_short(self.params[k])}" for k in axes) or self.name


@dataclasses.dataclass
class Grid:
    path: Path
    values: dict  # key -> list of values (an axis) or one value (shared)
    axes: tuple
    exclude: list
    evaluation: dict


def _short(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":")) if isinstance(value, (dict, list)) else str(value)


def _err(path, key: str, value, expected: str) -> Cobot7ValueError:
    return Cobot7ValueError(f"{path}: {key}: expected {expected}, got {value!r}")


def _int(path, key, value, low: int, what: str, none_ok: bool = False):
    if value is None and none_ok:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise _err(path, key, value, f"{what} (an integer >= {low}{', or null' if none_ok else ''})")
    return value


def _nest(path, key: str, mapping) -> dict:
    """A mapping with dotted keys nested (``{"a.b": 1}`` -> ``{"a": {"b": 1}}``)."""
    if not isinstance(mapping, dict):
        raise _err(path, key, mapping, "a mapping (or a list of mappings: an axis)")
    out: dict = {}
    for k, v in mapping.items():
        parts = str(k).split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise _err(path, key, mapping, f"no key set both as a value and inside ({k!r})")
        node[parts[-1]] = _nest(path, key, v) if isinstance(v, dict) else v
    return out


def _is_axis(key: str, value) -> bool:
    """A list is an axis, but for a key whose value is a mapping (then a list of mappings) or a
    list (then a list of lists)."""
    if not isinstance(value, list):
        return False
    if key in MAPPING_KEYS:
        return all(isinstance(v, dict) for v in value)
    if key in LIST_KEYS:
        return bool(value) and all(isinstance(v, list) for v in value)
    return True


def check_value(path, key: str, value, folder: Path):
    """One value of ``key`` (not an axis), normalised; a Cobot7ValueError naming both if bad."""
    if key == "algo":
        if value not in ALGOS:
            raise _err(path, key, value, f"one of {', '.join(ALGOS)}")
    elif key == "env":
        from cobot7_env.envs import ENV_IDS

        if value not in ENV_IDS:
            raise _err(path, key, value, f"a cobot7 env ID ({', '.join(ENV_IDS)})")
    elif key == "control":
        if value is not None and value not in CONTROLS:
            raise _err(path, key, value, f"one of {', '.join(CONTROLS)} (or null: the config's)")
    elif key in ("mismatch", "randomize"):
        if not isinstance(value, bool):
            raise _err(path, key, value, "true or false")
    elif key == "seed":
        return bounds.check_seed(f"{path}: {key}", _int(path, key, value, 0, "a seed"))
    elif key in ("steps", "checkpoint_freq"):
        return _int(path, key, value, 1, "a number of env steps", none_ok=True)
    elif key in MAPPING_KEYS:
        return _nest(path, key, {} if value is None else value)
    elif key == "engines":
        from .engines import check_train_engines

        return None if value is None else list(check_train_engines(value, f"{path}: {key}"))
    elif key == "config":
        if value is None:
            return None
        config = folder / str(value)
        if not isinstance(value, str) or not config.is_file():
            raise _err(path, key, value, "a hyperparameter YAML (a path relative to the grid file) that exists")
        return str(config.resolve())
    return value


def load_grid(path: str | Path) -> Grid:
    """Parse and check a grid file (every key and value; the cells are checked by :func:`cells`)."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise runs.missing_path("GRID", path, "no such grid file (a YAML of cobot7 train options)")
    try:
        data = runs.read_yaml(path)
    except yaml.YAMLError as exc:
        raise Cobot7ValueError(f"{path}: expected YAML, got a syntax error ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict):
        raise Cobot7ValueError(f"{path}: expected a mapping of cobot7 train options, got a {type(data).__name__}")
    for key, value in data.items():
        if key not in TRAIN_KEYS + SWEEP_KEYS:
            raise Cobot7ValueError(
                f"{path}: {key!r} (= {value!r}): not a grid key; expected one of {', '.join(TRAIN_KEYS + SWEEP_KEYS)}"
            )
    for key in ("algo", "env"):
        if key not in data:
            raise Cobot7ValueError(f"{path}: {key}: missing (every cell needs one; a list makes it an axis)")
    values, axes = {}, []
    for key in TRAIN_KEYS:
        if key not in data:
            continue
        value = data[key]
        if _is_axis(key, value):
            if not value:
                raise _err(path, key, value, "a value or a non-empty list of values (an axis)")
            items = [check_value(path, key, v, path.parent) for v in value]
            dupes = [v for i, v in enumerate(items) if v in items[:i]]
            if dupes:
                raise _err(path, key, value, f"an axis without repeated values ({dupes[0]!r} twice)")
            values[key] = items
            axes.append(key)
        else:
            values[key] = check_value(path, key, value, path.parent)
    evaluation = _check_eval(path, data.get("eval"))
    grid = Grid(path, values, tuple(sorted(axes, key=list(data).index)), [], evaluation)
    grid.exclude = _check_exclude(path, data.get("exclude"), grid)
    return grid


def _check_eval(path, value) -> dict:
    if value is None:
        return dict(EVAL_DEFAULTS)
    if not isinstance(value, dict):
        raise _err(path, "eval", value, f"a mapping with some of {', '.join(EVAL_DEFAULTS)}")
    keys = tuple(EVAL_DEFAULTS) + EVAL_OPTIONAL
    bad = sorted(set(value) - set(keys))
    if bad:
        raise Cobot7ValueError(
            f"{path}: eval.{bad[0]} (= {value[bad[0]]!r}): not an eval key; expected one of {', '.join(keys)}"
        )
    out = {**EVAL_DEFAULTS, **value}
    if "engines" in out:
        from .engines import check_train_engines  # any registered plant, the FMU's too

        out["engines"] = list(check_train_engines(out["engines"], f"{path}: eval.engines"))
    if "plants" in out:
        plants = out["plants"]
        if "engines" not in out:
            raise _err(path, "eval.plants", plants, "eval.engines beside it (the plants each engine runs)")
        if not isinstance(plants, list) or not plants or any(p not in PLANTS for p in plants):
            raise _err(path, "eval.plants", plants, f"a list of some of {', '.join(PLANTS)}")
        out["plants"] = list(dict.fromkeys(plants))
    _int(path, "eval.episodes", out["episodes"], 1, "a number of episodes")
    _int(path, "eval.seed", out["seed"], 0, "a reset seed")
    _int(path, "eval.max_episode_steps", out["max_episode_steps"], 1, "a number of steps", none_ok=True)
    for key, high in (("episodes", bounds.MAX_EVAL_EPISODES), ("max_episode_steps", bounds.MAX_EPISODE_STEPS)):
        if (out[key] or 0) > high:  # each cell and checkpoint runs them all
            raise _err(path, f"eval.{key}", out[key], f"at most {high} (a loop of every cell and checkpoint)")
    if not isinstance(out["checkpoints"], bool):
        raise _err(path, "eval.checkpoints", out["checkpoints"], "true or false (evaluate each checkpoint)")
    return out


def _check_exclude(path, value, grid: Grid) -> list:
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(e, dict) and e for e in value):
        raise _err(path, "exclude", value, "a list of partial combinations (mappings of axis -> value)")
    out = []
    for i, entry in enumerate(value):
        rule = {}
        for key, v in entry.items():
            where = f"exclude[{i}].{key}"
            if key not in grid.axes:
                raise _err(path, where, v, f"an axis of the grid ({', '.join(grid.axes) or 'none'})")
            many = _is_axis(key, v)
            items = [check_value(path, where, x, path.parent) for x in (v if many else [v])]
            missing = [x for x in items if x not in grid.values[key]]
            if missing:
                raise _err(path, where, missing[0], f"a value of the {key} axis ({_short(grid.values[key])})")
            rule[key] = items
        out.append(rule)
    return out


def combinations(grid: Grid) -> list[dict]:
    """The product of the axes (the first key of the file outermost) less the excluded ones;
    each is a mapping of every key the grid sets to the cell's value."""
    shared = {k: v for k, v in grid.values.items() if k not in grid.axes}
    out = []
    for combo in itertools.product(*(grid.values[k] for k in grid.axes)):
        params = {**copy.deepcopy(shared), **dict(zip(grid.axes, copy.deepcopy(combo)))}
        if not any(all(params[k] in vs for k, vs in rule.items()) for rule in grid.exclude):
            out.append(params)
    if not out:
        raise Cobot7ValueError(f"{grid.path}: exclude drops every combination; nothing to train")
    return out


def train_options(params: dict) -> dict:
    """The :class:`cobot7_agents.rundir.TrainOptions` fields of a cell's grid values."""
    opts = {("env_id" if k == "env" else k): v for k, v in params.items()}
    opts.setdefault("seed", 0)
    return opts


def cell_hash(cfg: dict, evaluation: dict) -> tuple[str, dict]:
    """(SHA-256 hex, its input) of a resolved config: the config less ``command`` and
    ``config_file`` (the path), plus the config file's SHA-256 (its contents: an edited recipe,
    even a comment, is a new cell), the evaluation settings and :data:`HASH_VERSION`."""
    config = {k: v for k, v in cfg.items() if k not in ("command", "config_file")}
    data = Path(cfg["config_file"]).read_bytes()
    payload = {
        "version": HASH_VERSION,
        "config": runs._plain(config),
        "evaluation": dict(evaluation),
        "config_file_sha256": hashlib.sha256(data).hexdigest(),
    }
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest(), payload


def resolve_cell(grid: Grid, params: dict) -> Cell:
    """The cell of one combination, resolved and checked as ``cobot7 train`` would."""
    from .rundir import TrainOptions, new_config

    options = train_options(params)
    try:
        cfg = new_config(TrainOptions(**options))
    except Cobot7ValueError as exc:
        label = " ".join(f"{k}={_short(params[k])}" for k in grid.axes)
        raise Cobot7ValueError(f"{grid.path}: cell {label or '(the only one)'}: {exc}") from None
    digest, _ = cell_hash(cfg, grid.evaluation)
    base = runs.default_run_dir(
        cfg["algo"],
        cfg["env_id"],
        cfg["env_kwargs"]["control"],
        cfg["seed"],
        cfg["mismatch"],
        root=".",
        engines=cfg.get("engines"),
        randomize=cfg.get("randomize", False),
    ).name
    return Cell(params, options, cfg, digest, f"{base}-{digest[:12]}", grid.evaluation)


def cells(grid: Grid) -> list[Cell]:
    """Every distinct cell of the grid (two combinations that resolve alike are one cell)."""
    out, seen = [], set()
    for params in combinations(grid):
        cell = resolve_cell(grid, params)
        if cell.hash not in seen:
            seen.add(cell.hash)
            out.append(cell)
    return out
