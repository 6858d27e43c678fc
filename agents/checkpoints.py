"""The checkpoints of a training run: SB3's ``CheckpointCallback`` with the run directory's file
names (:func:`cobot7_agents.runs.checkpoint_files`), atomic writes, ``latest.json`` and the
newest ``keep`` kept.

SB3's callback saves in ``_on_step`` every ``save_freq`` calls; this one saves between rollouts,
once per ``save_freq`` env steps: there the model has trained on everything it collected and an
off-policy buffer holds every transition so far (in ``_on_step`` the current one is not stored
yet), so a checkpoint resumes without a gap or a repeat.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from stable_baselines3.common.callbacks import CheckpointCallback

from . import runs


class RunCheckpointCallback(CheckpointCallback):
    """Checkpoints (model, replay buffer of an off-policy model, VecNormalize statistics) into
    ``<run_dir>/checkpoints``, then ``latest.json``, ``meta.json`` and the learning curve.

    Args:
        run_dir: the run directory.  freq: env steps between checkpoints.
        wall_before: training wall time of the run's earlier segments, s.
        log: where the one line per checkpoint goes.  keep: checkpoints kept (the newest).
    """

    #: SB3's checkpoint types -> the keys of :func:`cobot7_agents.runs.checkpoint_files`.
    KINDS = {"": "model", "replay_buffer_": "replay_buffer", "vecnormalize_": "vecnormalize"}

    def __init__(self, run_dir: str | Path, freq: int, wall_before: float = 0.0, log=print, keep: int = 2):
        super().__init__(save_freq=int(freq), save_path=str(Path(run_dir) / runs.CHECKPOINTS),
                         name_prefix=runs.CHECKPOINT_PREFIX.rstrip("_"), save_replay_buffer=True,
                         save_vecnormalize=True)
        self.run_dir, self.wall_before, self.log, self.keep = Path(run_dir), float(wall_before), log, int(keep)
        self.t0 = time.time()
        self.start_steps = 0
        self.next_at = None

    def _checkpoint_path(self, checkpoint_type: str = "", extension: str = "") -> str:
        return str(runs.checkpoint_files(self.run_dir, self.num_timesteps)[self.KINDS[checkpoint_type]])

    def _next_checkpoint(self, steps: int) -> int:
        return (steps // self.save_freq + 1) * self.save_freq

    def wall(self) -> float:
        """Training wall time of the run so far (earlier segments included), s."""
        return self.wall_before + time.time() - self.t0

    def _on_training_start(self) -> None:
        self.t0 = time.time()
        self.start_steps = self.model.num_timesteps
        self.next_at = self._next_checkpoint(self.model.num_timesteps)

    def _on_step(self) -> bool:
        return True  # checkpoints are taken in _on_rollout_start (module docstring)

    def _on_rollout_start(self) -> None:
        if self.model.num_timesteps >= self.next_at:
            self.save()
            self.next_at = self._next_checkpoint(self.model.num_timesteps)
            fps = (self.model.num_timesteps - self.start_steps) / max(1e-9, time.time() - self.t0)
            self.log(f"checkpoint at {self.model.num_timesteps} steps ({fps:.0f} steps/s) "
                     + runs.summary_line(self.run_dir))

    def save(self) -> dict:
        """Write the checkpoint at the model's step now; returns its ``latest.json`` record."""
        self.num_timesteps = steps = int(self.model.num_timesteps)
        record = {"steps": steps, "wall_time_s": self.wall()}
        record["model"] = self._write("", "zip", self.model.save)
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            record["replay_buffer"] = self._write("replay_buffer_", "pkl", self.model.save_replay_buffer)
        vecnorm = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and vecnorm is not None:
            record["vecnormalize"] = self._write("vecnormalize_", "pkl", vecnorm.save)
        runs.write_json(self.run_dir / runs.CHECKPOINTS / runs.LATEST, record)
        runs.prune_checkpoints(self.run_dir, self.keep)
        runs.update_meta(self.run_dir, steps=steps, wall_time_s=record["wall_time_s"])
        try:
            runs.plot_learning_curve(self.run_dir)
        except Exception as exc:  # a plot must never stop training
            print(f"learning curve not plotted: {exc}", file=sys.stderr)
        return record

    def _write(self, checkpoint_type: str, extension: str, save) -> str:
        path = Path(self._checkpoint_path(checkpoint_type, extension))
        with runs.atomic_path(path) as tmp:
            save(tmp)
        return path.name
