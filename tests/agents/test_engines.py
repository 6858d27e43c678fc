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
