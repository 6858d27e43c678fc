"""cobot7_agents.checkpoints: SB3's CheckpointCallback with the run directory's names, taken
between rollouts, atomically, with latest.json written last."""
from __future__ import annotations

import json

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import runs  # noqa: E402
from cobot7_agents.checkpoints import RunCheckpointCallback  # noqa: E402

from .common import LINE  # noqa: E402


def test_checkpoint_callback_is_sb3s_with_the_run_directory_names(tmp_path):
    from stable_baselines3.common.callbacks import CheckpointCallback

    cb = RunCheckpointCallback(tmp_path, 400)
    assert isinstance(cb, CheckpointCallback) and cb.save_freq == 400
    assert cb.save_replay_buffer and cb.save_vecnormalize
    cb.num_timesteps = 800
    files = runs.checkpoint_files(tmp_path, 800)
    assert cb._checkpoint_path(extension="zip") == str(files["model"]) == str(tmp_path / "checkpoints" / "step_800.zip")
    assert cb._checkpoint_path("replay_buffer_", "pkl") == str(files["replay_buffer"])
    assert cb._checkpoint_path("vecnormalize_", "pkl") == str(files["vecnormalize"])


@pytest.mark.slow  # trains
def test_checkpoints_between_rollouts_with_every_file(tmp_path, monkeypatch):
    """PPO with VecNormalize: a checkpoint at each rollout boundary past a multiple of the frequency;
    the learning curve is redrawn at a stop's checkpoint, and at others once CURVE_REFRESH_S passed."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from cobot7_agents import checkpoints, curves
    from cobot7_agents.vecenv import build_vec_env

    drawn = []  # the newest checkpoint's steps at each drawing
    monkeypatch.setattr(curves, "plot_learning_curve",
                        lambda run_dir: drawn.append(runs.latest_checkpoint(run_dir)["steps"]))

    cfg = {"env_id": LINE, "n_envs": 1, "env_kwargs": {"control": "residual", "max_episode_steps": 20}}
    env = VecNormalize(build_vec_env(cfg, tmp_path))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    lines = []
    cb = RunCheckpointCallback(tmp_path, 100, wall_before=10.0, log=lines.append)
    model.learn(256, callback=cb)
    # rollouts start at 0, 64, 128 and 192 steps: the first past 100 is 128; 200 is passed at 256,
    # the end of the last rollout, where no rollout starts
    assert runs.checkpoint_steps(tmp_path) == [128]
    record = json.loads((tmp_path / "checkpoints" / "latest.json").read_text())
    assert record["steps"] == 128 and record["wall_time_s"] >= 10.0
    assert record["model"] == "step_128.zip" and record["vecnormalize"] == "step_128.vecnormalize.pkl"
    assert "replay_buffer" not in record  # on-policy: no buffer
    assert len(lines) == 1 and lines[0].startswith("checkpoint at 128 steps")
    assert runs.read_meta(tmp_path)["steps"] == 128
    assert drawn == []  # the run took less than CURVE_REFRESH_S
    cb.save()  # the end-of-run checkpoint; the newest two are kept
    assert runs.checkpoint_steps(tmp_path) == [128, 256]
    assert runs.latest_checkpoint(tmp_path)["steps"] == 256
    assert drawn == []
    cb.save(draw_curve=True)  # as a Ctrl-C's checkpoint: drawn after the checkpoint's files
    monkeypatch.setattr(checkpoints, "CURVE_REFRESH_S", 0.0)
    cb.save()
    assert drawn == [256, 256] and cb.curve_drawn_at >= cb.t0
    assert not [p for p in (tmp_path / "checkpoints").iterdir() if ".tmp" in p.name]  # no temporary left
    env.close()
