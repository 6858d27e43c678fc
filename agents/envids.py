"""Which envs the agents train: a cobot7 env ID (a shipped one, or any registered ID of a
:class:`~cobot7_env.envs.core.Cobot7Env` subclass, ``module:ID`` importing its module first), its
env kwargs, and what the agents read of the env instead of its name: the observation space (the
default policy) and whether its task has a success test (``is_success`` in the monitor files)."""

from __future__ import annotations

import inspect

from cobot7_env.errors import Cobot7ValueError


def check_env(env_id: str) -> str:
    """``env_id`` if it names a cobot7 env: a shipped ID, or any registered ID whose entry point is
    a :class:`~cobot7_env.envs.core.Cobot7Env` subclass (``module:ID`` imports ``module`` first,
    as ``gym.make`` does, e.g. a module registering a new task's ID); else a Cobot7ValueError."""
    from cobot7_env.envs import ENV_IDS

    if env_id not in ENV_IDS:  # the shipped IDs are Cobot7Envs; any other is looked up
        env_class(env_id)
    return env_id


def env_class(env_id: str) -> type:
    """The Cobot7Env subclass ``env_id`` is registered to (a Cobot7ValueError for any other ID)."""
    import importlib

    import gymnasium as gym

    from cobot7_env.envs import ENV_IDS
    from cobot7_env.envs.core import Cobot7Env

    expected = (
        f"--env: expected a cobot7 env ID ({', '.join(ENV_IDS)}, or another registered ID of a "
        f"Cobot7Env subclass; module:ID imports module first), got {env_id!r}"
    )
    if not isinstance(env_id, str):
        raise Cobot7ValueError(expected)
    module, _, name = env_id.rpartition(":")
    if module:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise Cobot7ValueError(f"{expected}: cannot import {module!r} ({exc})") from None
    if name not in gym.registry:
        raise Cobot7ValueError(expected)
    entry = gym.spec(name).entry_point
    if isinstance(entry, str):
        path, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(path), attr)
    if not (isinstance(entry, type) and issubclass(entry, Cobot7Env)):
        raise Cobot7ValueError(f"{expected}: its entry point {entry!r} is not a Cobot7Env subclass")
    return entry


#: ``gym.make`` keywords an ``env_kwargs`` entry may hold besides the env's own.
MAKE_KWARGS = ("max_episode_steps", "disable_env_checker")


def check_env_kwargs(env_id: str, env_kwargs: dict) -> None:
    """Every key of ``env_kwargs`` a parameter of ``env_id``'s class (or of ``gym.make``)."""
    params = inspect.signature(env_class(env_id)).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    bad = sorted(set(env_kwargs) - set(params) - set(MAKE_KWARGS))
    if bad:
        raise Cobot7ValueError(
            f"{', '.join(map(repr, bad))}: not an env kwarg of {env_id} (config, --env-kwargs); "
            f"expected one of {', '.join(list(params) + list(MAKE_KWARGS))}"
        )


def env_traits(env_id: str, env_kwargs: dict) -> tuple[object, bool]:
    """(observation space, whether its task has a success test) of ``env_id`` made with
    ``env_kwargs`` (made, read and closed; it never resets, so no engine starts)."""
    import gymnasium as gym

    env = gym.make(env_id, **env_kwargs)
    try:
        return env.observation_space, has_success(env)
    finally:
        env.close()


def has_success(env) -> bool:
    """Whether the task of a cobot7 env (wrapped or not) has a success test (``info["is_success"]``)."""
    from cobot7_env.envs.core import Cobot7Env

    unwrapped = env.unwrapped
    if not isinstance(unwrapped, Cobot7Env):
        raise Cobot7ValueError(f"--env: expected a cobot7 env, got a {type(unwrapped).__name__}")
    return unwrapped.task.has_success


def default_policy(observation_space) -> str:
    """SB3's policy for an observation space: ``MultiInputPolicy`` for a Dict (a goal-conditioned
    task's), ``MlpPolicy`` for a Box."""
    import gymnasium as gym

    return "MultiInputPolicy" if isinstance(observation_space, gym.spaces.Dict) else "MlpPolicy"
