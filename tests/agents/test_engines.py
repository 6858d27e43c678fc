"""cobot7_agents.engines: the engines of ``cobot7 bench --engines``, their checks and columns; a run
trained across engines (``cobot7 train --engines``): its config, its envs, its training."""
from __future__ import annotations

import argparse
import sys

import pytest

from cobot7_env.errors import Cobot7ValueError, MissingExtraError

from cobot7_agents import engines

from .common import LINE, REACH


def test_check_engines_keeps_order_drops_duplicates_and_names_bad_values():
    assert engines.check_engines(("ideal", "pybullet", "ideal")) == ("ideal", "pybullet")
    assert engines.check_engines("mujoco") == ("mujoco",)
    with pytest.raises(Cobot7ValueError, match=r"^--engines: expected some of pybullet, mujoco, ideal, got 'moon'$"):
        engines.check_engines(("pybullet", "moon"))
    with pytest.raises(Cobot7ValueError, match="got none"):
        engines.check_engines(())


def test_missing_mujoco_extra_is_the_one_line_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco -> ModuleNotFoundError
    with pytest.raises(MissingExtraError, match=r"needs the mujoco extra .*pip install 'cobot7-env\[mujoco\]'"):
        engines.check_engines(("pybullet", "mujoco"))
    assert engines.check_engines(("pybullet", "ideal")) == ("pybullet", "ideal")
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    assert main(["bench", "--runs", str(tmp_path), "--out", str(tmp_path / "out"), "--engines", "mujoco"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cobot7 bench: error: needs the mujoco extra (mujoco is not installed)")
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_columns_appear_after_plant_only_beyond_pybullet():
    cols = ("policy", "plant", "success_rate")
    assert engines.with_columns(cols, False) == cols
    assert engines.with_columns(cols, True) == ("policy", "plant", "engine", "train_engine", "success_rate")
    on_mujoco = {"cfg": {"env_id": REACH, "env_kwargs": {"plant": "mujoco"}}}
    default = {"cfg": {"env_id": REACH, "env_kwargs": {"control": "task"}}}
    assert [engines.train_engine(r) for r in (on_mujoco, default, None)] == ["mujoco", "pybullet", "-"]
    assert not engines.shows_engines(("pybullet",), [default])
    assert engines.shows_engines(("pybullet",), [on_mujoco])  # a run trained elsewhere is named
    assert engines.shows_engines(("pybullet", "ideal"), [])
    assert engines.described(None) == {} and list(engines.described(("ideal",))["engines"]) == ["ideal"]


def test_bench_help_names_the_engines(capsys):
    from cobot7_agents.cli import add_commands

    parser = argparse.ArgumentParser(prog="cobot7")
    add_commands(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["bench"]).engines == ["pybullet"]
    assert parser.parse_args(["bench", "--engines", "mujoco", "ideal"]).engines == ["mujoco", "ideal"]
    with pytest.raises(SystemExit):
        parser.parse_args(["bench", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in engines.ENGINES) and "(default: pybullet alone" in text


def test_the_engines_are_the_plant_registry_s_that_offer_the_bench(monkeypatch):
    from cobot7_env.plants import base

    # The built-ins' descriptions, word for word as bench.json and the committed tables hold them.
    assert engines.ENGINES == {
        "pybullet": "PyBullet (the envs' default plant; the shipped configs train on it)",
        "mujoco": "MuJoCo, generated from the same model file (the mujoco extra)",
        "ideal": "the model's own dynamics eq. (20), RK4 in C"}
    with pytest.raises(Cobot7ValueError, match=r"^--engines: expected some of pybullet, mujoco, ideal, got 'fmu'$"):
        engines.check_engines(("fmu",))  # registered, but not offered by the bench
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))
    base.register_plant("slow", "cobot7_env.plants.ideal:IdealPlant", description="the ideal plant, slower",
                        note="a copy of ideal")
    base.register_plant("needs_ray", "cobot7_env.plants.ideal:IdealPlant", extra="ray", module="no_such_ray")
    assert engines.check_engines(("slow", "pybullet")) == ("slow", "pybullet")
    assert engines.ENGINES["slow"] == "the ideal plant, slower"
    assert engines.described(("slow",)) == {"engines": {"slow": "the ideal plant, slower"}}
    assert "; slow = the ideal plant, slower; 'trained on'" in engines.note(("ideal", "slow"))
    assert ", slow (a copy of ideal), needs_ray (the ray extra); beyond pybullet" in engines.HELP
    with pytest.raises(MissingExtraError, match=r"^needs the ray extra \(no_such_ray is not installed\)"):
        engines.check_engines(("needs_ray",))  # its record's extra, checked as mujoco's is


# --- training across engines --------------------------------------------------------------------
def _config(algo="sac", env=LINE, engines=("pybullet", "ideal"), **options):
    pytest.importorskip("stable_baselines3")
    from cobot7_agents.rundir import TrainOptions, new_config

    return new_config(TrainOptions(algo, env, steps=300, engines=engines, **options))


def test_across_engines_one_env_each_and_the_update_to_data_ratio_kept():
    cfg = _config()
    assert cfg["engines"] == ["pybullet", "ideal"] and cfg["n_envs"] == 2
    assert cfg["gradient_steps"] == 2  # the config's 1 per env step of 1 env: 1 per transition still
    assert _config(hyperparams={"gradient_steps": 1})["gradient_steps"] == 1  # the user's value stays
    assert _config(hyperparams={"gradient_steps": -1})["gradient_steps"] == -1
    ppo = _config("ppo", engines=("pybullet", "ideal", "mujoco", "fmu"))  # its config's n_envs: 4
    assert ppo["n_envs"] == 4 and ppo["n_steps"] == _config("ppo", engines=None)["n_steps"]
    assert "engines" not in _config(engines=None)


@pytest.mark.parametrize("engines, options, message", [
    (("pybullet", "moon"), {}, "--engines: expected engines of pybullet, mujoco, ideal, fmu, got 'moon'"),
    (("ideal", "ideal"), {}, "--engines: 'ideal' twice in ['ideal', 'ideal']; expected each engine once"),
    ((), {}, "--engines: expected one or more engines"),
    (("pybullet", "ideal", "mujoco"), {"algo": "ppo"},
     "n_envs = 4 is not a multiple of the 3 engines; expected n_envs = 3, 6, ... (or 1: one env per engine)"),
    (("pybullet", "ideal"), {"env_kwargs": {"plant": "mujoco"}},
     "the env kwarg plant='mujoco' would run every env on one engine"),
])
def test_bad_engines_are_one_error_naming_the_value(engines, options, message):
    with pytest.raises(Cobot7ValueError) as err:
        _config(engines=engines, **options)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_each_rank_runs_its_engine_and_the_run_dir_names_them(tmp_path):
    from cobot7_agents import runs
    from cobot7_agents.vecenv import build_vec_env

    cfg = _config(engines=("ideal", "mujoco"))
    cfg["n_envs"] = 4  # two envs per engine
    venv = build_vec_env(cfg, tmp_path)
    try:
        assert [e.unwrapped.robot.plant_name for e in venv.envs] == ["ideal", "mujoco", "ideal", "mujoco"]
    finally:
        venv.close()
    assert sorted(p.name for p in (tmp_path / runs.MONITOR_DIR).iterdir()) == [f"{r}.monitor.csv" for r in range(4)]
    assert runs.default_run_dir("sac", LINE, "residual", 0, True, engines=("ideal", "mujoco")).name == \
        "sac_trackline_residual_mismatch_ideal-mujoco_s0"
    assert engines.train_engine({"cfg": cfg}) == "ideal+mujoco"


@pytest.mark.slow  # trains
def test_a_run_across_engines_trains_resumes_and_says_its_engines(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    from cobot7_agents import runs

    monkeypatch.chdir(tmp_path)  # the default run directory
    args = ["train", "--algo", "sac", "--env", LINE, "--control", "residual", "--engines", "ideal", "mujoco",
            "--no-progress", "--checkpoint-freq", "100", "--env-kwargs", "max_episode_steps=20",
            "--hyperparams", "learning_starts=40", "buffer_size=1000", "batch_size=16", "policy_kwargs.net_arch=[8]"]
    assert main([*args, "--steps", "200"]) == 0
    run = tmp_path / "runs" / "sac_trackline_residual_ideal-mujoco_s0"
    cfg = runs.read_yaml(run / runs.CONFIG)
    assert cfg["engines"] == ["ideal", "mujoco"] and cfg["n_envs"] == 2 and cfg["gradient_steps"] == 2
    assert runs.read_meta(run)["steps"] == 200 and (run / "model.zip").is_file()
    assert all((run / runs.MONITOR_DIR / f"{r}.monitor.csv").stat().st_size > 0 for r in range(2))
    assert main([*args, "--steps", "300", "--resume", "--out", str(run)]) == 0
    assert runs.read_meta(run)["steps"] == 300
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    capsys.readouterr()
    assert main(["train", "--algo", "sac", "--env", LINE, "--out", str(run), "--resume", "--engines", "ideal"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 train: error: --resume --out {run} --engines ideal: the run trains on ideal mujoco")
