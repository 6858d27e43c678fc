"""cobot7_agents.cli: the subcommands it registers, and bad input as one error line with exit 2."""
from __future__ import annotations

import argparse
import os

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
    (["bench", "--runs", "OUT/taken", "--out", "OUT/b"], "cobot7 bench: error: --runs OUT/taken: no run could be benched"),
    (["bench", "--runs", "OUT", "--episodes", "0"], "cobot7 bench: error: --episodes: expected a number of episodes > 0, got 0"),
    (["bench", "--runs", "OUT", "--engines", "pybullet", "moon"],
     "cobot7 bench: error: --engines: expected some of pybullet, mujoco, ideal, got 'moon'"),
    (["train", "--algo", "sac", "--env", LINE, "--steps", "0"], "cobot7 train: error: --steps: expected a number of env steps > 0, got 0"),
    (["train", "--algo", "sac", "--env", LINE, "--steps", "-5"], "cobot7 train: error: --steps: expected a number of env steps > 0, got -5"),
    (["train", "--algo", "sac", "--env", LINE, "--checkpoint-freq", "0"], "cobot7 train: error: --checkpoint-freq: expected"),
    (["train", "--algo", "sac", "--env", LINE, "--checkpoint-freq", "-100"], "cobot7 train: error: --checkpoint-freq: expected"),
    (["train", "--algo", "sac", "--env", LINE, "--hyperparams", "bogus_key=1"], "cobot7 train: error: 'bogus_key': not a sac hyperparameter"),
    (["bc", "--env", LINE, "--episodes", "0"], "cobot7 bc: error: --episodes: expected a number of episodes > 0 (an integer), got 0"),
    (["bc", "--env", LINE, "--epochs", "-1"], "cobot7 bc: error: --epochs: expected a number of epochs > 0 (an integer), got -1"),
    (["bc", "--env", LINE, "--noise-std", "-0.1"], "cobot7 bc: error: --noise-std: expected a standard deviation >= 0"),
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


@pytest.mark.parametrize("command, defaults", [
    ("bench", ["(default: runs)", "(default: results/bench_agents)", "(default: 20)", "(default: 1000)",
               "(default: ['nominal', 'mismatch'])"]),
    ("train", ["(default: 0)", "(default: the config's)", "(default: False)"]),
    ("bc", ["(default: 0)", "(default: the config's)"]),
    ("sweep", ["(default: 1 locally, the Ray cluster's CPUs)", "(default: local)"]),
])
def test_cli_help_shows_every_default(capsys, command, defaults):
    from cobot7_agents.cli import add_commands

    parser = argparse.ArgumentParser(prog="cobot7")
    add_commands(parser.add_subparsers(dest="command"))
    with pytest.raises(SystemExit):
        parser.parse_args([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for default in defaults:
        assert default in text, default
    assert "(default: None)" not in text


def test_cli_registers_without_the_rl_extra(tmp_path):
    """Without torch and stable-baselines3, ``cobot7 --help`` and ``cobot7 train --help`` work (nothing
    optional is imported to register the commands); running one fails on the missing module only
    (cobot7_env.cli turns that into the pip line), before anything is written."""
    script = f"""
import sys
for name in ("torch", "stable_baselines3"):
    sys.modules[name] = None  # import name -> ModuleNotFoundError
from cobot7_env.cli.app import build_parser, main
for argv in (["--help"], ["train", "--help"], ["bc", "--help"], ["bench", "--help"], ["sweep", "--help"]):
    try:
        build_parser().parse_args(argv)
    except SystemExit as exc:
        assert exc.code == 0, argv
for argv in (["train", "--algo", "sac", "--env", "{LINE}", "--steps", "10", "--out", "{tmp_path}/run"],
             ["bc", "--env", "{LINE}", "--out", "{tmp_path}/bc"], ["bench", "--runs", "{tmp_path}"]):
    print("rc", main(argv))
"""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert [line for line in proc.stdout.splitlines() if line.startswith("rc")] == ["rc 2"] * 3
    errors = proc.stderr.strip().splitlines()
    for cmd, line in zip(("train", "bc", "bench"), errors[-3:]):
        assert line.startswith(f"cobot7 {cmd}: error: needs the rl extra") and "pip install 'cobot7-env[rl]'" in line
    assert list(tmp_path.iterdir()) == []


def _unshare_works() -> str | None:
    import shutil
    import subprocess

    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return "no unshare or mount"
    if os.geteuid() != 0:
        return "not root (a read-only bind mount needs it; as a user, permission bits would do)"
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount --bind -o ro / /mnt 2>/dev/null || "
                            "mount --bind -o ro /tmp /tmp"], capture_output=True)
    return None if probe.returncode == 0 else f"unshare -m with a bind mount failed: {probe.stderr!r}"


@pytest.mark.slow  # the trained runs
def test_cli_read_only_out_is_one_line_for_every_command(trained, tmp_path):
    """Root ignores permission bits: the --out folder is made read-only by a read-only bind mount
    in a private mount namespace (``unshare -m``)."""
    import subprocess
    import sys

    why = _unshare_works()
    if why:
        pytest.skip(why)
    root, dirs = trained
    ro = tmp_path / "ro"
    (ro / "old").mkdir(parents=True)
    script = f"""
import sys
from cobot7_env.cli import main
for argv in (["train", "--algo", "sac", "--env", "{LINE}", "--steps", "10", "--out", "{ro}/run"],
             ["train", "--algo", "sac", "--env", "{LINE}", "--steps", "10", "--out", "{ro}/old"],
             ["bc", "--env", "{LINE}", "--episodes", "1", "--out", "{ro}/bc"],
             ["bench", "--runs", "{root}", "--episodes", "1", "--plants", "nominal", "--out", "{ro}/bench"]):
    print("rc", main(argv), file=sys.stderr)
"""
    env = {k: v for k, v in os.environ.items() if k != "COBOT7_TRACEBACK"}
    proc = subprocess.run(["unshare", "-m", "sh", "-c", f'mount --bind -o ro "{ro}" "{ro}" && exec "$0" -c "$1"',
                           sys.executable, script], capture_output=True, text=True, timeout=300, env=env)
    lines = proc.stderr.splitlines()
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    assert lines == [
        f"cobot7 train: error: --out {ro}/run: cannot write there (Read-only file system)", "rc 2",
        f"cobot7 train: error: --out {ro}/old: cannot write there (Read-only file system)", "rc 2",
        f"cobot7 bc: error: --out {ro}/bc: cannot write there (Read-only file system)", "rc 2",
        f"cobot7 bench: error: --out {ro}/bench: cannot write there (Read-only file system)", "rc 2"], proc.stderr
    assert sorted(p.name for p in ro.iterdir()) == ["old"]
