"""cobot7_agents.engines: the engines of ``cobot7 bench --engines``, their checks and columns."""
from __future__ import annotations

import argparse
import sys

import pytest

from cobot7_env.errors import Cobot7ValueError, MissingExtraError

from cobot7_agents import engines

from .common import REACH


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
