"""``cobot7 export onnx``: a run's deterministic policy as one ONNX file (the ``onnx`` extra).

The graph is built with ``onnx.helper`` from the run's :class:`cobot7_agents.actor.Actor` (the
plain description a generated-C network reads too), not by tracing torch: no exporter (torch 2.x's
needs onnxscript) and no torch at inference, and every stage of the description is one or a few
ONNX operators (opset :data:`OPSET`; Gemm, Relu, Tanh, Cast, Slice, Concat and elementwise ones).

Input ``obs``: float32, ``batch x obs_size``, a Dict observation flattened as
``gymnasium.spaces.flatten`` does (the layout is in the metadata). Output ``action``: float32,
``batch x action_size``, what ``predict(obs, deterministic=True)`` returns after the run's
VecNormalize (if any). The metadata (``metadata_props``, all strings, JSON where structured) is
:data:`METADATA_KEYS`. :func:`check` runs the file with onnxruntime on observations of real
episodes of the run's env and returns the largest difference from SB3's actions.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from cobot7_env.errors import Cobot7ValueError, require

from . import runs
from .actor import Actor, describe

__all__ = ["export_run", "build_model", "check", "load_run", "collect_observations", "flatten"]

OPSET = 17
#: IR version 8 (opset <= 17): what onnxruntime >= 1.11 reads.
IR_VERSION = 8
#: The actions must equal SB3's to this (float32 networks summed in another order).
TOLERANCE = 1e-6
#: Observations :func:`check` also compares one at a time.
SINGLE = 200
DEFAULT_NAME = "policy.onnx"
METADATA_KEYS = (
    "cobot7.version",  # cobot7_env.__version__ that exported it
    "cobot7.algo",
    "cobot7.env_id",
    "cobot7.env_kwargs",  # JSON: the run's gym.make kwargs (control mode among them)
    "cobot7.control",
    "cobot7.obs_layout",  # JSON: [{"key", "start", "size"}], key null for a Box observation
    "cobot7.action_scaling",  # JSON: {"output": "unscale" | "clip", "low", "high", "arm", "tau_max"}
    "cobot7.vecnormalize",  # JSON: {"clip_obs", "epsilon", "keys"} or null
    "cobot7.config_sha256",  # SHA-256 of the run's config.yaml, as `sha256sum` prints it
    "cobot7.cell_hash",  # a sweep cell's hash (cell.json), or ""
)


def run_config(run_dir: str | Path, arg: str = "--run") -> dict:
    """The config.yaml of a finished run directory (one with its model.zip), checked before any work."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise runs.missing_path(arg, run_dir, "no such run directory (cobot7 train's --out)")
    if not (run_dir / runs.CONFIG).is_file():
        raise runs.missing_path(arg, run_dir, "not a run directory: no config.yaml in it")
    cfg = runs.read_run_config(run_dir, arg)
    if not (run_dir / runs.MODEL).is_file():
        why = "no model.zip: the run has not finished (cobot7 train --resume)"
        raise runs.missing_path(arg, run_dir / runs.MODEL, why)
    return cfg


def load_run(run_dir: str | Path, arg: str = "--run"):
    """(config, model, VecNormalize or None) of a finished run directory, the model loaded to act."""
    from .bench import interface_kwargs
    from .loading import check_model_zip, load_model, load_vecnormalize
    from .vecenv import make_env

    cfg = run_config(run_dir, arg)
    run_dir, model_zip = Path(run_dir), Path(run_dir) / runs.MODEL
    model = load_model(check_model_zip(arg, model_zip), cfg["algo"], inference=True)
    vecnorm = None
    if (run_dir / runs.VECNORMALIZE).is_file():
        env = make_env(cfg["env_id"], interface_kwargs(cfg.get("env_kwargs", {})), wrapper=cfg.get("env_wrapper"))
        vecnorm = load_vecnormalize(run_dir / runs.VECNORMALIZE, env)
    return cfg, model, vecnorm


def run_actor(cfg: dict, model, vecnorm) -> Actor:
    """:func:`~cobot7_agents.actor.describe` of a run's model; one trained on the goal Dict
    flattened (``env_wrapper``) keeps the Dict's keys in its layout (the same input vector, which
    gymnasium flattens in key order), so its input is every other Reach agent's."""
    from .bench import interface_kwargs
    from .envids import env_traits

    space = None
    if cfg.get("env_wrapper") is not None:
        space = env_traits(cfg["env_id"], interface_kwargs(cfg.get("env_kwargs", {})))[0]
    return describe(model, vecnorm, space)


def env_scaling(cfg: dict) -> dict:
    """What the env does with the action: its ArmConfig (control mode, action rate, the mode's
    scales) and tau_max (torque mode: tau = a tau_max; residual: residual_fraction a tau_max)."""
    import dataclasses

    from .vecenv import make_env

    env = make_env(cfg["env_id"], cfg.get("env_kwargs", {}))
    try:
        robot = env.unwrapped.robot
        return {"arm": dataclasses.asdict(robot.config), "tau_max": robot.model.tau_max.tolist()}
    finally:
        env.close()


def metadata(run_dir: Path, cfg: dict, actor: Actor, vecnorm) -> dict[str, str]:
    import cobot7_env

    cell = runs._read_json(run_dir / "cell.json") or {}
    norm = None
    if vecnorm is not None and vecnorm.norm_obs:
        norm = {"clip_obs": vecnorm.clip_obs, "epsilon": vecnorm.epsilon, "keys": vecnorm.norm_obs_keys}
    env_kwargs = cfg.get("env_kwargs", {})
    scaling = {"output": actor.output, "low": actor.low.tolist(), "high": actor.high.tolist(), **env_scaling(cfg)}
    values = (
        cobot7_env.__version__,
        str(cfg["algo"]),  # a bc run's is "bc": its model is SAC's
        cfg["env_id"],
        json.dumps(env_kwargs, sort_keys=True, default=runs._jsonable),
        str(env_kwargs.get("control", "torque")),
        json.dumps(actor.layout),
        json.dumps(scaling),
        json.dumps(norm),
        hashlib.sha256((run_dir / runs.CONFIG).read_bytes()).hexdigest(),
        str(cell.get("hash", "")) if isinstance(cell, dict) else "",
    )
    return dict(zip(METADATA_KEYS, values))


def build_model(actor: Actor, props: dict[str, str] | None = None):
    """The ``onnx.ModelProto`` of ``actor`` (checked by ``onnx.checker``), with ``props`` as metadata."""
    onnx = require("onnx", "onnx")
    from onnx import TensorProto, helper, numpy_helper

    inits: list = []  # TensorProtos
    nodes: list = []  # NodeProtos

    def const(name: str, value, dtype=np.float32) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(kind: str, inputs: list[str], **attrs) -> str:
        out = f"{kind.lower()}_{len(nodes)}"
        nodes.append(helper.make_node(kind, inputs, [out], **attrs))
        return out

    x = "obs"
    if actor.norm is not None:  # VecNormalize.normalize_obs: float64, then the policy's float32
        n = actor.norm
        x = op("Cast", [x], to=TensorProto.DOUBLE)
        mean, std = const("norm_mean", n["mean"], np.float64), const("norm_std", n["std"], np.float64)
        lo, hi = const("norm_low", -n["clip"], np.float64), const("norm_high", n["clip"], np.float64)
        x = op("Min", [op("Max", [op("Div", [op("Sub", [x, mean]), std]), lo]), hi])
        x = op("Cast", [x], to=TensorProto.FLOAT)
    if actor.goal_error is not None:  # GoalErrorExtractor: (desired - achieved) / error_scale appended
        g = actor.goal_error
        axes = const("axis_1", [1], np.int64)

        def part(name: str) -> str:
            s, k = g[name]
            return op(
                "Slice", [x, const(f"{name}_start", [s], np.int64), const(f"{name}_end", [s + k], np.int64), axes]
            )

        err = op("Div", [op("Sub", [part("desired"), part("achieved")]), const("error_scale", g["scale"])])
        x = op("Concat", [x, err], axis=1)
    for i, layer in enumerate(actor.layers):
        if layer[0] == "linear":
            x = op("Gemm", [x, const(f"W{i}", layer[1]), const(f"b{i}", layer[2])], transB=1)
        elif layer[0] in ("relu", "tanh"):
            x = op(layer[0].capitalize(), [x])
        else:  # affine: BatchRenorm in evaluation mode, in its own order of operations
            x = op("Div", [op("Sub", [x, const(f"mean{i}", layer[1])]), const(f"std{i}", layer[2])])
            x = op("Add", [op("Mul", [x, const(f"scale{i}", layer[3])]), const(f"bias{i}", layer[4])])
    low = const("action_low", actor.low)
    if actor.output == "unscale":  # SB3's unscale_action: low + 0.5 * (a + 1) * (high - low)
        half = op("Mul", [const("half", 0.5), op("Add", [x, const("one", 1.0)])])
        x = op("Add", [low, op("Mul", [half, const("action_range", actor.high - actor.low)])])
    else:  # np.clip(a, low, high)
        x = op("Min", [op("Max", [x, low]), const("action_high", actor.high)])
    nodes.append(helper.make_node("Identity", [x], ["action"]))
    graph = helper.make_graph(
        nodes,
        f"cobot7_{actor.algo}_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", actor.obs_size])],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", actor.action_size])],
        inits,
        doc_string=f"obs layout {json.dumps(actor.layout)}; action {actor.output} to [low, high]",
    )
    opset = [helper.make_opsetid("", OPSET)]
    model = helper.make_model(graph, producer_name="cobot7", opset_imports=opset, ir_version=IR_VERSION)
    model.producer_version = dict(props or {}).get("cobot7.version", "")
    helper.set_model_props(model, dict(props or {}))
    onnx.checker.check_model(model, full_check=True)
    return model


def export_run(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write the run's policy as ONNX to ``out`` (default ``<run>/policy.onnx``); returns the path."""
    onnx = require("onnx", "onnx")
    from cobot7_env.atomic import atomic_path, check_out_file

    run_config(run_dir)
    run_dir = Path(run_dir)
    target = check_out_file(Path(out) if out is not None else run_dir / DEFAULT_NAME, "--out")
    cfg, model, vecnorm = load_run(run_dir)
    actor = run_actor(cfg, model, vecnorm)
    proto = build_model(actor, metadata(run_dir, cfg, actor, vecnorm))
    with atomic_path(target) as tmp:
        onnx.save_model(proto, str(tmp))
    return target


def collect_observations(env_id: str, env_kwargs: dict, n: int, seed: int = 0) -> list:
    """``n`` observations of episodes of the env, acting uniformly at random (reset seeds seed, seed + 1, ...)."""
    import gymnasium as gym

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    env = gym.make(env_id, **env_kwargs)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out, episode = [obs], 0
    try:
        while len(out) < n:
            obs, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                episode += 1
                obs, _ = env.reset(seed=seed + episode)
            out.append(obs)
    finally:
        env.close()
    return out


def flatten(layout: list[dict], observations: list) -> np.ndarray:
    """The ONNX input of a list of env observations (N x obs_size, float32)."""
    if layout[0]["key"] is None:
        return np.asarray(observations, dtype=np.float32)
    return np.concatenate([np.asarray([o[e["key"]] for o in observations], np.float32) for e in layout], axis=1)


def batch(observations: list):
    """The observations as one SB3 batch (a dict of stacked arrays for a Dict observation)."""
    if isinstance(observations[0], dict):
        return {k: np.stack([o[k] for o in observations]) for k in observations[0]}
    return np.stack(observations)


def sb3_actions(model, vecnorm, observations: list) -> np.ndarray:
    """What the run's policy does, as ``cobot7 bench`` calls it: VecNormalize, then predict."""
    obs = batch(observations)
    if vecnorm is not None:
        obs = vecnorm.normalize_obs(obs)
    return model.predict(obs, deterministic=True)[0]


def session(model: str | Path | bytes):
    """An onnxruntime session (CPU) of an ONNX file or its bytes."""
    ort = require("onnxruntime", "onnx")
    return ort.InferenceSession(model if isinstance(model, bytes) else str(model), providers=["CPUExecutionProvider"])


def check(run_dir: str | Path, onnx_path: str | Path, n: int = 10_000, seed: int = 0) -> dict:
    """onnxruntime against SB3 on ``n`` observations of episodes of the run's env: ``max_diff``, the
    largest absolute difference of the ONNX and SB3 actions with all of them in one batch on both sides (the
    :data:`TOLERANCE` check); on the first :data:`SINGLE` of them one at a time, ``max_diff_single``
    (ONNX vs SB3) and ``sb3_spread`` (SB3 one at a time vs SB3 batched: float32's own noise, which
    changes with the batch size)."""
    if n < 1:
        raise Cobot7ValueError(f"--check {n}: expected a number of observations >= 1")
    cfg, model, vecnorm = load_run(run_dir)
    observations = collect_observations(cfg["env_id"], cfg.get("env_kwargs", {}), n, seed)
    sess = session(onnx_path)
    layout = json.loads(sess.get_modelmeta().custom_metadata_map["cobot7.obs_layout"])
    flat = flatten(layout, observations)
    if cfg.get("env_wrapper") is not None:  # the model takes the same vector (FlattenObservation's)
        observations = list(flat)
    theirs = sb3_actions(model, vecnorm, observations)
    k = min(n, SINGLE)
    ours_1 = np.concatenate([sess.run(["action"], {"obs": flat[i : i + 1]})[0] for i in range(k)])
    theirs_1 = np.concatenate([sb3_actions(model, vecnorm, observations[i : i + 1]) for i in range(k)])
    return {
        "observations": n,
        "max_diff": float(np.max(np.abs(sess.run(["action"], {"obs": flat})[0] - theirs))),
        "max_diff_single": float(np.max(np.abs(ours_1 - theirs_1))),
        "sb3_spread": float(np.max(np.abs(theirs_1 - theirs[:k]))),
    }
