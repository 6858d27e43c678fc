"""cobot7_agents.train: every algorithm's train/save/load/evaluate round trip, resume from a
checkpoint, and what a run stopped before its first checkpoint leaves.

Round trips, not learning claims: the budgets are ~1k steps on short episodes. The learning results
are in docs/AGENTS.md.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import ALGOS, bench, curves, runs  # noqa: E402
from cobot7_agents.train import train  # noqa: E402

from .common import LINE, SHORT, TINY, run_record  # noqa: E402


@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.slow  # trains
def test_train_round_trip_saves_loads_evaluates(trained, algo):
    _, dirs = trained
    run_dir = dirs[algo]
    for name in ("model.zip", "config.yaml", "meta.json", "learning_curve.png"):
        assert (run_dir / name).is_file(), name
    assert curves.monitor_files(run_dir)
    meta = json.loads((run_dir / "meta.json").read_text())
    cfg = runs.read_yaml(run_dir / "config.yaml")
    env_id, control, steps, _ = TINY[algo]
    assert meta["finished"] and meta["steps"] == steps
    assert meta["cobot7_env_version"] and meta["git_commit"]
    assert cfg["algo"] == algo and cfg["env_id"] == env_id and cfg["env_kwargs"]["control"] == control
    assert (run_dir / "vecnormalize.pkl").exists() == bool(cfg["normalize"])
    latest = runs.latest_checkpoint(run_dir)
    assert latest is not None and latest["model"].is_file() and latest["steps"] <= steps
    if algo != "ppo":
        assert latest["replay_buffer"].is_file()
    predict = bench.load_agent(run_record(run_dir))
    m = bench.evaluate(env_id, bench.interface_kwargs(cfg["env_kwargs"]), lambda env: predict, 1, 0,
                       max_episode_steps=20)
    assert m["episodes"] == 1 and math.isfinite(m["pos_err_mean_m"]) and math.isfinite(m["return_mean"])


class _Interrupt(Exception):
    pass


def _interrupt_at(steps: int):
    from stable_baselines3.common.callbacks import BaseCallback

    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= steps:
                raise _Interrupt
            return True

    return Stop()


@pytest.mark.slow  # trains
def test_train_resume_continues_from_checkpoint(tmp_path):
    out = tmp_path / "sac_resume"
    kwargs = dict(control="residual", steps=600, seed=1, out=out, progress_bar=False,
                  hyperparams={"learning_starts": 100, "buffer_size": 2000, "policy_kwargs": {"net_arch": [32, 32]}},
                  env_kwargs={"max_episode_steps": SHORT}, checkpoint_freq=200, log=lambda *_: None)
    with pytest.raises(_Interrupt):
        train("sac", LINE, callbacks=[_interrupt_at(500)], **kwargs)
    latest = runs.latest_checkpoint(out)
    assert 400 <= latest["steps"] < 500 and latest["vecnormalize"].is_file()  # the first episode end after 400
    assert not (out / "model.zip").exists()
    with pytest.raises(FileExistsError) as occupied:
        train("sac", LINE, **kwargs)  # no silent restart over an existing run
    assert occupied.value.filename == str(out) and str(occupied.value).startswith(f"--out {out}: ")
    with pytest.raises(Cobot7ValueError, match="expected a td3 run on"):
        train("td3", LINE, resume=True, **kwargs)
    train("sac", LINE, resume=True, **kwargs)
    meta = json.loads((out / "meta.json").read_text())
    assert meta["finished"] and meta["steps"] == 600
    assert [(s["start_step"], s["end_step"], s["status"]) for s in meta["segments"]] == [
        (0, 500, "failed"), (latest["steps"], 600, "finished")]
    # the learning curve holds no episode twice: the replayed stretch after the checkpoint was cut
    steps, _, _ = curves.load_curve(out)
    assert steps[-1] <= 600 and np.all(np.diff(steps) > 0)
    from stable_baselines3 import SAC

    model = SAC.load(str(out / "model.zip"), device="cpu")
    assert model.num_timesteps == 600
    model.load_replay_buffer(str(latest["replay_buffer"]))
    assert model.replay_buffer.size() == latest["steps"]  # the buffer came back with the checkpoint
    # a finished run saved a last checkpoint: --resume with a larger budget extends it exactly
    train("sac", LINE, resume=True, **{**kwargs, "steps": 700})
    meta = json.loads((out / "meta.json").read_text())
    assert meta["segments"][-1]["start_step"] == 600 and meta["steps"] == 700 and meta["finished"]
    # the checkpoint files keep their names (and only the newest two are kept)
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [
        "latest.json", "step_600.replay.pkl", "step_600.rng.pkl", "step_600.vecnormalize.pkl", "step_600.zip",
        "step_700.replay.pkl", "step_700.rng.pkl", "step_700.vecnormalize.pkl", "step_700.zip"]


@pytest.mark.slow  # trains
def test_a_run_that_fails_before_its_first_checkpoint_leaves_nothing(tmp_path):
    from .common import train_tiny

    with pytest.raises(_Interrupt):
        train_tiny("sac", tmp_path / "new" / "run", callbacks=[_interrupt_at(30)])
    assert not (tmp_path / "new").exists()
    mine = tmp_path / "mine"  # a directory the user made: only the run's own files go
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(_Interrupt):
        train_tiny("sac", mine, callbacks=[_interrupt_at(30)])
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]


@pytest.mark.slow  # trains
def test_resume_without_a_checkpoint_says_so(tmp_path):
    out = tmp_path / "run"
    kwargs = dict(control="residual", steps=40, seed=0, out=out, progress_bar=False, checkpoint_freq=1000,
                  hyperparams={"learning_starts": 1000, "buffer_size": 100}, env_kwargs={"max_episode_steps": 20})
    log = []
    train("sac", LINE, resume=True, log=log.append, **kwargs)  # nothing there yet: a new run, said so
    assert log[0] == f"--resume: {out} holds no run yet; starting a new one"
    # as if killed before its first checkpoint (with latest.json alone gone, the resume is from the
    # checkpoint, complete by its record: issue 23)
    for p in (out / "checkpoints").iterdir():
        p.unlink()
    (out / "model.zip").unlink()
    log.clear()
    train("sac", LINE, resume=True, log=log.append, **kwargs)
    assert f"--resume: {out} has no checkpoint yet; training from step 0" in log
    assert [s["status"] for s in runs.read_meta(out)["segments"]] == ["finished", "finished"]


@pytest.mark.slow  # trains
def test_a_full_disk_under_sb3s_own_writers_names_the_run_directory(tmp_path):
    """A write of SB3's own (the monitor's CSV, the progress logger) that fails with ENOSPC names no
    file: the error names the run directory and what is wrong, and the run keeps its checkpoint."""
    import errno

    from stable_baselines3.common.callbacks import BaseCallback

    from cobot7_env.errors import UnwritablePathError

    class FullDisk(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 250:
                raise OSError(errno.ENOSPC, "No space left on device")  # as a write() raises it
            return True

    out = tmp_path / "run"
    with pytest.raises(UnwritablePathError) as exc:
        train("td3", LINE, control="residual", steps=1000, seed=0, out=out, progress_bar=False,
              hyperparams={"learning_starts": 50, "buffer_size": 2000, "batch_size": 32,
                           "policy_kwargs": {"net_arch": [16]}},
              env_kwargs={"max_episode_steps": SHORT}, checkpoint_freq=100, log=lambda *_: None,
              callbacks=[FullDisk()])
    assert str(exc.value) == f"--out {out}: cannot write there (No space left on device)"
    assert exc.value.errno == errno.ENOSPC and runs.latest_checkpoint(out)["steps"] >= 200


@pytest.mark.slow  # trains
def test_a_run_leaves_no_logger_folder_in_the_temporary_directory(tmp_path, monkeypatch):
    """SB3 gives a learn() without tensorboard a logger whose folder it makes in the temporary
    directory (``SB3-<time>``, empty): one left behind per run, unless train sets its own. (torch
    keeps one cache folder there per user, ``torchinductor_<user>``: not ours.)"""
    import tempfile

    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    train("td3", LINE, control="residual", steps=40, seed=0, out=tmp_path / "run", progress_bar=False,
          hyperparams={"learning_starts": 1000, "buffer_size": 100}, env_kwargs={"max_episode_steps": 20},
          log=lambda *_: None)
    assert [p.name for p in scratch.iterdir() if not p.name.startswith("torchinductor_")] == []
