"""The ranges of the training numbers that multiply work or memory, checked before anything runs.

``cobot7 train`` checks a new run's config with :func:`check_config` (through
:func:`cobot7_agents.config.algo_kwargs`) and ``cobot7 sweep`` every cell of its grid the same
way before the first cell starts; :func:`check_seed` is the seed's, for both. Each message names
the key, the value, the range and, where the value sets a size, what it would cost.

====================== ================================ ===========================================
key                    range                            why
====================== ================================ ===========================================
seed                   0 .. 2^32 - 1                    numpy's and SB3's seeds are 32-bit
gamma                  (0, 1]                           a discount
learning_rate          > 0 (or ``lin_<x>``, x > 0)      a step size
batch_size             1 .. 65536                       one gradient step's samples
buffer_size            1 .. 10^7                        a replay buffer holds this many transitions
n_steps                1 .. 10^6 (times n_envs <= 10^7) the rollout buffer holds n_steps x n_envs
n_envs                 1 .. 256                         one env (and its engine) per entry
n_timesteps            1 .. 10^10                       the run's length
net_arch               <= 16 layers of 1 .. 4096 units  each layer's weights are units^2 float32
eval.episodes          1 .. 10^4                        a sweep evaluates every cell and checkpoint
eval.max_episode_steps 1 .. 10^6                        the length of each evaluation episode
====================== ================================ ===========================================
"""

from __future__ import annotations

import math
import numbers

from cobot7_env.errors import Cobot7ValueError, order_of

SEED_MAX = 2**32 - 1
#: key -> (least, most) of an integer hyperparameter, and what one unit costs (for the message).
INT_RANGES = {
    "batch_size": (1, 65536, "samples per gradient step"),
    "buffer_size": (1, 10**7, "transitions held in memory"),
    "n_steps": (1, 10**6, "steps per rollout and env"),
    "n_envs": (1, 256, "envs, each with its own engine"),
    "n_timesteps": (1, 10**10, "env steps"),
}
ROLLOUT_MAX = 10**7  # n_steps x n_envs
#: A sweep's evaluation of every cell and each of its checkpoints: episodes and their length.
MAX_EVAL_EPISODES, MAX_EPISODE_STEPS = 10_000, 1_000_000
MAX_LAYERS, MAX_UNITS = 16, 4096


def _is_int(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_seed(name: str, value) -> int:
    """A run's seed: an int in [0, SEED_MAX]."""
    if not _is_int(value) or not 0 <= value <= SEED_MAX:
        raise Cobot7ValueError(f"{name}: expected an integer seed in 0 .. 2^32 - 1 (numpy's range), got {value!r}")
    return int(value)


def _check_int(key: str, value) -> None:
    low, high, what = INT_RANGES[key]
    if not _is_int(value) or value < low:
        raise Cobot7ValueError(f"{key}: expected an integer >= {low} ({what}), got {value!r}")
    if value > high:
        raise Cobot7ValueError(f"{key} = {value!r}: {order_of(value)} {what}; expected at most {order_of(high)}")


def _check_net_arch(value, where: str = "policy_kwargs.net_arch") -> None:
    if isinstance(value, dict):  # {pi: [...], vf: [...]} or {pi:, qf:}
        for k, v in value.items():
            _check_net_arch(v, f"{where}.{k}")
        return
    if not isinstance(value, (list, tuple)) or len(value) > MAX_LAYERS:
        raise Cobot7ValueError(
            f"{where}: expected a list of at most {MAX_LAYERS} layer sizes (or a mapping of such lists), got {value!r}"
        )
    for units in value:
        if not _is_int(units) or not 1 <= units <= MAX_UNITS:
            raise Cobot7ValueError(
                f"{where}: expected layer sizes in 1 .. {MAX_UNITS} (a layer holds units^2 weights: "
                f"{order_of(units * units) if _is_int(units) and units > 0 else '?'} here), got {units!r} in {value!r}"
            )


def check_config(cfg: dict) -> None:
    """Refuse a resolved config whose sizes or rates are out of the ranges above."""
    gamma = cfg.get("gamma")
    if gamma is not None and (
        isinstance(gamma, bool) or not isinstance(gamma, numbers.Real) or not 0 < float(gamma) <= 1
    ):
        raise Cobot7ValueError(f"gamma: expected a discount in (0, 1], got {gamma!r}")
    rate = cfg.get("learning_rate")
    value = rate[4:] if isinstance(rate, str) and rate.startswith("lin_") else rate
    try:
        x = None if value is None or isinstance(value, bool) else float(value)
    except (TypeError, ValueError):  # not a number: config.algo_kwargs names it
        x = None
    if x is not None and not (math.isfinite(x) and x > 0):
        raise Cobot7ValueError(f"learning_rate: expected a finite number > 0 (or lin_<number>), got {rate!r}")
    for key in INT_RANGES:
        if cfg.get(key) is not None:
            _check_int(key, cfg[key])
    if "n_steps" in cfg and cfg["n_steps"] * cfg.get("n_envs", 1) > ROLLOUT_MAX:
        total = cfg["n_steps"] * cfg.get("n_envs", 1)
        raise Cobot7ValueError(
            f"n_steps x n_envs = {cfg['n_steps']} x {cfg.get('n_envs', 1)}: a rollout buffer of {order_of(total)} "
            f"steps; expected at most {order_of(ROLLOUT_MAX)}"
        )
    net_arch = (cfg.get("policy_kwargs") or {}).get("net_arch")
    if net_arch is not None:
        _check_net_arch(net_arch)
