"""Loading what a run saved: the one place the agents call SB3's ``load``.

Models saved before the agents were installed as ``cobot7_agents`` pickle their features extractor
as ``agents.extractors.GoalErrorExtractor`` (in ``policy_kwargs``). :func:`legacy_module_names`
makes that name resolve to :mod:`cobot7_agents.extractors` for the duration of a load, and only
where no other ``agents`` package is importable; :func:`load_model` loads inside it, so such files
keep loading everywhere the agents load a model (``cobot7 bench``, ``--init-actor``, ``--resume``,
:func:`cobot7_agents.imitation.load_policy`).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["load_model", "load_vecnormalize", "legacy_module_names", "check_model_zip"]

#: Module names older model files pickle -> the modules they are now.
LEGACY_MODULES = {"agents": "cobot7_agents", "agents.extractors": "cobot7_agents.extractors"}
#: ``custom_objects`` for a model loaded to act, not to train: a one-transition replay buffer of
#: SB3's default class (HER's would need the env), whatever the model trained with.
INFERENCE_OBJECTS: dict[str, Any] = {"replay_buffer_class": None, "replay_buffer_kwargs": {}, "buffer_size": 1}


def _foreign_agents_importable() -> bool:
    """True if an ``agents`` package other than this folder can be imported (it then keeps its name)."""
    try:
        spec = importlib.util.find_spec("agents")
    except (ImportError, ValueError):
        return False
    if spec is None or spec.origin is None:
        return spec is not None
    ours = Path(importlib.import_module("cobot7_agents").__file__).resolve().parent  # type: ignore[arg-type]  # a regular package: __file__ is set
    return Path(spec.origin).resolve().parent != ours


@contextlib.contextmanager
def legacy_module_names() -> Iterator[None]:
    """Bind the :data:`LEGACY_MODULES` names in ``sys.modules`` while the block runs, then unbind.

    A name already imported is left alone, and ``agents`` itself is bound only when no other
    ``agents`` package is importable (the submodule is still bound: a model file that names
    ``agents.extractors`` was saved by this project).
    """
    bound = []
    foreign = _foreign_agents_importable()
    for old, new in LEGACY_MODULES.items():
        if old in sys.modules or (old == "agents" and foreign):
            continue
        sys.modules[old] = importlib.import_module(new)
        bound.append(old)
    try:
        yield
    finally:
        for old in bound:
            if sys.modules.get(old) is sys.modules.get(LEGACY_MODULES[old]):
                del sys.modules[old]


def load_model(path: str | Path, algo, *, inference: bool = False, **kwargs):
    """``<SB3 class of algo>.load(path, **kwargs)`` with the legacy names resolvable; ``algo`` is a
    name of :func:`cobot7_agents.config.algo_class` or an SB3 class.

    ``inference=True`` loads without the training replay buffer (:data:`INFERENCE_OBJECTS`), for
    a model that only acts or lends its weights. ``device`` defaults to the CPU.
    """
    from .config import algo_class

    kwargs.setdefault("device", "cpu")
    if inference:
        kwargs["custom_objects"] = {**INFERENCE_OBJECTS, **(kwargs.get("custom_objects") or {})}
    with legacy_module_names():
        cls: Any = algo if isinstance(algo, type) else algo_class(algo)  # an SB3 algorithm class
        return cls.load(str(path), **kwargs)


def load_vecnormalize(path: str | Path, venv, training: bool = False):
    """SB3's ``VecNormalize.load`` of ``path`` around ``venv`` (a VecEnv, or one gym env, which is
    wrapped in a DummyVecEnv), with ``training`` set (False: the statistics stay frozen)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

    if not isinstance(venv, VecEnv):
        env = venv
        venv = DummyVecEnv([lambda: env])
    with legacy_module_names():
        vecnorm = VecNormalize.load(str(path), venv)
    vecnorm.training = training
    return vecnorm


#: The members of SB3's model.zip that loading a model reads first (``data``: JSON of its
#: constructor arguments; ``policy.pth``: the network's weights).
MODEL_MEMBERS = ("data", "policy.pth")


def check_model_zip(arg: str, path: str | Path) -> Path:
    """``path`` if it reads as an SB3 model.zip (a zip whose members pass their CRC check, with
    :data:`MODEL_MEMBERS` and JSON ``data``); else a Cobot7ValueError naming ``arg``, the file and
    what is wrong (truncated, garbled, another zip), before any work starts."""
    import json
    import zipfile
    import zlib

    from cobot7_env.errors import Cobot7ValueError

    try:
        with zipfile.ZipFile(path) as zf:
            missing = [m for m in MODEL_MEMBERS if m not in zf.namelist()]
            bad = None if missing else zf.testzip()
            if not missing and bad is None:
                json.loads(zf.read("data"))
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError) as exc:
        raise Cobot7ValueError(
            f"{arg} {path}: not a readable model.zip ({type(exc).__name__}: {' '.join(str(exc).split())})"
        ) from None
    if missing or bad is not None:
        what = f"no {', '.join(missing)} in it" if missing else f"member {bad} fails its CRC check"
        raise Cobot7ValueError(f"{arg} {path}: not a model.zip of stable-baselines3 ({what})")
    return Path(path)
