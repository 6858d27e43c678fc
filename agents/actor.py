"""A trained policy's deterministic actor as a plain description: numpy arrays, no torch.

:func:`describe` reads an SB3 model (and its VecNormalize statistics) into an :class:`Actor`:
everything between the env's observation and the action that SB3's ``predict(deterministic=True)``
returns, as data. The ONNX writer (:mod:`cobot7_agents.onnx_export`) builds its graph from it, and
a generated-C network can too; :meth:`Actor.__call__` evaluates it in numpy (the stages' reference).

The stages, in order:

1. **input**: one float32 vector, a Dict observation flattened as ``gymnasium.spaces.flatten``
   does (its keys in the space's order, sorted: ``achieved_goal``, ``desired_goal``,
   ``observation`` for Reach); :attr:`Actor.layout` gives each key's ``start`` and ``size``.
2. **normalisation** (a run with VecNormalize): in float64, ``clip((x - mean) / sqrt(var + eps),
   -clip_obs, clip_obs)`` as ``VecNormalize.normalize_obs`` computes it; keys it does not normalise
   pass with mean 0, std 1 and no clip; then float32, as the policy casts it.
3. **features**: the flat vector, and for :class:`cobot7_agents.extractors.GoalErrorExtractor`
   ``(desired_goal - achieved_goal) / error_scale`` appended.
4. **layers**: ``("linear", W, b)`` (``y = x W^T + b``, W as torch stores it: out x in),
   ``("relu",)``, ``("tanh",)``, ``("affine", mean, std, scale, bias)`` (``(x - mean) / std *
   scale + bias``: CrossQ's BatchRenorm in evaluation mode). SAC and TQC end in their squashing
   ``tanh``, TD3 in its ``Tanh``; PPO ends at the Gaussian's mean.
5. **output**: ``"unscale"`` (squashed policies: ``low + 0.5 (a + 1) (high - low)``, SB3's
   ``unscale_action``) or ``"clip"`` (PPO: ``clip(a, low, high)``), to the action space's bounds.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cobot7_env.errors import Cobot7ValueError

__all__ = ["Actor", "describe", "SUPPORTED"]

#: What :func:`describe` takes: the algorithms (by SB3 class name), their MLP policies, extractors
#: and activations (the one-line error of anything else names them).
SUPPORTED = {
    "algorithms": ("SAC", "TD3", "PPO", "TQC", "CrossQ"),
    "policies": ("MlpPolicy", "MultiInputPolicy"),
    "extractors": ("FlattenExtractor", "CombinedExtractor", "GoalErrorExtractor", "FlatGoalErrorExtractor"),
    "layers": ("Linear", "ReLU", "Tanh", "BatchRenorm1d"),
}
#: The classes those policy names are (SB3's ``MlpPolicy`` is an alias of each algorithm's own).
POLICY_CLASSES = (
    "SACPolicy",
    "TD3Policy",
    "ActorCriticPolicy",
    "TQCPolicy",
    "CrossQPolicy",
    "MultiInputPolicy",
    "MultiInputActorCriticPolicy",
)


@dataclasses.dataclass
class Actor:
    """The deterministic actor of a trained policy (see the module's stages)."""

    algo: str
    layout: list[dict]  # [{"key": name or None (a Box), "start", "size"}], in the input's order
    norm: dict | None  # {"mean", "std" (float64, per element), "clip" (float64, inf where none)}
    goal_error: dict | None  # {"achieved": (start, size), "desired": (start, size), "scale"}
    layers: list[tuple]
    output: str  # "unscale" or "clip"
    low: np.ndarray  # the action space's bounds, float32
    high: np.ndarray

    @property
    def obs_size(self) -> int:
        return sum(e["size"] for e in self.layout)

    @property
    def action_size(self) -> int:
        return int(self.low.size)

    def __call__(self, obs: np.ndarray, dtype=np.float32) -> np.ndarray:
        """The actions of a batch of flat observations (N x obs_size), in numpy. ``dtype``
        np.float64: every stage after the float32 observation in float64 (the weights are float32
        numbers, exact in float64), as the generated C network (:mod:`cobot7_agents.policy_c`)
        evaluates it."""
        f = np.dtype(dtype).type
        x = np.asarray(obs, dtype=np.float32)
        if self.norm is not None:
            n = self.norm
            x = np.minimum(np.maximum((x.astype(np.float64) - n["mean"]) / n["std"], -n["clip"]), n["clip"])
        x = x.astype(f)
        if self.goal_error is not None:
            g = self.goal_error
            (a0, na), (d0, nd) = g["achieved"], g["desired"]
            err = (x[:, d0 : d0 + nd] - x[:, a0 : a0 + na]) / f(g["scale"])
            x = np.concatenate([x, err], axis=1)
        for layer in self.layers:
            p = [np.asarray(v, f) for v in layer[1:]]
            if layer[0] == "linear":
                x = x @ p[0].T + p[1]
            elif layer[0] == "relu":
                x = np.maximum(x, f(0))
            elif layer[0] == "tanh":
                x = np.tanh(x)
            else:  # affine
                x = (x - p[0]) / p[1] * p[2] + p[3]
        low, high = self.low.astype(f), self.high.astype(f)
        if self.output == "unscale":
            return low + f(0.5) * (x + f(1)) * (high - low)
        return np.minimum(np.maximum(x, low), high)


def _unsupported(what: str, got: str) -> Cobot7ValueError:
    return Cobot7ValueError(
        f"{what} {got}: not exportable; supported: feed-forward (MLP) policies of "
        f"{', '.join(SUPPORTED['algorithms'])} ({' or '.join(SUPPORTED['policies'])}, extractors "
        f"{', '.join(SUPPORTED['extractors'])}, layers {', '.join(SUPPORTED['layers'])})"
    )


def _f32(t) -> np.ndarray:
    return t.detach().cpu().numpy().astype(np.float32)


def _layers(modules) -> list[tuple]:
    """The layer list of torch modules (Sequentials flattened, Identity and Flatten dropped)."""
    import torch.nn as nn

    out: list[tuple] = []
    for m in modules:
        name = type(m).__name__
        if isinstance(m, nn.Sequential):
            out += _layers(m)
        elif isinstance(m, nn.Linear):
            bias = _f32(m.bias) if m.bias is not None else np.zeros(m.out_features, np.float32)
            out.append(("linear", _f32(m.weight), bias))
        elif isinstance(m, nn.ReLU):
            out.append(("relu",))
        elif isinstance(m, nn.Tanh):
            out.append(("tanh",))
        elif name == "BatchRenorm1d":  # sb3_contrib's (CrossQ), in evaluation mode: running statistics
            std = (m.ra_var + m.eps).sqrt()
            ones, zeros = np.ones(m.num_features, np.float32), np.zeros(m.num_features, np.float32)
            scale, shift = (_f32(m.scale), _f32(m.bias)) if m.affine else (ones, zeros)
            out.append(("affine", _f32(m.ra_mean), _f32(std), scale, shift))
        elif not isinstance(m, (nn.Identity, nn.Flatten)):
            raise _unsupported("layer", name)
    return out


def _layout(space) -> list[dict]:
    import gymnasium as gym

    boxes = dict(space.spaces) if isinstance(space, gym.spaces.Dict) else {None: space}
    layout, start = [], 0
    for key, box in boxes.items():
        if not isinstance(box, gym.spaces.Box) or len(box.shape) != 1:
            raise _unsupported("observation space", str(space))
        layout.append({"key": key, "start": start, "size": int(box.shape[0])})
        start += int(box.shape[0])
    return layout


def _norm(vecnorm, layout: list[dict]) -> dict | None:
    """VecNormalize's observation statistics per flat element (identity where it does not normalise)."""
    if vecnorm is None or not vecnorm.norm_obs:
        return None
    size = sum(e["size"] for e in layout)
    mean, std, clip = np.zeros(size), np.ones(size), np.full(size, np.inf)
    for e in layout:
        rms = vecnorm.obs_rms if e["key"] is None else vecnorm.obs_rms.get(e["key"])
        if e["key"] is not None and e["key"] not in (vecnorm.norm_obs_keys or []):
            continue
        sl = slice(e["start"], e["start"] + e["size"])
        mean[sl] = rms.mean
        std[sl] = np.sqrt(rms.var + vecnorm.epsilon)  # as VecNormalize._normalize_obs, in float64
        clip[sl] = vecnorm.clip_obs
    return {"mean": mean, "std": std, "clip": clip}


def _goal_error(extractor, layout: list[dict]) -> dict | None:
    """The extractor's extra feature; its concatenation must be the flat layout's order."""
    name = type(extractor).__name__
    keys = [e["key"] for e in layout]
    if name == "FlattenExtractor" or (name == "CombinedExtractor" and list(extractor.extractors) == keys):
        parts = extractor.extractors.values() if name == "CombinedExtractor" else ()
        if not all(type(m).__name__ == "Flatten" for m in parts):
            raise _unsupported("features extractor", "CombinedExtractor with image entries")
        return None
    if name == "FlatGoalErrorExtractor" and keys == [None]:  # the goal Dict flattened: (a, d, observation)
        g = extractor.goal_size
        return {"achieved": (0, g), "desired": (g, g), "scale": float(extractor.error_scale)}
    if name != "GoalErrorExtractor" or list(extractor.KEYS) != keys:
        raise _unsupported("features extractor", name)
    at = {e["key"]: (e["start"], e["size"]) for e in layout}
    return {"achieved": at["achieved_goal"], "desired": at["desired_goal"], "scale": float(extractor.error_scale)}


def describe(model, vecnorm=None, observation_space=None) -> Actor:
    """The :class:`Actor` of an SB3 (or sb3-contrib) model, with ``vecnorm``'s observation statistics
    (a VecNormalize or None); a Cobot7ValueError naming what is supported for anything else.
    ``observation_space``: the env's Dict space of a model that takes it flattened (a config's
    ``env_wrapper``): the same input vector, its layout naming the Dict's keys."""
    import gymnasium as gym

    algo = type(model).__name__
    if algo not in SUPPORTED["algorithms"]:
        raise _unsupported("algorithm", algo)
    policy = model.policy
    if type(policy).__name__ not in POLICY_CLASSES:
        raise _unsupported("policy", type(policy).__name__)
    if getattr(model, "use_sde", False):
        raise _unsupported("policy", f"{type(policy).__name__} with use_sde (state-dependent exploration)")
    space = model.action_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise _unsupported("action space", str(space))
    layout = _layout(model.observation_space)
    if algo == "PPO":
        extractor, output = policy.pi_features_extractor, "clip"
        layers = _layers([policy.mlp_extractor.policy_net, policy.action_net])  # the Gaussian's mean
    else:
        actor = policy.actor
        extractor, output = actor.features_extractor, "unscale"
        # TD3's mu ends in its Tanh; SAC, TQC, CrossQ: the squashed Gaussian's mode, tanh(mean)
        layers = _layers([actor.mu]) if algo == "TD3" else _layers([actor.latent_pi, actor.mu]) + [("tanh",)]
    if output == "unscale" and not policy.squash_output:
        raise _unsupported("policy", f"{type(policy).__name__} without squash_output")
    norm, goal_error = _norm(vecnorm, layout), _goal_error(extractor, layout)
    if observation_space is not None:
        named = _layout(observation_space)
        if [e["key"] for e in layout] != [None] or sum(e["size"] for e in named) != layout[0]["size"]:
            raise Cobot7ValueError(
                f"observation_space: expected the space whose flattening is the model's input "
                f"{model.observation_space}, got {observation_space}"
            )
        layout = named
    return Actor(
        algo.lower(),
        layout,
        norm,
        goal_error,
        layers,
        output,
        space.low.astype(np.float32),
        space.high.astype(np.float32),
    )
