"""The env wrapper a config may name: rl-zoo3's ``env_wrapper`` key, with its meaning and spelling.

sb3-contrib's CrossQ concatenates the observation and next-observation tensors in its update, so it
takes no Dict observation (no ``MultiInputPolicy``, no HER): its Reach recipe trains on
``gymnasium.wrappers.FlattenObservation`` of the goal Dict. That is the one wrapper a config may
name (any other is refused, naming this one): a run's model then acts on the flattened observation,
and everything that runs a saved model (``cobot7 bench``, a sweep's evaluations, datasets, the ONNX
check) flattens the env's observation the same way (:func:`adapt`), so the env it is scored on is
the unwrapped one every other agent and the expert see.
"""

from __future__ import annotations

from collections.abc import Callable

from cobot7_env.errors import Cobot7ValueError

FLATTEN = "gymnasium.wrappers.FlattenObservation"
#: The wrappers a config's ``env_wrapper`` may name.
WRAPPERS = (FLATTEN,)


def check_env_wrapper(value) -> str | None:
    """``value`` (a config's ``env_wrapper``) if it names one of :data:`WRAPPERS`, None if unset."""
    if value is None or value in WRAPPERS:
        return value
    raise Cobot7ValueError(
        f"env_wrapper: expected {' or '.join(WRAPPERS)} (the wrapper cobot7 can apply and undo when "
        f"a saved model is scored) or none, got {value!r}"
    )


def check_observation(cfg: dict) -> None:
    """A resolved config's ``env_wrapper``, and its ``MlpPolicy`` on an observation it can take:
    SB3 refuses a Dict observation only when the model is built, after the run directory is made."""
    wrapper = check_env_wrapper(cfg.get("env_wrapper"))
    if wrapper is not None:
        if cfg.get("replay_buffer_class") == "HerReplayBuffer":
            raise Cobot7ValueError(
                f"env_wrapper {wrapper}: HER (replay_buffer_class HerReplayBuffer) relabels the goal Dict, "
                "which the wrapper flattens; expected one or the other"
            )
        if cfg.get("policy") == "MultiInputPolicy":
            raise Cobot7ValueError(
                f"env_wrapper {wrapper}: the observation is one vector; expected policy MlpPolicy, got MultiInputPolicy"
            )
        return
    if cfg.get("policy") != "MlpPolicy":
        return
    import gymnasium as gym

    from .envids import env_traits

    space = env_traits(cfg["env_id"], cfg.get("env_kwargs", {}))[0]
    if isinstance(space, gym.spaces.Dict):
        hint = (
            f"; CrossQ takes no Dict observation: expected env_wrapper {FLATTEN} (its Reach recipe's)"
            if cfg.get("algo") == "crossq"
            else "; expected policy MultiInputPolicy"
        )
        raise Cobot7ValueError(
            f"policy MlpPolicy: {cfg['env_id']}'s observation is a Dict ({', '.join(space.spaces)}), "
            f"which MlpPolicy cannot take{hint}"
        )


def wrap(env, wrapper: str | None):
    """``env`` inside the config's ``env_wrapper`` (``env`` itself for none)."""
    if check_env_wrapper(wrapper) is None:
        return env
    import gymnasium as gym

    return gym.wrappers.FlattenObservation(env)


def observation_fn(wrapper: str | None, space) -> Callable | None:
    """What turns an observation of an env with ``space`` into the one a model trained inside
    ``wrapper`` takes (None: the same observation). Takes one observation, not a batch."""
    if check_env_wrapper(wrapper) is None:
        return None
    import gymnasium as gym

    return lambda obs: gym.spaces.flatten(space, obs)


def adapt(predict: Callable, wrapper: str | None, space) -> Callable:
    """``predict(obs)`` of a model trained inside ``wrapper``, called with the observations of an
    unwrapped env with observation space ``space``."""
    fn = observation_fn(wrapper, space)
    if fn is None:
        return predict

    def adapted(obs):
        return predict(fn(obs))

    adapted.model = getattr(predict, "model", None)  # type: ignore[attr-defined]  # load_agent's contract
    return adapted
