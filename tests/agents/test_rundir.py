"""cobot7_agents.rundir: the options checked before anything is written, and the run directory a
new or resumed run gets (its config.yaml and meta.json, locked)."""
from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_env.errors import Cobot7ValueError  # noqa: E402

from cobot7_agents import locking, runs  # noqa: E402
from cobot7_agents.rundir import TrainOptions, prepare_run_dir  # noqa: E402
from cobot7_agents.train import train  # noqa: E402

from .common import LINE, REACH  # noqa: E402


@pytest.mark.parametrize("options, match", [
    ({"algo": "bc"}, "--algo: expected one of sac, td3, ppo, tqc, crossq, got 'bc'"),
    ({"env_id": "cobot7/Nope-v0"}, "--env: expected a cobot7 env ID"),
    ({"steps": 0}, "--steps: expected a number of env steps > 0, got 0"),
    ({"checkpoint_freq": -1}, "--checkpoint-freq: expected"),
    ({"algo": "ppo", "init_actor": "x.zip"}, "--init-actor: expected --algo sac or td3"),
    ({"hyperparams": {"gama": 0.9}}, "'gama': not a sac hyperparameter"),
    ({"env_kwargs": {"foo": 1}}, "'foo': not an env kwarg of cobot7/TrackLine-v0"),
])
def test_train_rejects_bad_options_before_writing(tmp_path, options, match):
    out = tmp_path / "a" / "run"
    with pytest.raises(Cobot7ValueError, match=match):
        train(**{"algo": "sac", "env_id": LINE, "steps": 10, "out": out, "log": lambda *_: None, **options})
    assert list(tmp_path.iterdir()) == []


def test_train_missing_init_actor_names_the_file(tmp_path):
    missing = tmp_path / "nope" / "model.zip"
    with pytest.raises(FileNotFoundError) as err:
        train("sac", LINE, steps=10, out=tmp_path / "run", init_actor=missing)
    assert err.value.filename == str(missing) and str(err.value).startswith(f"--init-actor {missing}: ")
    assert not (tmp_path / "run").exists()


def test_prepare_run_dir_writes_config_and_meta_of_the_options(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default run directory is relative: runs/<algo>_<task>_...
    opts = TrainOptions("td3", REACH, steps=77, seed=3, mismatch=True, hyperparams={"gamma": 0.9})
    cfg, run_dir, fresh, lock, created = prepare_run_dir(opts)
    assert created and locking.is_locked(run_dir)
    lock.release()
    assert not locking.is_locked(run_dir)
    assert run_dir == runs.default_run_dir("td3", REACH, "task", 3, True) == tmp_path.joinpath(
        "runs", "td3_reach_task_mismatch_s3").relative_to(tmp_path)
    assert fresh == run_dir.parent  # the topmost directory it made: runs/
    assert runs.read_yaml(run_dir / "config.yaml") == cfg
    assert cfg["n_timesteps"] == 77 and cfg["gamma"] == 0.9 and cfg["seed"] == 3
    assert cfg["env_kwargs"]["payload_mass"] == 2.0
    meta = runs.read_meta(run_dir)
    assert meta["target_steps"] == 77 and meta["steps"] == 0 and not meta["finished"] and meta["segments"] == []
    # --resume without --out finds the same default directory, and its config.yaml wins
    cfg2, run_dir2, fresh2, lock2, created2 = prepare_run_dir(TrainOptions("td3", REACH, seed=3, mismatch=True,
                                                                            resume=True))
    lock2.release()
    assert not created2
    assert run_dir2 == run_dir and fresh2 is None and cfg2["gamma"] == 0.9 and cfg2["n_timesteps"] == 77


def test_randomize_draws_the_plant_per_reset_is_named_and_kept_on_resume(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    opts = TrainOptions("sac", LINE, control="residual", steps=50, mismatch=True, randomize=True)
    cfg, run_dir, _, lock, _ = prepare_run_dir(opts)
    lock.release()
    assert run_dir.name == "sac_trackline_residual_mismatch_rand_s0" and cfg["randomize"] is True
    assert cfg["env_kwargs"]["randomize"]["torque_delay_ticks"] == [0, 2]
    fixed = TrainOptions("sac", LINE, control="residual", steps=50, out=str(tmp_path / "fixed"))
    cfg2, fixed_dir, _, lock2, _ = prepare_run_dir(fixed)
    lock2.release()
    assert "randomize" not in cfg2 and "randomize" not in cfg2["env_kwargs"]
    with pytest.raises(Cobot7ValueError, match="--randomize: the run trains on a fixed plant"):
        prepare_run_dir(TrainOptions("sac", LINE, out=str(fixed_dir), resume=True, randomize=True))
    # the user's own keys win over the preset's, the preset's others stay
    own = TrainOptions("sac", LINE, steps=50, randomize=True, out=str(tmp_path / "own"),
                       env_kwargs={"randomize": {"payload_mass": [0.0, 1.0], "nominal_probability": 0.25}})
    cfg3, _, _, lock3, _ = prepare_run_dir(own)
    lock3.release()
    from cobot7_agents.config import RANDOMIZE
    assert cfg3["env_kwargs"]["randomize"] == {**{k: list(v) for k, v in RANDOMIZE.items()},
                                               "payload_mass": [0.0, 1.0], "nominal_probability": 0.25}
    # without --randomize a randomize of one's own is the whole of it
    alone = TrainOptions("sac", LINE, steps=50, out=str(tmp_path / "alone"),
                         env_kwargs={"randomize": {"payload_mass": [0.0, 1.0]}})
    cfg4, _, _, lock4, _ = prepare_run_dir(alone)
    lock4.release()
    assert cfg4["env_kwargs"]["randomize"] == {"payload_mass": [0.0, 1.0]} and "randomize" not in cfg4
