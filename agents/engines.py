"""The physics engines of training and benchmarking: ``cobot7 train --engines`` (a run trained on
several engines at once) and ``cobot7 bench --engines`` (every policy evaluated on each).

Training across engines (:func:`check_train_engines`, :func:`apply_train_engines`). A run whose
config has ``engines: [e0, e1, ...]`` trains on one vector env whose env of rank r runs engine
``e[r % k]`` (the env kwarg ``plant``): n_envs is the number of engines (or the config's n_envs
where that is a multiple of it), every env with its own seeded resets and monitor file. More envs
collect more transitions per env step, so the update-to-data ratio of the config is kept: an
off-policy algorithm's ``gradient_steps`` is multiplied by n_envs over the config's n_envs
(unless the hyperparameters set it, or it is -1, SB3's "one per transition"); PPO keeps ``n_steps``
per env (a rollout of n_steps x n_envs). A run of several envs checkpoints between rollouts, not
on episode ends (:mod:`cobot7_agents.checkpoints`): its resume continues the run, not bit for bit.
Its evaluation during a sweep runs on the first engine; ``cobot7 bench --engines`` evaluates it on
each. Its ``train_engine`` is the engines joined by ``+``.

Sim-to-sim in ``cobot7 bench --engines``: every policy evaluated on each physics engine.

A run is trained on one engine (its env's ``plant``, PyBullet unless its config says otherwise);
the benchmark evaluates it, and the expert as the baseline, on each engine of ``--engines`` with
the same seeds, interface and mismatch, so that the table shows e.g. "trained on pybullet,
evaluated on mujoco" beside the PyBullet row: how much of a policy is the engine's rather than
the model's. The engines are plants of :mod:`cobot7_env.plants` built from the same model file
(the mismatch's payload and friction included): those of the plant registry whose record offers
the bench (:func:`offered`; all but the FMU, and another package's plants too).

Files. A bench whose runs were all trained on PyBullet and that evaluates on PyBullet alone (the
default) writes exactly the files it always wrote. Otherwise every table, the CSV and each JSON
row gain two columns after ``plant``: ``engine`` (evaluated on) and ``train_engine`` (trained on;
``-`` for the expert, which is not trained); ``bench.json`` and ``bench_meta.json`` gain
``engines`` ({name: description}), the plots' names end in ``_<engine>``, and rows are ordered
env, plant, policy, engine (one policy's engines side by side).
"""

from __future__ import annotations

from cobot7_env.errors import Cobot7ValueError, require
from cobot7_env.plants.base import listing, plant_info, plant_names

#: The engine of today's benchmark (and of a run whose config names no plant).
DEFAULT_ENGINE = "pybullet"
DEFAULT_ENGINES = (DEFAULT_ENGINE,)
#: The columns a bench over other engines adds after ``plant``, and their headers.
COLUMNS = ("engine", "train_engine")
HEADERS = {"engine": "evaluated on", "train_engine": "trained on"}
#: ``train_engine`` of the expert (the paper's controller, not trained).
NOT_TRAINED = "-"
#: What joins the engines of a run trained on several (its ``train_engine``).
JOIN = "+"


def offered() -> tuple[str, ...]:
    """The engines ``--engines`` accepts: the registered plants the bench offers
    (:class:`cobot7_env.plants.base.PlantInfo`'s ``bench``), in the registry's order."""
    return plant_names(bench=True)


def __getattr__(name: str):
    # Read from the registry when asked, so that a plant registered later is in them too.
    if name == "ENGINES":  # name -> what it is, of the engines --engines accepts
        return {e: plant_info(e).description for e in offered()}
    if name == "HELP":  # the help of --engines
        return (
            f"engines to evaluate each policy and the expert on: {listing(offered(), last=', ')}; "
            "beyond pybullet alone the tables gain 'evaluated on' and 'trained on'"
        )
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def check_engines(engines) -> tuple[str, ...]:
    """The engines of ``--engines`` (duplicates dropped, order kept), each importable: an unknown
    name is a Cobot7ValueError naming it and the choices, a missing extra a MissingExtraError."""
    if isinstance(engines, str):
        engines = (engines,)
    engines = tuple(dict.fromkeys(engines))
    names = plant_names()
    for engine in (e for e in engines if e in names):
        plant_info(engine)  # an installed plant's record (its bench flag) loaded, or its PluginError
    choices = offered()
    bad = [e for e in engines if e not in choices]
    if bad or not engines:
        got = ", ".join(map(repr, bad)) if bad else "none"
        raise Cobot7ValueError(f"--engines: expected some of {', '.join(choices)}, got {got}")
    for engine in engines:
        info = plant_info(engine)
        if info.module:  # set with the extra
            require(info.module, info.extra)
    return engines


def train_engine(run: dict | None) -> str:
    """The engine a run was trained on (its config's ``env_kwargs.plant``; the engines joined by
    :data:`JOIN` for a run trained on several); ``-`` for the expert."""
    if run is None:
        return NOT_TRAINED
    if run["cfg"].get("engines"):
        return JOIN.join(run["cfg"]["engines"])
    return str((run["cfg"].get("env_kwargs") or {}).get("plant", DEFAULT_ENGINE))


def check_train_engines(engines, where: str = "--engines") -> tuple[str, ...]:
    """The engines a run trains on: one or more registered plant names (the FMU's too), each once,
    each importable (a missing extra is its MissingExtraError); else a Cobot7ValueError naming
    ``where``, the value and the choices."""
    names = plant_names()
    if isinstance(engines, str):
        engines = (engines,)
    if not isinstance(engines, (list, tuple)) or not engines or not all(isinstance(e, str) for e in engines):
        raise Cobot7ValueError(f"{where}: expected one or more engines of {', '.join(names)}, got {engines!r}")
    bad = [e for e in engines if e not in names]
    if bad:
        raise Cobot7ValueError(f"{where}: expected engines of {', '.join(names)}, got {', '.join(map(repr, bad))}")
    twice = [e for i, e in enumerate(engines) if e in engines[:i]]
    if twice:
        raise Cobot7ValueError(
            f"{where}: {twice[0]!r} twice in {list(engines)}; expected each engine once (more envs: n_envs)"
        )
    for engine in engines:
        info = plant_info(engine)
        if info.module:
            require(info.module, info.extra)
    return tuple(engines)


def apply_train_engines(cfg: dict, engines: tuple[str, ...], hyperparams: dict | None) -> None:
    """Set a resolved config to train on ``engines`` (the module docstring): ``engines``, n_envs
    and the update-to-data ratio; an env kwarg ``plant`` beside them, or an n_envs that is not a
    multiple of their number, is a Cobot7ValueError."""
    k, base = len(engines), int(cfg.get("n_envs", 1))
    plant = (cfg.get("env_kwargs") or {}).get("plant")
    if plant is not None:
        raise Cobot7ValueError(
            f"--engines {' '.join(engines)}: the env kwarg plant={plant!r} would run every env on one engine; "
            "expected one of them (--engines sets each env's plant)"
        )
    if base % k and base != 1:
        raise Cobot7ValueError(
            f"--engines {' '.join(engines)}: n_envs = {base} is not a multiple of the {k} engines; "
            f"expected n_envs = {k}, {2 * k}, ... (or 1: one env per engine)"
        )
    n_envs = k if base == 1 else base
    cfg["engines"], cfg["n_envs"] = list(engines), n_envs
    steps = cfg.get("gradient_steps", 1)
    off_policy = cfg["algo"] != "ppo"
    if off_policy and "gradient_steps" not in (hyperparams or {}) and steps != -1:
        cfg["gradient_steps"] = int(steps) * n_envs // base


def shows_engines(engines, found: list[dict]) -> bool:
    """Whether the files name the engines: some engine evaluated on or trained on is not PyBullet."""
    return set(engines) | {train_engine(r) for r in found} != {DEFAULT_ENGINE}


def with_columns(columns: tuple, show: bool) -> tuple:
    """``columns`` with :data:`COLUMNS` after ``plant`` when ``show``."""
    if not show:
        return tuple(columns)
    at = columns.index("plant") + 1
    return tuple(columns[:at]) + COLUMNS + tuple(columns[at:])


def described(engines) -> dict:
    """``{"engines": {name: description}}`` for the JSON files, ``{}`` for None (today's files)."""
    return {} if engines is None else {"engines": {e: plant_info(e).description for e in engines}}


def note(engines) -> str:
    """The sentence of the tables' header naming the engines."""
    return (
        "Engines (evaluated on): "
        + "; ".join(f"{e} = {plant_info(e).description}" for e in engines)
        + "; 'trained on' is the engine of the run's training env. "
    )
