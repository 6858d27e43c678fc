"""Hyperparameter files in the style of rl-zoo3 (``agents/configs/<algo>_<task>.yaml``).

Each file maps an env ID to its hyperparameters, like rl-zoo3's ``hyperparams/<algo>.yml``;
``<task>`` is ``reach`` (``cobot7/Reach-v0``) or ``track`` (the three Track IDs, sharing one entry
through a YAML anchor), and an ID's file is the one with an entry for it (:func:`config_path`). An
ID none has (a new task's, registered by its module: ``--env module:ID``) trains with the generic
default: SB3's own hyperparameters, ``MlpPolicy`` (``MultiInputPolicy`` for a Dict observation
space), one env, no VecNormalize, ``is_success`` logged where its task has a success test, and no
``n_timesteps`` (pass ``--steps``). Keys the algorithm's constructor does not take:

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
| ``env_wrapper`` | ``gymnasium.wrappers.FlattenObservation`` (rl-zoo3's key; :mod:`~cobot7_agents.wrappers`) |

Every other key is a constructor argument of the algorithm (``policy_kwargs`` of its policy), and
:func:`algo_kwargs` rejects one that is not, naming it, before anything is built. Schedules are
written ``lin_<value>`` (linear decay to 0), as in rl-zoo3.

rl-zoo3 cannot read these files as they are (``checkpoint_freq`` and ``control_overrides`` are the
project's, and it needs ``policy_kwargs`` as a Python expression naming the extractor's class):
:func:`zoo_entry` turns an entry into the zoo's format and :func:`write_zoo_files` writes
``agents/zoo/<algo>_<task>.yml`` for :data:`ZOO_RECIPES` (``python -m cobot7_agents.config`` does it;
a test checks that the shipped files equal what it writes). The files here are the source.
"""

from __future__ import annotations

import copy
import inspect
from pathlib import Path

from cobot7_env.errors import Cobot7ValueError, require_one_of
from cobot7_env.errors import require as require_module

from . import ALGOS, bounds
from .envids import check_env, check_env_kwargs, default_policy, env_traits
from .runs import missing_path, read_yaml, write_text
from .wrappers import check_observation

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
#: rl-zoo3's own hyperparameter files (``-conf``), written from ``CONFIG_DIR`` by :func:`write_zoo_files`.
ZOO_DIR = Path(__file__).resolve().parent / "zoo"
#: The (algo, env ID) entries shipped in ``ZOO_DIR``.
ZOO_RECIPES = (("sac", "cobot7/Reach-v0"), ("td3", "cobot7/Reach-v0"))
#: Keys of a config entry that are not constructor arguments but that rl-zoo3 reads too, with the
#: same meaning (its ``ExperimentManager`` consumes them before building the model).
ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "noise_type", "noise_std", "env_wrapper")
#: The project's own keys: neither SB3 nor rl-zoo3 takes them (the zoo checkpoints with ``--save-freq``);
#: :func:`zoo_entry` leaves them out.
PROJECT_KEYS = ("control_overrides", "checkpoint_freq")
#: Keys of a config entry that are not algorithm constructor arguments.
META_KEYS = ZOO_KEYS + PROJECT_KEYS
#: The plant of the mismatch experiments: an unknown 2 kg payload at the end effector and viscous
#: joint friction, neither known to the nominal-model controller (``--mismatch``, the benchmark).
MISMATCH = {"payload_mass": 2.0, "joint_friction": 1.0}
#: ``--randomize`` (a grid's ``randomize: true``): the physics the policy cannot observe, drawn anew
#: at every reset (the env's ``randomize``, uniform in each range; issue 25). The ranges hold both
#: plants the benchmark scores on, the nominal one and :data:`MISMATCH`: a payload up to 3 kg,
#: viscous friction up to 1.5 N m s/rad per joint, motor-torque noise up to 1 % of tau_max, a torque
#: delay of 0 to 2 physics ticks (a motor driver's), and a hard joint-speed limit of 1.5 to 3 rad/s
#: per joint (a cobot's, the PyBullet clamp's kind of bound). With ``--mismatch`` the ranges replace
#: the fixed payload and friction.
RANDOMIZE = {
    "payload_mass": (0.0, 3.0),
    "joint_friction": (0.0, 1.5),
    "torque_noise_std": (0.0, 0.01),
    "torque_delay_ticks": (0, 2),
    "joint_speed_limit": (1.5, 3.0),
}
#: Keys train() adds to a resolved config (provenance), not constructor arguments either.
NON_ALGO_KEYS = (
    "algo", "env_id", "config_file", "seed", "mismatch", "command", "init_actor", "engines", "randomize",
    "vec", "vec_threads",
)  # fmt: skip
#: Every algorithm name a config or a run directory may carry (a ``bc`` run saves a SAC model).
CONFIG_ALGOS = ALGOS + ("bc",)
#: The algorithms of sb3-contrib, by their class names there.
CONTRIB_CLASSES = {"tqc": "TQC", "crossq": "CrossQ"}
#: The action noises of ``noise_type``.
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def check_algo(algo: str, allowed: tuple = CONFIG_ALGOS) -> str:
    return require_one_of("--algo", algo, allowed, joined=True)


def algo_class(algo: str):
    """The stable-baselines3 (sb3-contrib for TQC, CrossQ) class of ``algo`` (``bc`` runs are SAC models)."""
    import stable_baselines3 as sb3

    check_algo(algo)
    if algo in CONTRIB_CLASSES:
        return getattr(require_module("sb3_contrib", "rl"), CONTRIB_CLASSES[algo])
    return {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO, "bc": sb3.SAC}[algo]


def config_path(algo: str, env_id: str) -> Path | None:
    """The shipped config file with an entry for ``env_id`` (``configs/<algo>_<task>.yaml``), or
    None: that ID trains with the generic default of :func:`resolve`."""
    name = env_id.rpartition(":")[2]
    return next((p for p in sorted(CONFIG_DIR.glob(f"{check_algo(algo)}_*.yaml")) if name in _read_table(p)), None)


def deep_merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in (over or {}).items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def resolve(
    algo: str,
    env_id: str,
    control: str | None = None,
    path: str | Path | None = None,
    hyperparams: dict | None = None,
    env_kwargs: dict | None = None,
) -> dict:
    """The config entry for ``env_id`` in ``path`` (default: ``configs/<algo>_<task>.yaml``), with
    the ``control`` mode's overrides merged and then ``env_kwargs`` and ``hyperparams`` over it."""
    check_algo(algo)
    check_env(env_id)
    if path is not None and not Path(path).is_file():
        raise missing_path("--config", path, "no such config file (a YAML of env ID -> hyperparameters)")
    path = Path(path) if path else config_path(algo, env_id)
    if path is None:  # an env no shipped file knows: the generic default (SB3's own hyperparameters)
        entry: dict = {}
    else:
        table = _read_table(path)
        found = table.get(env_id.rpartition(":")[2], table.get("default"))
        if not isinstance(found, dict):
            raise Cobot7ValueError(
                f"--config {path}: expected an entry for {env_id!r} (or 'default'), found entries {sorted(table)}"
            )
        entry = copy.deepcopy(found)
    overrides = entry.pop("control_overrides", {}) or {}
    entry.setdefault("env_kwargs", {})
    control = control or entry["env_kwargs"].get("control", "torque")
    entry = deep_merge(entry, overrides.get(control, {}))
    entry["env_kwargs"]["control"] = control
    entry["env_kwargs"].update(env_kwargs or {})
    check_env_kwargs(env_id, entry["env_kwargs"])
    entry = deep_merge(entry, hyperparams or {})
    if "policy" not in entry:
        entry["policy"] = default_policy(env_traits(env_id, entry["env_kwargs"])[0])
    entry.setdefault("n_envs", 1)
    entry.setdefault("normalize", False)
    entry.setdefault("checkpoint_freq", 10000)
    return {"algo": algo, "env_id": env_id, "config_file": None if path is None else str(path), **entry}


def _read_table(path: Path) -> dict:
    import yaml

    try:
        table = read_yaml(path)
    except yaml.YAMLError as exc:
        raise Cobot7ValueError(
            f"--config {path}: expected YAML, got a syntax error ({exc})".replace("\n", " ")
        ) from None
    if not isinstance(table, dict):
        raise Cobot7ValueError(
            f"--config {path}: expected a mapping of env ID -> hyperparameters, got a {type(table).__name__}"
        )
    return table


def require(cfg: dict, keys: tuple, hint: str = "") -> None:
    """Every key of ``keys`` in ``cfg``, else a Cobot7ValueError naming the config file."""
    missing = [k for k in keys if cfg.get(k) is None]
    if missing:
        raise Cobot7ValueError(
            f"{cfg.get('config_file', 'the config')}: entry for {cfg.get('env_id')!r} has no {', '.join(missing)}{hint}"
        )


def parse_value(text: str):
    """A ``key=value`` command-line value: YAML (numbers, lists, dicts, booleans), else a string."""
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def parse_pairs(pairs: list[str] | None, arg: str = "key=value") -> dict:
    """``["a=1", "b.c=x"]`` -> ``{"a": 1, "b": {"c": "x"}}`` (dots make nested keys); ``arg``
    names the option in the error of a malformed pair."""
    out: dict = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        parts = key.split(".")
        if not sep or not all(parts):
            raise Cobot7ValueError(f"{arg}: expected key=value, got {pair!r}")
        node = out
        for depth, p in enumerate(parts[:-1]):
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise Cobot7ValueError(
                    f"{arg}: {pair!r} sets a key inside {'.'.join(parts[: depth + 1])!r}, "
                    "which an earlier pair set to a value"
                )
        node[parts[-1]] = parse_value(value)
    return out


def linear_schedule(initial: float):
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def algo_kwargs(cfg: dict, env) -> dict:
    """The SB3 constructor arguments of a resolved config (schedules, noise, HER, activation and
    features extractor resolved), after checking every key against the algorithm and its policy.
    With ``env`` None it only checks (no action noise is built)."""
    bounds.check_config(cfg)
    check_observation(cfg)
    kwargs = {k: copy.deepcopy(v) for k, v in cfg.items() if k not in META_KEYS + NON_ALGO_KEYS}
    cls = algo_class(cfg["algo"])
    _check_params(kwargs, cls, f"a {cfg['algo']} hyperparameter", cfg)
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str) and kwargs[key].startswith("lin_"):
            kwargs[key] = linear_schedule(_lin_value(key, kwargs[key]))
    if kwargs.get("replay_buffer_class") == "HerReplayBuffer":
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
    elif kwargs.get("replay_buffer_class"):
        raise Cobot7ValueError(
            f"replay_buffer_class: expected HerReplayBuffer (or none), got {kwargs['replay_buffer_class']!r}"
        )
    kwargs.pop("policy_kwargs", None)
    policy_kwargs = resolve_policy_kwargs(cfg)
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    if cfg.get("noise_type"):
        _check_noise_type(cfg)
        if env is not None:
            kwargs["action_noise"] = action_noise(cfg, env.action_space.shape[0])
    return kwargs


def resolve_policy_kwargs(cfg: dict) -> dict:
    """``cfg["policy_kwargs"]`` with names resolved (``activation_fn``, ``features_extractor_class``);
    a null value (``--hyperparams policy_kwargs.features_extractor_class=null``) restores SB3's default."""
    policy_kwargs = {k: v for k, v in (cfg.get("policy_kwargs") or {}).items() if v is not None}
    cls = algo_class(cfg["algo"])
    policy = cfg.get("policy")
    if isinstance(policy, str):
        if policy not in cls.policy_aliases:
            raise Cobot7ValueError(
                f"policy: expected one of {', '.join(cls.policy_aliases)} for {cfg['algo']}, got {policy!r}"
            )
        _check_params(policy_kwargs, cls.policy_aliases[policy], f"a {policy} policy_kwargs entry", cfg)
    if isinstance(policy_kwargs.get("activation_fn"), str):
        import torch.nn as nn

        name = policy_kwargs["activation_fn"]
        if not isinstance(getattr(nn, name, None), type):
            raise Cobot7ValueError(
                f"policy_kwargs.activation_fn: expected a torch.nn class name (ReLU, Tanh, ...), got {name!r}"
            )
        policy_kwargs["activation_fn"] = getattr(nn, name)
    if isinstance(policy_kwargs.get("features_extractor_class"), str):
        from . import extractors

        name = policy_kwargs["features_extractor_class"]
        if name not in extractors.__all__:
            raise Cobot7ValueError(
                f"unknown features_extractor_class {name!r} (expected one of "
                f"cobot7_agents.extractors: {', '.join(extractors.__all__)})"
            )
        policy_kwargs["features_extractor_class"] = getattr(extractors, name)
    if isinstance(policy_kwargs.get("features_extractor_class"), type):
        _check_params(
            policy_kwargs.get("features_extractor_kwargs") or {},
            policy_kwargs["features_extractor_class"],
            "a features_extractor_kwargs entry",
            cfg,
        )
    return policy_kwargs


def action_noise(cfg: dict, n: int):
    """The ``noise_type`` action noise of std ``noise_std`` (default 0.1) on ``n`` action dims."""
    import numpy as np
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    std = float(cfg.get("noise_std", 0.1)) * np.ones(n)
    cls = {"normal": NormalActionNoise, "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}[_check_noise_type(cfg)]
    return cls(mean=np.zeros(n), sigma=std)


def _check_noise_type(cfg: dict) -> str:
    return require_one_of("noise_type", cfg["noise_type"], NOISE_TYPES, joined=True)


def _lin_value(key: str, text: str) -> float:
    try:
        return float(text[4:])
    except ValueError:
        raise Cobot7ValueError(f"{key}: expected a number or lin_<number>, got {text!r}") from None


#: Constructor parameters that train() or SB3 set, never a config entry.
_SET_BY_CODE = (
    "self",
    "policy",
    "env",
    "verbose",
    "seed",
    "device",
    "tensorboard_log",
    "observation_space",
    "action_space",
    "lr_schedule",
)


def _check_params(kwargs: dict, fn, what: str, cfg: dict) -> None:
    """Every key of ``kwargs`` a parameter of ``fn`` (a class: its ``__init__``), unless it takes ``**kwargs``."""
    params = inspect.signature(fn).parameters
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    names = [
        n
        for n, p in params.items()
        if not n.startswith("_") and n not in _SET_BY_CODE and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]
    bad = sorted(set(kwargs) - set(names))
    if bad:
        raise Cobot7ValueError(
            f"{', '.join(map(repr, bad))}: not {what} (config {cfg.get('config_file')}, "
            f"--hyperparams); expected one of {', '.join(names)}"
        )


#: A header for the generated zoo files (``{source}``: the project config it came from).
ZOO_HEADER = """\
# GENERATED from agents/{source} by cobot7_agents.config.write_zoo_files
# (python -m cobot7_agents.config): edit that file and regenerate; do not edit this one.
# rl-zoo3's own format (-conf), e.g.
#   python -m rl_zoo3.train --algo {algo} --env {env_id} --gym-packages cobot7_env -conf agents/zoo/{name}
#   python -m rl_zoo3.enjoy --algo {algo} --env {env_id} --gym-packages cobot7_env -f logs --no-render
# Checkpoints: the zoo's --save-freq (the project's checkpoint_freq is not a zoo key).
"""


def zoo_entry(algo: str, env_id: str, control: str | None = None, path: str | Path | None = None) -> dict:
    """The rl-zoo3 hyperparameters (one entry of a ``-conf`` YAML) of a config entry, checked first
    by :func:`algo_kwargs`: the ``control`` mode's overrides merged, the project's keys
    (:data:`PROJECT_KEYS`) left out, ``policy_kwargs`` written as the Python expression the zoo
    evaluates (classes by import path), and, where the task has a success test (Reach's), the
    Monitor logging ``is_success`` as the zoo does for its own robotics envs."""
    cfg = resolve(check_algo(algo, ALGOS), env_id, control, path)
    algo_kwargs(cfg, None)
    entry = {k: copy.deepcopy(v) for k, v in cfg.items() if k not in PROJECT_KEYS + NON_ALGO_KEYS}
    if entry.get("noise_type"):
        entry["noise_std"] = entry.get("noise_std", 0.1)  # the zoo needs it with noise_type
    policy_kwargs = resolve_policy_kwargs(cfg)
    entry.pop("policy_kwargs", None)
    if policy_kwargs:
        entry["policy_kwargs"] = zoo_expression(policy_kwargs)
    if env_traits(env_id, cfg["env_kwargs"])[1]:
        entry["monitor_kwargs"] = "dict(info_keywords=('is_success',))"
    return entry


def zoo_expression(value) -> str:
    """``value`` as a Python expression rl-zoo3's ``eval`` rebuilds: dicts as ``dict(...)``, torch.nn
    classes as ``nn.<Name>`` (the zoo's own spelling), any other class by its import path through
    the builtin ``__import__`` (so it imports whatever the zoo's module namespace holds)."""
    import torch.nn as nn

    if isinstance(value, dict):
        if all(isinstance(k, str) and k.isidentifier() for k in value):
            return "dict(" + ", ".join(f"{k}={zoo_expression(v)}" for k, v in value.items()) + ")"
        return "{" + ", ".join(f"{k!r}: {zoo_expression(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        items = ", ".join(map(zoo_expression, value))
        return f"[{items}]" if isinstance(value, list) else f"({items}{',' if len(value) == 1 else ''})"
    if isinstance(value, type):
        name = value.__qualname__
        if getattr(nn, name, None) is value:
            return f"nn.{name}"
        return f"__import__({value.__module__!r}, fromlist=[{name!r}]).{name}"
    return repr(value)


def _shipped_config(algo: str, env_id: str) -> Path:
    source = config_path(algo, env_id)
    if source is None:
        raise Cobot7ValueError(f"--env: no shipped config for {algo} on {env_id!r} to write a zoo file from")
    return source


def zoo_path(algo: str, env_id: str) -> Path:
    """``zoo/<algo>_<task>.yml``: named as the config file it is written from."""
    return ZOO_DIR / f"{_shipped_config(algo, env_id).stem}.yml"


def zoo_yaml(algo: str, env_id: str) -> str:
    """The text of ``zoo_path(algo, env_id)``: :func:`zoo_entry` under its env ID, with a header."""
    import yaml

    header = ZOO_HEADER.format(
        source=_shipped_config(algo, env_id).relative_to(CONFIG_DIR.parent).as_posix(),
        algo=algo,
        env_id=env_id,
        name=zoo_path(algo, env_id).name,
    )
    body = yaml.safe_dump({env_id: zoo_entry(algo, env_id)}, sort_keys=False, default_flow_style=None, width=4096)
    return header + body


def write_zoo_files(recipes: tuple = ZOO_RECIPES) -> list[Path]:
    """Write the zoo file of every (algo, env ID) in ``recipes``; returns their paths."""
    out = []
    for algo, env_id in recipes:
        path = zoo_path(algo, env_id)
        write_text(path, zoo_yaml(algo, env_id))
        out.append(path)
    return out


if __name__ == "__main__":
    for written in write_zoo_files():
        print(written)
