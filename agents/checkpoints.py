"""The checkpoints of a training run: SB3's ``CheckpointCallback`` with the run directory's file
names (:func:`cobot7_agents.runs.checkpoint_files`), atomic writes, ``latest.json`` and the
newest ``keep`` kept; and what makes a resumed run continue exactly.

Where checkpoints fall. SB3's callback saves in ``_on_step`` every ``save_freq`` calls; this one
saves between rollouts, where the model has trained on everything it collected and an off-policy
buffer holds every transition so far (in ``_on_step`` the current one is not stored yet). An
off-policy run with one env (every shipped SAC/TD3 config) moreover saves only on an *episode
boundary*: the first rollout start after each ``save_freq`` steps at which the last step ended an
episode. There no simulator state is in flight, so nothing of the simulator needs saving: the
resumed env is reset into exactly the episode the uninterrupted run had just begun. PPO (and
off-policy runs with several envs, whose episodes do not end together) save at the first rollout
boundary after each interval; their resume starts fresh episodes, so it continues the run but not
bit for bit.

The random streams. Every reset of a training env is seeded from ``(run seed, env rank, episode
index)`` (:class:`SeededResets`), so an episode's start and its in-episode noise depend on the
seed and the count only, never on a generator's history. A checkpoint also saves (``.rng.pkl``)
the torch, numpy-global (replay and HER sampling, SB3's action noise) and Python ``random``
states, the action space's generator (the random actions before ``learning_starts``) and the
envs' episode counters; the action noise object itself is in the model file. Saving restores
those states afterwards, so taking a checkpoint (on Ctrl-C too) never changes the run: a run
resumed from any of its checkpoints equals the uninterrupted run with the same seed.

Ctrl-C or SIGTERM (:meth:`RunCheckpointCallback.request_stop`): the current episode (off-policy) or
rollout (PPO) is finished, a checkpoint taken, and training stops.

The learning curve (``learning_curve.png``) is redrawn at a checkpoint once CURVE_REFRESH_S have
passed since it was last drawn (drawing costs about half a second, which would dominate short runs'
checkpoints), at a Ctrl-C or SIGTERM checkpoint, and when the run ends (``train._finish``).

A checkpoint's ``.rng.pkl``, written after its other files, also holds their sha256 (and
``latest.json`` the sha256 of all of them), so a resume tells a complete checkpoint from a damaged
one (:mod:`cobot7_agents.integrity`).
"""

from __future__ import annotations

import pickle
import random
import sys
import time
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import CheckpointCallback

from . import curves, integrity, runs

#: Least wall time between two redraws of the learning curve at periodic checkpoints, s.
CURVE_REFRESH_S = 60.0


class SeededResets(gym.Wrapper):
    """Seeds every reset from ``(seed, rank, episode)`` (whatever seed the caller passes), so that
    episode ``k`` of env ``rank`` is the same however the run got there; ``episode`` counts the
    resets so far (set it to resume)."""

    def __init__(self, env, seed: int, rank: int = 0):
        super().__init__(env)
        self.base_seed, self.rank, self.episode = int(seed), int(rank), 0

    def episode_seed(self, episode: int) -> int:
        return int(np.random.SeedSequence([self.base_seed % 2**32, self.rank, int(episode)]).generate_state(1)[0])

    def reset(self, *, seed=None, options=None):
        seed = self.episode_seed(self.episode)
        self.episode += 1
        return self.env.reset(seed=seed, options=options)


def _dummy(venv):
    """The DummyVecEnv under ``venv``'s VecEnv wrappers (VecNormalize)."""
    while hasattr(venv, "venv"):
        venv = venv.venv
    return venv


def seeded_wrappers(venv) -> list:
    """The :class:`SeededResets` of each env of ``venv`` (empty if it has none)."""
    out = []
    for outer in getattr(_dummy(venv), "envs", []):
        env = outer
        while isinstance(env, gym.Wrapper) and not isinstance(env, SeededResets):
            env = env.env
        if isinstance(env, SeededResets):
            out.append(env)
    return out


def rng_state(model, boundary: bool) -> dict:
    """The random states a resumed run needs (module docstring)."""
    import torch

    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "random": random.getstate(),
        "action_space": model.action_space.np_random.bit_generator.state,
        "env_episodes": [w.episode for w in seeded_wrappers(model.get_env())],
        "boundary": bool(boundary),
    }


def set_rng_state(model, state: dict) -> None:
    """Put back the global and action-space generators of :func:`rng_state`."""
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["random"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def restore_env(model, state: dict) -> None:
    """Reset ``model``'s envs into the episodes the checkpoint's run was at: the one each had just
    begun (a checkpoint on an episode boundary) or the next one; VecNormalize's statistics are
    not updated by this reset (the uninterrupted run counted those observations already)."""
    venv = model.get_env()
    for wrapper, episodes in zip(seeded_wrappers(venv), state["env_episodes"]):
        wrapper.episode = max(0, int(episodes) - (1 if state["boundary"] else 0))
    vecnorm = model.get_vec_normalize_env()
    training = vecnorm.training if vecnorm is not None else None
    if vecnorm is not None:
        vecnorm.training = False
    try:
        model._last_obs = venv.reset()
    finally:
        if vecnorm is not None:
            vecnorm.training = training
    model._last_episode_starts = np.ones((venv.num_envs,), dtype=bool)
    if vecnorm is not None:
        model._last_original_obs = vecnorm.get_original_obs()


class RunCheckpointCallback(CheckpointCallback):
    """Checkpoints (model, replay buffer of an off-policy model, VecNormalize statistics, random
    states) into ``<run_dir>/checkpoints``, then ``latest.json``, ``meta.json`` (the run's steps and
    the current segment's end) and, at most every CURVE_REFRESH_S and at a stop, the learning curve.

    Args:
        run_dir: the run directory.  freq: env steps between checkpoints.
        wall_before: training wall time of the run's earlier segments, s.
        log: where the one line per checkpoint goes.  keep: checkpoints kept (the newest).
        segment: index of this process's segment in ``meta.json`` (None: not recorded).
        stop: an object with ``is_set()`` (a ``threading.Event``): once set, as :meth:`request_stop`
        (how a sweep's worker stops where no signal reaches it: a Ray task).
    """

    #: SB3's checkpoint types -> the keys of :func:`cobot7_agents.runs.checkpoint_files`.
    KINDS: ClassVar[dict[str, str]] = {"": "model", "replay_buffer_": "replay_buffer", "vecnormalize_": "vecnormalize"}

    def __init__(
        self,
        run_dir: str | Path,
        freq: int,
        wall_before: float = 0.0,
        log=print,
        keep: int = 2,
        segment: int | None = None,
        stop=None,
    ):
        super().__init__(
            save_freq=int(freq),
            save_path=str(Path(run_dir) / runs.CHECKPOINTS),
            name_prefix=runs.CHECKPOINT_PREFIX.rstrip("_"),
            save_replay_buffer=True,
            save_vecnormalize=True,
        )
        self.run_dir, self.wall_before, self.log, self.keep = Path(run_dir), float(wall_before), log, int(keep)
        self.segment, self.stop = segment, stop
        self.t0 = time.time()
        self.curve_drawn_at = self.t0  # the first periodic redraw comes CURVE_REFRESH_S after the start
        self.start_steps = 0
        self.next_at = 0  # set in _on_training_start
        self.episodic = False  # checkpoints only on episode boundaries (set in _on_training_start)
        self._episode_ended = False
        self.stop_requested, self.why = False, "Ctrl-C"
        self._announced = False
        self.stopped: dict | None = None  # the record of the checkpoint a requested stop took

    def _checkpoint_path(self, checkpoint_type: str = "", extension: str = "") -> str:
        return str(runs.checkpoint_files(self.run_dir, self.num_timesteps)[self.KINDS[checkpoint_type]])

    def _next_checkpoint(self, steps: int) -> int:
        return (steps // self.save_freq + 1) * self.save_freq

    def wall(self) -> float:
        """Training wall time of the run so far (earlier segments included), s."""
        return self.wall_before + time.time() - self.t0

    def request_stop(self, why: str = "Ctrl-C") -> None:
        """Take a checkpoint at the next boundary (module docstring) and stop training there;
        ``why`` (what asked: "Ctrl-C", "SIGTERM") is what the one line announcing it names."""
        self.stop_requested, self.why = True, why

    def _on_training_start(self) -> None:
        from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

        self.t0 = self.curve_drawn_at = time.time()
        self.start_steps = self.model.num_timesteps
        self.next_at = self._next_checkpoint(self.model.num_timesteps)
        self.episodic = isinstance(self.model, OffPolicyAlgorithm) and self.model.get_env().num_envs == 1  # type: ignore[union-attr]  # a model being trained has its env
        self._episode_ended = False

    def _on_step(self) -> bool:
        if self.stop is not None and self.stop.is_set():
            self.stop_requested = True
        if self.stop_requested and not self._announced:
            self._announced = True
            self.log(
                f"{self.why}: finishing the current {'episode' if self.episodic else 'rollout'} to save a "
                f"checkpoint ({self.why} again stops at once)"
            )
        if self.episodic:
            self._episode_ended = bool(np.all(self.locals["dones"]))
        return self.stopped is None  # checkpoints are taken in _on_rollout_start (module docstring)

    def _on_rollout_start(self) -> None:
        if self.model.num_timesteps <= self.start_steps or (self.episodic and not self._episode_ended):
            return  # not a boundary
        if self.stop_requested:
            self.stopped = self.save(draw_curve=True)
            self.log(
                f"checkpoint at {self.model.num_timesteps} steps (interrupted) " + curves.summary_line(self.run_dir)
            )
        elif self.model.num_timesteps >= self.next_at:
            self.save()
            self.next_at = self._next_checkpoint(self.model.num_timesteps)
            fps = (self.model.num_timesteps - self.start_steps) / max(1e-9, time.time() - self.t0)
            self.log(
                f"checkpoint at {self.model.num_timesteps} steps ({fps:.0f} steps/s) "
                + curves.summary_line(self.run_dir)
            )

    def save(self, boundary: bool | None = None, draw_curve: bool | None = None) -> dict:
        """Write the checkpoint at the model's step now; returns its ``latest.json`` record.
        ``boundary``: whether the envs are between episodes (default: whether this callback's
        rule says so); the random states are put back afterwards, so saving changes nothing.
        ``draw_curve``: redraw the learning curve (default: if CURVE_REFRESH_S have passed)."""
        if boundary is None:
            boundary = self.episodic and self._episode_ended
        if draw_curve is None:
            draw_curve = time.time() - self.curve_drawn_at >= CURVE_REFRESH_S
        state = rng_state(self.model, boundary)
        try:
            record = self._save_files(state)
        finally:
            set_rng_state(self.model, state)
        if draw_curve:
            self.curve_drawn_at = time.time()
            try:
                curves.plot_learning_curve(self.run_dir)
            except Exception as exc:  # noqa: BLE001  (a plot must never stop training)
                print(f"learning curve not plotted: {exc}", file=sys.stderr)
        return record

    def _save_files(self, state: dict) -> dict:
        self.num_timesteps = steps = int(self.model.num_timesteps)
        record = {"steps": steps, "wall_time_s": self.wall(), "exact": state["boundary"]}
        record["model"] = self._write("", "zip", self.model.save)
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            model: Any = self.model  # an off-policy algorithm: it has a replay buffer
            record["replay_buffer"] = self._write("replay_buffer_", "pkl", model.save_replay_buffer)
        vecnorm = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and vecnorm is not None:
            record["vecnormalize"] = self._write("vecnormalize_", "pkl", vecnorm.save)
        rng_path = runs.checkpoint_files(self.run_dir, steps)["rng"]
        with runs.atomic_path(rng_path) as tmp:  # written last, with the sha256 of the others: integrity
            tmp.write_bytes(pickle.dumps({**state, "record": integrity.stored_record(record, rng_path.parent)}))
        record["rng"] = rng_path.name
        record = integrity.stored_record(record, rng_path.parent)
        runs.write_json(self.run_dir / runs.CHECKPOINTS / runs.LATEST, record)
        runs.prune_checkpoints(self.run_dir, self.keep)
        meta = {"steps": steps, "wall_time_s": record["wall_time_s"]}
        if self.segment is not None:
            runs.update_segment(
                self.run_dir,
                self.segment,
                meta,
                end_step=steps,
                wall_s=time.time() - self.t0,
                checkpoint=record["model"],
            )
        else:
            runs.update_meta(self.run_dir, **meta)
        return record

    def _write(self, checkpoint_type: str, extension: str, save) -> str:
        path = Path(self._checkpoint_path(checkpoint_type, extension))
        with runs.atomic_path(path) as tmp:
            save(tmp)
        return path.name


def load_rng_state(path: str | Path) -> dict:
    """The random states a checkpoint saved (its ``.rng.pkl``)."""
    return pickle.loads(Path(path).read_bytes())
