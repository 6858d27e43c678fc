"""The env wrapper a config may name: rl-zoo3's ``env_wrapper`` key, with its meaning and spelling.

sb3-contrib's CrossQ concatenates the observation and next-observation tensors in its update, so it
takes no Dict observation (no ``MultiInputPolicy``, no HER): its Reach recipe trains on
``gymnasium.wrappers.FlattenObservation`` of the goal Dict. That is the one wrapper a config may
name (any other is refused, naming this one): a run's model then acts on the flattened observation,
and everything that runs a saved model (``cobot7 bench``, a sweep's evaluations, datasets, the ONNX
check) hands it the env's observation flattened as the wrapper does (:func:`adapt`,
``gymnasium.spaces.flatten``), so the env it is scored on is the unwrapped one every other agent
and the expert see.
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


#: The extractors that take the goal Dict itself (cobot7_agents.extractors).
DICT_EXTRACTORS = ("GoalErrorExtractor", "PixelGoalExtractor")


def check_observation(cfg: dict) -> None:
    """A resolved config's ``env_wrapper``, and its policy and features extractor on the
    observation they will get: SB3 and the extractors refuse a misfit only when the model is built,
    after the run directory is made, and :class:`~cobot7_agents.extractors.FlatGoalErrorExtractor`
    cannot tell a flattened goal Dict from any other vector."""
    wrapper = check_env_wrapper(cfg.get("env_wrapper"))
    extractor = (cfg.get("policy_kwargs") or {}).get("features_extractor_class")
    extractor = getattr(extractor, "__name__", extractor)  # a name, or a class (resolved)
    if wrapper is not None:
        why = None
        if cfg.get("replay_buffer_class") == "HerReplayBuffer":
            why = "HER (replay_buffer_class HerReplayBuffer) relabels the goal Dict, which the wrapper flattens"
        elif cfg.get("policy") == "MultiInputPolicy":
            why = "the observation is one vector; expected policy MlpPolicy, got MultiInputPolicy"
        elif extractor in DICT_EXTRACTORS:
            why = f"features_extractor_class {extractor} takes the goal Dict, which the wrapper flattens"
        if why is not None:
            raise Cobot7ValueError(f"env_wrapper {wrapper}: {why}")
    flat = extractor == "FlatGoalErrorExtractor"
    if not flat and (cfg.get("policy") != "MlpPolicy" or wrapper is not None):
        return
    import gymnasium as gym

    from .envids import env_traits

    space = env_traits(cfg["env_id"], cfg.get("env_kwargs", {}))[0]
    if wrapper is None and cfg.get("policy") == "MlpPolicy" and isinstance(space, gym.spaces.Dict):
        hint = (
            f"; CrossQ takes no Dict observation: expected env_wrapper {FLATTEN} (its Reach recipe's)"
            if cfg.get("algo") == "crossq"
            else "; expected policy MultiInputPolicy"
        )
        raise Cobot7ValueError(
            f"policy MlpPolicy: {cfg['env_id']}'s observation is a Dict ({', '.join(space.spaces)}), "
            f"which MlpPolicy cannot take{hint}"
        )
    if flat and wrapper is None:
        raise Cobot7ValueError(
            f"features_extractor_class FlatGoalErrorExtractor: it reads the goal Dict flattened; expected "
            f"env_wrapper {FLATTEN}, got none"
        )
    if flat:
        _check_flat_goal(cfg, space)


def _check_flat_goal(cfg: dict, space) -> None:
    """FlatGoalErrorExtractor's reading of the flat vector (achieved_goal, desired_goal first, each
    ``goal_size`` long) true of the env's observation, which gymnasium flattens in its key order."""
    import gymnasium as gym

    keys = list(space.spaces) if isinstance(space, gym.spaces.Dict) else []
    goal_size = ((cfg.get("policy_kwargs") or {}).get("features_extractor_kwargs") or {}).get("goal_size", 3)
    if keys[:2] != ["achieved_goal", "desired_goal"]:
        raise Cobot7ValueError(
            f"features_extractor_class FlatGoalErrorExtractor: expected a goal Dict whose flat vector starts "
            f"with achieved_goal, desired_goal; {cfg['env_id']}'s observation is {space}"
        )
    sizes = [int(space.spaces[k].shape[0]) for k in keys[:2]]
    if sizes != [goal_size, goal_size]:
        raise Cobot7ValueError(
            f"features_extractor_kwargs.goal_size: expected {sizes[0]} (the size of {cfg['env_id']}'s "
            f"achieved_goal and desired_goal: {sizes}), got {goal_size!r}"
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
