"""Hyperparameter files in the style of rl-zoo3 (``agents/configs/<algo>_<task>.yaml``).

Each file maps an env ID to its hyperparameters, like rl-zoo3's ``hyperparams/<algo>.yml``;
``<task>`` is ``reach`` (``cobot7/Reach-v0``) or ``track`` (the three Track IDs, sharing one entry
through a YAML anchor). Keys the algorithm's constructor does not take:

| key | meaning |
|---|---|
| ``n_timesteps`` | default training budget, env steps (``--steps`` overrides) |
| ``policy`` | SB3 policy name (``MlpPolicy``, ``MultiInputPolicy``) |
| ``n_envs`` | training envs (one process, ``DummyVecEnv``) |
| ``normalize`` | ``false``, ``true`` or VecNormalize kwargs (``{norm_obs: true, norm_reward: false}``) |
| ``env_kwargs`` | passed to ``gym.make`` (``control``, reward weights, plant, ``max_episode_steps``) |
| ``control_overrides`` | ``{mode: {...}}`` merged over the entry when ``control`` is that mode |
| ``checkpoint_freq`` | env steps between checkpoints (model, replay buffer, VecNormalize) |
| ``noise_type``, ``noise_std`` | TD3/SAC action noise: ``normal`` or ``ornstein-uhlenbeck`` |
| ``replay_buffer_class`` | ``HerReplayBuffer`` turns on HER (with ``replay_buffer_kwargs``) |

Schedules are written ``lin_<value>`` (linear decay to 0), as in rl-zoo3.
"""
from __future__ import annotations

import copy
from pathlib import Path

from . import ALGOS
from .runs import read_yaml

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
#: Keys of a config entry that are not algorithm constructor arguments.
META_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "control_overrides",
             "checkpoint_freq", "noise_type", "noise_std")
#: The plant of the mismatch experiments: an unknown 2 kg payload at the end effector and viscous
#: joint friction, neither known to the nominal-model controller (``--mismatch``, the benchmark).
MISMATCH = {"payload_mass": 2.0, "joint_friction": 1.0}
#: Keys train() adds to a resolved config (provenance), not constructor arguments either.
NON_ALGO_KEYS = ("algo", "env_id", "config_file", "seed", "mismatch", "command", "init_actor")


def task_name(env_id: str) -> str:
    """``reach`` or ``track``: the config file's task part for an env ID."""
    name = env_id.split("/")[-1].lower()
    if name.startswith("reach"):
        return "reach"
    if name.startswith("track"):
        return "track"
    raise ValueError(f"no config task for env {env_id!r}")


def config_path(algo: str, env_id: str) -> Path:
    return CONFIG_DIR / f"{algo}_{task_name(env_id)}.yaml"


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def resolve(algo: str, env_id: str, control: str | None = None, path: str | Path | None = None,
            hyperparams: dict | None = None, env_kwargs: dict | None = None) -> dict:
    """The config entry for ``env_id`` in ``path`` (default: ``configs/<algo>_<task>.yaml``), with
    the ``control`` mode's overrides merged and then ``env_kwargs`` and ``hyperparams`` over it."""
    if algo not in ALGOS + ("bc",):
        raise ValueError(f"algo must be one of {ALGOS + ('bc',)}, got {algo!r}")
    path = Path(path) if path else config_path(algo, env_id)
    table = read_yaml(path)
    entry = table.get(env_id, table.get("default"))
    if entry is None:
        raise KeyError(f"{path} has no entry for {env_id!r} (keys: {sorted(table)})")
    entry = copy.deepcopy(entry)
    overrides = entry.pop("control_overrides", {}) or {}
    entry.setdefault("env_kwargs", {})
    control = control or entry["env_kwargs"].get("control", "torque")
    entry = deep_merge(entry, overrides.get(control, {}))
    entry["env_kwargs"]["control"] = control
    entry["env_kwargs"].update(env_kwargs or {})
    entry = deep_merge(entry, hyperparams or {})
    entry.setdefault("policy", "MultiInputPolicy" if task_name(env_id) == "reach" else "MlpPolicy")
    entry.setdefault("n_envs", 1)
    entry.setdefault("normalize", False)
    entry.setdefault("checkpoint_freq", 10000)
    return {"algo": algo, "env_id": env_id, "config_file": str(path), **entry}


def parse_value(text: str):
    """A ``key=value`` command-line value: YAML (numbers, lists, dicts, booleans), else a string."""
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def parse_pairs(pairs: list[str] | None) -> dict:
    """``["a=1", "b.c=x"]`` -> ``{"a": 1, "b": {"c": "x"}}`` (dots make nested keys)."""
    out: dict = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise ValueError(f"expected key=value, got {pair!r}")
        key, value = pair.split("=", 1)
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = parse_value(value)
    return out


def linear_schedule(initial: float):
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def algo_kwargs(cfg: dict, env) -> dict:
    """The SB3 constructor arguments of a resolved config (schedules, noise, HER class resolved)."""
    import numpy as np

    kwargs = {k: copy.deepcopy(v) for k, v in cfg.items()
              if k not in META_KEYS + NON_ALGO_KEYS}
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = linear_schedule(float(kwargs[key][4:]))
    if kwargs.get("replay_buffer_class") == "HerReplayBuffer":
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
    elif kwargs.get("replay_buffer_class"):
        raise ValueError(f"unknown replay_buffer_class {kwargs['replay_buffer_class']!r}")
    # a null value (``--hyperparams policy_kwargs.features_extractor_class=null``) restores SB3's default
    policy_kwargs = {k: v for k, v in (kwargs.get("policy_kwargs") or {}).items() if v is not None}
    if isinstance(policy_kwargs.get("activation_fn"), str):
        import torch.nn as nn

        policy_kwargs["activation_fn"] = getattr(nn, policy_kwargs["activation_fn"])
    if isinstance(policy_kwargs.get("features_extractor_class"), str):
        from . import extractors

        name = policy_kwargs["features_extractor_class"]
        if not hasattr(extractors, name):
            raise ValueError(f"unknown features_extractor_class {name!r} (agents.extractors has "
                             "GoalErrorExtractor)")
        policy_kwargs["features_extractor_class"] = getattr(extractors, name)
    kwargs.pop("policy_kwargs", None)
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if cfg.get("noise_type"):
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        n = env.action_space.shape[0]
        std = float(cfg.get("noise_std", 0.1)) * np.ones(n)
        cls = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}[cfg["noise_type"]]
        kwargs["action_noise"] = cls(mean=np.zeros(n), sigma=std)
    return kwargs
