"""Sim-to-sim in ``cobot7 bench --engines``: every policy evaluated on each physics engine.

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
    """The engine a run was trained on (its config's ``env_kwargs.plant``); ``-`` for the expert."""
    if run is None:
        return NOT_TRAINED
    return str((run["cfg"].get("env_kwargs") or {}).get("plant", DEFAULT_ENGINE))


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
