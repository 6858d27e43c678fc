"""cobot7_agents.cli: the subcommands it registers, and bad input as one error line with exit 2."""
from __future__ import annotations

import argparse

import pytest

from .common import LINE, REACH


def test_cli_registers_train_bc_bench():
    from cobot7_agents.cli import add_commands

    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["train", "--algo", "sac", "--env", REACH, "--steps", "10", "--resume",
                              "--tensorboard", "--hyperparams", "gamma=0.9"])
    assert args.algo == "sac" and args.steps == 10 and args.resume and args.tensorboard
    assert parser.parse_args(["bench", "--out", "x", "--episodes", "3"]).episodes == 3
    assert parser.parse_args(["bc", "--env", LINE, "--epochs", "4"]).epochs == 4


def test_cli_bad_input_is_one_line_error(tmp_path, capsys, monkeypatch):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    missing = tmp_path / "nope" / "model.zip"
    out = tmp_path / "run"
    assert main(["train", "--algo", "sac", "--env", LINE, "--steps", "10", "--out", str(out),
                 "--init-actor", str(missing), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cobot7 train: error: --init-actor") and str(missing) in err
    assert "Traceback" not in err and not out.exists()
    assert main(["train", "--algo", "sac", "--env", LINE, "--hyperparams", "gamma"]) == 2
    assert "expected key=value, got 'gamma'" in capsys.readouterr().err


@pytest.mark.parametrize("argv, start", [
    (["train", "--algo", "sac", "--env", "cobot7/Nope-v0"], "cobot7 train: error: --env: expected a cobot7 env ID"),
    (["train", "--algo", "sac", "--env", LINE, "--env-kwargs", "foo=1"], "cobot7 train: error: 'foo': not an env kwarg"),
    (["train", "--algo", "sac", "--env", LINE, "--hyperparams", "policy_kwargs.features_extractor_class=Nope"],
     "cobot7 train: error: unknown features_extractor_class 'Nope'"),
    (["train", "--algo", "sac", "--env", LINE, "--config", "OUT/none.yaml"], "cobot7 train: error: --config OUT/none.yaml: "),
    (["train", "--algo", "sac", "--env", LINE, "--out", "OUT/taken"], "cobot7 train: error: --out OUT/taken: already holds a run"),
    (["bc", "--env", LINE, "--data", "OUT/none.npz"], "cobot7 bc: error: --data OUT/none.npz: no such file"),
    (["bc", "--env", LINE, "--hyperparams", "epoch=3"], "cobot7 bc: error: 'epoch': not a bc config key"),
    (["bench", "--runs", "OUT/none"], "cobot7 bench: error: --runs OUT/none: no such directory"),
])
def test_cli_every_bad_input_is_one_line(tmp_path, capsys, monkeypatch, argv, start):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "OUT" / "taken").mkdir(parents=True)
    (tmp_path / "OUT" / "taken" / "config.yaml").write_text("algo: sac\n")
    assert main([a.replace("OUT", str(tmp_path / "OUT")) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(start.replace("OUT", str(tmp_path / "OUT"))), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["OUT"]  # nothing written (no runs/ either)
