"""``cobot7 dataset``: the expert's and trained agents' episodes as Minari datasets (issue 28, item 1).

Built with Minari's own ``DataCollector`` and ``create_dataset`` (the ``datasets`` extra), stored
where Minari keeps them (``MINARI_DATASETS_PATH``, default ``~/.minari/datasets``), under IDs of
Minari's ``namespace/name-vN`` form (default ``cobot7/<task>-<control>-<policy>[-mismatch]-v0``).

Each step's ``infos`` hold the env's numeric info entries (``termination_reason``, a string, is left
out) and ``ticks``: the joint state after each physics tick of the step (``q``, ``qd``, 1 kHz) and the
torque the plant was given at it (``tau``: after saturation, torque noise and explicit friction),
arrays (n_ticks, 7); NaN at the reset and after an episode's runaway. The ticks are read by
wrapping the plant's ``step`` and ``step_many`` for the collection only: a ``step_many(tau, n)``
becomes n ``step(tau)`` calls, and the ideal plant's ``step_mode`` (a whole step in C) is turned
off, so the Arm runs the ticks one by one: the same bits, as the plants and the Arm document and
the replay test checks (the recovered env runs them the fast way).

The metadata: the env spec (its kwargs JSON: ``randomize`` and a ``model`` file path are), the eval
env (the same plant, the mismatched one where one was used), ``ref_min_score`` (a seeded random
policy) and ``ref_max_score`` (the expert), each the mean return over ``ref_episodes`` episodes of
the eval env from seed :data:`REF_SEED`, the algorithm, requirements (cobot7-env, gymnasium, minari
and the plant's engine at their installed versions), and ``cobot7`` (project version, control,
plant, mismatch, policy, seeds). ``dataset.recover_environment()`` remakes the env; stepping it
from an episode's recorded seed with its actions gives its observations and rewards bit for bit.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import re
import time
import warnings
from pathlib import Path

import numpy as np

from cobot7_env.errors import Cobot7ValueError, require

from .config import MISMATCH

minari = require("minari", "datasets")
from minari import DataCollector, StepDataCallback  # noqa: E402  (after require's one-line error)

NAMESPACE = "cobot7"
#: Minari's ``namespace/name-vN``, the namespace and version required here.
ID_RE = re.compile(r"^[A-Za-z0-9_][-\w]*/[A-Za-z0-9_][-\w]*?-v\d+$")
ID_FORM = f"namespace/name-vN, e.g. {NAMESPACE}/trackline-residual-expert-v0"
#: The reset seed of the first reference-score episode (far from the collection seeds' 0, 1, ...).
REF_SEED = 10_000
ENGINES = {"pybullet": "pybullet", "mujoco": "mujoco"}  # plant -> the distribution it needs


def check_id(dataset_id, arg: str = "--id") -> str:
    from minari.dataset.minari_dataset import parse_dataset_id

    try:  # Minari's own rule (e.g. a namespace of two characters or more), and ours: -vN given
        ok = isinstance(dataset_id, str) and bool(ID_RE.match(dataset_id)) and bool(parse_dataset_id(dataset_id))
    except ValueError:
        ok = False
    if not ok:
        raise Cobot7ValueError(f"{arg} {dataset_id!r}: not a Minari dataset ID; expected {ID_FORM}")
    return dataset_id


def default_id(env_id: str, control: str, policy: str, mismatch: bool) -> str:
    task = re.sub(r"-v\d+$", "", env_id.rpartition(":")[2].rpartition("/")[2]).lower()
    name = re.sub(r"[^-\w]", "_", f"{task}-{control}-{policy}" + ("-mismatch" if mismatch else ""))
    return f"{NAMESPACE}/{name}-v0"


def exists(dataset_id: str) -> bool:
    return dataset_id in minari.list_local_datasets()


class TickData(StepDataCallback):
    """Minari's step data with ``info`` = the env's numeric entries + ``ticks`` (module docstring).
    At each reset it wraps the (possibly new) plant; each step reads and clears the tick log."""

    def __init__(self):
        self.plant, self.log, self.n_ticks = None, [], 1

    def __call__(self, env, obs, info, action=None, **kw):
        data = super().__call__(env, obs=obs, info=info, action=action, **kw)
        robot = env.unwrapped.robot
        if action is None:  # a reset: the plant may be a new one
            self._wrap(robot.plant)
            self.n_ticks = robot.n_ticks
        ticks = np.full((3, self.n_ticks, 7), np.nan)
        for k, row in enumerate(self.log[: self.n_ticks]):
            ticks[:, k] = row
        self.log = []
        # Not "TimeLimit.truncated": rl-zoo3's gym_patches (once rl_zoo3 is imported anywhere in the
        # process) make gymnasium's TimeLimit add it at an episode's last step only, and Minari
        # needs one set of info keys for every step.
        keep = {
            k: v
            for k, v in info.items()
            if isinstance(v, (bool, int, float, np.bool_, np.floating)) and k != "TimeLimit.truncated"
        }
        data["info"] = {**keep, "ticks": {"q": ticks[0], "qd": ticks[1], "tau": ticks[2]}}
        return data

    def _wrap(self, plant) -> None:
        if plant is self.plant:
            return
        step, step_many, state = plant.step, plant.step_many, plant.state  # the class's, bound
        inside = [False]  # a plant's step may call its own step_many (the ideal plant's) or back

        def tick(tau):
            if inside[0]:
                return step(tau)
            inside[0] = True
            try:
                step(tau)
            finally:
                inside[0] = False
            q, qd = state()
            self.log.append((q, qd, np.asarray(tau, dtype=np.float64)))

        def many(tau, n):
            if inside[0]:
                return step_many(tau, n)
            for _ in range(int(n)):
                tick(tau)

        plant.step, plant.step_many = tick, many  # instance attributes: this plant only
        if hasattr(plant, "step_mode"):  # the ideal plant's whole step in C: the Arm then goes tick by tick
            plant.step_mode = None
        self.plant = plant


def env_kwargs(control: str | None, mismatch: bool, extra: dict | None = None) -> dict:
    kwargs: dict = dict(MISMATCH) if mismatch else {}
    if control is not None:
        kwargs["control"] = control
    kwargs.update(extra or {})
    return kwargs


def _run_policy(run_dir, env_id: str, control: str | None):
    """(predict, label, control) of a run directory, refused unless it is a finished, loadable run
    trained on ``env_id`` (and ``control`` where given)."""
    from .bench import _check_run

    why, run = _check_run(Path(run_dir))
    if run is None:
        raise Cobot7ValueError(f"--policy {run_dir}: not a usable run directory ({why})")
    cfg = run["cfg"]
    own = cfg.get("env_kwargs", {}).get("control", "torque")
    if cfg["env_id"] != env_id:
        raise Cobot7ValueError(
            f"--policy {run_dir}: trained on {cfg['env_id']} (its config.yaml), expected --env {env_id}"
        )
    if control is not None and control != own:
        raise Cobot7ValueError(f"--policy {run_dir}: trained in {own!r} mode, expected --control {control}")
    return run, f"{cfg['algo']}-s{cfg.get('seed', 0)}", own


def mean_return(env, act, episodes: int, seed: int) -> float:
    """The mean return of ``act(obs)`` over ``episodes`` episodes of ``env`` from reset seed ``seed``."""
    total = 0.0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))
            total, done = total + float(reward), terminated or truncated
    return total / episodes


def _check_json(kwargs: dict) -> None:
    import json

    for key, value in kwargs.items():
        try:
            json.dumps(value)
        except (TypeError, ValueError):
            raise Cobot7ValueError(
                f"env kwarg {key}={value!r}: not JSON-able, so no env spec of a dataset can hold it; expected "
                "numbers, strings, lists and dicts (model=: a model file's path)"
            ) from None


def _requirements(plant: str) -> list[str]:
    names = ["cobot7-env", "gymnasium", "minari"] + ([ENGINES[plant]] if plant in ENGINES else [])
    out = []
    for name in names:
        with contextlib.suppress(importlib.metadata.PackageNotFoundError):
            out.append(f"{name}=={importlib.metadata.version(name)}")
    return out


def create(
    env_id: str,
    control: str | None = None,
    policy: str = "expert",
    episodes: int = 10,
    seed: int = 0,
    mismatch: bool = False,
    dataset_id: str | None = None,
    force: bool = False,
    extra_env_kwargs: dict | None = None,
    ref_episodes: int = 3,
    log=print,
):
    """Collect ``episodes`` episodes of ``policy`` ("expert" or a run directory) on ``env_id`` (reset
    seeds ``seed``, ``seed + 1``, ...) into a Minari dataset; returns it. Every input is checked
    before anything is written."""
    import gymnasium as gym

    from cobot7_env import __version__

    from .bench import interface_kwargs, load_agent
    from .envids import check_env, check_env_kwargs

    check_env(env_id)
    for name, value in (("--episodes", episodes), ("--ref-episodes", ref_episodes)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise Cobot7ValueError(f"{name}: expected a number of episodes >= 1 (an integer), got {value!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise Cobot7ValueError(f"--seed: expected an integer >= 0, got {seed!r}")
    run = None
    if policy == "expert":
        label, algorithm = "expert", "cobot7 expert (CLIK + computed torque, nominal model)"
    else:
        run, label, control = _run_policy(policy, env_id, control)
        algorithm = f"{run['cfg']['algo']} ({Path(policy).name})"
    kwargs = env_kwargs(control, mismatch, extra_env_kwargs)
    check_env_kwargs(env_id, kwargs)
    _check_json(kwargs)  # Minari stores the env spec as JSON: a kwarg that is not fails now
    env = gym.make(env_id, **kwargs)
    robot = env.unwrapped.robot  # type: ignore[attr-defined]  # a Cobot7Env: check_env
    try:
        control = robot.control
        dataset_id = check_id(dataset_id) if dataset_id is not None else default_id(env_id, control, label, mismatch)
        if exists(dataset_id) and not force:
            raise Cobot7ValueError(
                f"--id {dataset_id}: the dataset exists; pass --force to replace it, or another --id"
            )
    except BaseException:
        env.close()
        raise
    spec = env.spec
    assert spec is not None  # gym.make's env has its spec
    agent_env = None
    t0 = time.time()
    collector = DataCollector(env, step_data_callback=TickData, record_infos=True)
    try:
        if run is not None:
            agent_env = gym.make(env_id, **interface_kwargs(kwargs))
            act = load_agent(run, agent_env)
        else:
            act = _expert(collector)
        mean_return(collector, act, episodes, seed)
        ref_env = gym.make(spec)
        try:
            ref_min = mean_return(ref_env, _random(ref_env, seed), ref_episodes, REF_SEED)
            ref_max = mean_return(ref_env, _expert(ref_env), ref_episodes, REF_SEED)
        finally:
            ref_env.close()
        if force and exists(dataset_id):
            minari.delete_dataset(dataset_id)
        with warnings.catch_warnings():  # author e-mail, code permalink: none to give
            warnings.simplefilter("ignore", UserWarning)
            dataset = collector.create_dataset(
                dataset_id=dataset_id,
                eval_env=spec,
                algorithm_name=algorithm,
                author="cobot7",
                ref_min_score=ref_min,
                ref_max_score=ref_max,
                num_episodes_average_score=ref_episodes,
                description=(
                    f"{label} on {env_id} ({control} mode, {'mismatched' if mismatch else 'nominal'} plant "
                    f"{spec.kwargs.get('plant', 'pybullet')}), {episodes} episodes from reset seed {seed}; infos: "
                    "the env's numeric entries and ticks (q, qd, tau per physics tick)"
                ),
                requirements=_requirements(robot.plant_name),
            )
        dataset.storage.update_metadata(
            {
                "cobot7": {
                    "version": __version__,
                    "env_id": env_id,
                    "control": control,
                    "plant": robot.plant_name,
                    "mismatch": bool(mismatch),
                    "policy": "expert" if run is None else str(policy),
                    "seed": int(seed),
                    "ref_seed": REF_SEED,
                    "physics_hz": float(1.0 / robot.dt),
                    "created_s": time.time() - t0,
                }
            }
        )
    finally:
        collector.close()
        if agent_env is not None:
            agent_env.close()
    log(f"created {dataset_id}: {episodes} episodes, {dataset.total_steps} steps in {time.time() - t0:.1f} s")
    return minari.load_dataset(dataset_id)


def _expert(env):
    from cobot7_env.envs.expert import Expert

    expert = Expert(env)  # bound to this env: it reads its reference and tick
    return lambda obs: expert.predict(obs)[0]


def _random(env, seed: int):
    space = env.action_space
    space.seed(seed)
    return lambda obs: space.sample()


def load(dataset_id: str, arg: str = "--dataset"):
    """The local dataset ``dataset_id``; a Cobot7ValueError naming ``arg`` if malformed or absent."""
    check_id(dataset_id, arg)
    if not exists(dataset_id):
        local = ", ".join(sorted(minari.list_local_datasets())) or "none"
        raise Cobot7ValueError(f"{arg} {dataset_id}: no such local dataset; expected one of: {local}")
    return minari.load_dataset(dataset_id)


def delete(dataset_id: str) -> None:
    load(dataset_id, "ID")
    minari.delete_dataset(dataset_id)


def summary(dataset) -> dict:
    meta = dataset.storage.metadata
    return {
        "id": dataset.spec.dataset_id,
        "episodes": dataset.total_episodes,
        "steps": dataset.total_steps,
        "size_mb": round(dataset.storage.get_size(), 3),
        "env": dataset.env_spec.id if dataset.env_spec else None,
        "algorithm": meta.get("algorithm_name"),
        "ref_min_score": meta.get("ref_min_score"),
        "ref_max_score": meta.get("ref_max_score"),
        **{k: v for k, v in meta.get("cobot7", {}).items() if k in ("control", "plant", "mismatch", "version")},
    }


def bc_data(dataset) -> dict:
    """``observations``, ``actions``, ``episode_starts`` of every step (the ``cobot7 bc`` data layout)."""
    obs: list = []
    actions, starts = [], []
    for ep in dataset.iterate_episodes():
        n = len(ep.actions)
        o = ep.observations
        obs.append({k: np.asarray(v[:n], np.float32) for k, v in o.items()} if isinstance(o, dict) else o[:n])
        actions.append(np.asarray(ep.actions, np.float32))
        starts.append(np.arange(n) == 0)
    observations: dict | np.ndarray
    if isinstance(obs[0], dict):
        observations = {k: np.concatenate([o[k] for o in obs]) for k in obs[0]}
    else:
        observations = np.concatenate(obs).astype(np.float32)
    return {"observations": observations, "actions": np.concatenate(actions), "episode_starts": np.concatenate(starts)}


def replay(dataset, index: int = 0) -> tuple:
    """(observations, rewards) of episode ``index`` replayed on ``dataset.recover_environment()``
    from its recorded reset seed with its recorded actions, stacked as the dataset stores them (a
    Dict space's as {key: array}): equal, bit for bit, to the episode's on a deterministic plant."""
    ep = next(iter(dataset.iterate_episodes([index])))
    seed = next(iter(dataset.storage.get_episode_metadata([index])))["seed"]
    env = dataset.recover_environment()
    try:
        obs, _ = env.reset(seed=int(seed))
        observations, rewards = [obs], []
        for action in ep.actions:
            obs, reward, *_ = env.step(action)
            observations.append(obs)
            rewards.append(reward)
    finally:
        env.close()
    if isinstance(obs, dict):
        return {k: np.stack([o[k] for o in observations]) for k in obs}, np.asarray(rewards)
    return np.stack(observations), np.asarray(rewards)
