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


# --- issue 23, item 2: OS errors and corrupt input files are one line, exit 2 --------------------

def _zip(path, members: dict, cut: float = 1.0):
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    return path


def _grid(tmp_path, text: bytes):
    path = tmp_path / "grid.yaml"
    path.write_bytes(b"algo: sac\nenv: " + REACH.encode() + b"\ncontrol: task\nsteps: 30\n" + text)
    return path


#: The agents' commands that write, their --out (OUT: the faulty folder) and the file a full disk
#: names first (None: it writes first after a benchmark's episodes, which benchmarks/fuzz_edges.py runs).
AGENT_WRITERS = {
    "train": (["train", "--algo", "sac", "--env", LINE, "--steps", "10", "--out", "OUT/run", "--no-progress"],
              "--out OUT/run", "--out OUT/run/.lock"),
    "bc": (["bc", "--env", LINE, "--episodes", "1", "--out", "OUT/bc"], "--out OUT/bc", "OUT/bc/config.yaml"),
    "bench": (["bench", "--runs", "RUNS", "--episodes", "1", "--plants", "nominal", "--expert-env", LINE, "--out",
               "OUT/b"], "--out OUT/b", None),
    "sweep": (["sweep", "GRID", "--out", "OUT/sw"], "--out OUT/sw", "--out OUT/sw/.lock"),
}


@pytest.mark.parametrize("fault", ["ENOSPC", "EROFS", "EACCES"])
@pytest.mark.parametrize("command", list(AGENT_WRITERS))
def test_cli_an_os_error_is_one_line_naming_the_file(tmp_path, capsys, monkeypatch, command, fault):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    from ..faults import FAULTS, inject, leftovers, reason

    argv, named, named_when_full = AGENT_WRITERS[command]
    named = named_when_full if fault == "ENOSPC" else named
    if named is None:
        pytest.skip("a full disk shows after the benchmark's episodes: benchmarks/fuzz_edges.py runs it")
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "runs").mkdir()
    given = {"GRID": str(_grid(tmp_path, b"seed: 0\n")), "RUNS": str(tmp_path / "runs")}
    inject(monkeypatch, out, FAULTS[fault])
    assert main([given.get(a, a.replace("OUT", str(out))) for a in argv]) == 2
    monkeypatch.undo()
    err = capsys.readouterr().err
    assert err == f"cobot7 {command}: error: {named.replace('OUT', str(out))}: cannot write there ({reason(FAULTS[fault])})\n"
    assert leftovers(out) == []  # nothing half-written (an empty folder a probe made may stay)


@pytest.mark.parametrize("command", list(AGENT_WRITERS))
def test_cli_a_fifo_as_out_is_refused_and_kept(tmp_path, capsys, monkeypatch, command):
    pytest.importorskip("stable_baselines3")
    import stat

    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    argv = AGENT_WRITERS[command][0]
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "runs").mkdir()
    given = {"GRID": str(_grid(tmp_path, b"seed: 0\n")), "RUNS": str(tmp_path / "runs")}
    argv = [given.get(a, a) for a in argv]
    argv[argv.index("--out") + 1] = str(tmp_path / "fifo")
    assert main(argv) == 2
    assert capsys.readouterr().err == f"cobot7 {command}: error: --out {tmp_path / 'fifo'}: cannot write there (File exists)\n"
    assert stat.S_ISFIFO(os.lstat(tmp_path / "fifo").st_mode)


_MODEL = {"data": "{}", "policy.pth": b"\0" * 2048}


@pytest.mark.parametrize("make, what", [
    (lambda p: p.write_bytes(b"not a zip at all"), "not a readable model.zip (BadZipFile: File is not a zip file)"),
    (lambda p: _zip(p, _MODEL, cut=0.6), "not a readable model.zip (BadZipFile: File is not a zip file)"),
    (lambda p: _zip(p, {"modelDescription.xml": "<x/>"}), "not a model.zip of stable-baselines3 (no data, policy.pth in it)"),
    (lambda p: _zip(p, {**_MODEL, "data": "{trunc"}), "not a readable model.zip (JSONDecodeError: Expecting property name"),
    (lambda p: p.write_bytes(b""), "not a readable model.zip (BadZipFile: File is not a zip file)"),
])
def test_cli_a_corrupt_init_actor_is_one_line_before_any_work(tmp_path, capsys, monkeypatch, make, what):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    bad = tmp_path / "model.zip"
    make(bad)
    assert main(["train", "--algo", "sac", "--env", LINE, "--steps", "10", "--out", str(tmp_path / "run"),
                 "--init-actor", str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 train: error: --init-actor {bad}: {what}") and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.zip"]  # no run directory


def _npz(path, cut: float = 1.0, **arrays):
    import numpy as np

    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])


@pytest.mark.parametrize("make, what", [
    (lambda p: p.write_bytes(b"garbage"), "not a readable .npz (ValueError: "),
    (lambda p: _npz(p, 0.5, observations=[[1.0] * 8] * 50, actions=[[0.0] * 7] * 50, episode_starts=[True] * 50),
     "not a readable .npz (BadZipFile: "),
    (lambda p: _npz(p, observations=[[1.0]], actions=[[0.0]], episode_starts=[object()]), "not a readable .npz (ValueError: "),
    (lambda p: _npz(p, observations=[[1.0]]), "expected an expert recording (record_expert_episodes); missing actions"),
])
def test_cli_a_corrupt_data_file_is_one_line(tmp_path, capsys, monkeypatch, make, what):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    bad = tmp_path / "data.npz"
    make(bad)
    assert main(["bc", "--env", LINE, "--data", str(bad), "--out", str(tmp_path / "bc")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 bc: error: --data {bad}: {what}") and err.count("\n") == 1, err


@pytest.mark.parametrize("text, what", [
    (b"seed: &s [0, *s]\n", "found a recursive alias"),
    (b"seed: [0, 1]\nname: \xc3\x28\n", "invalid continuation byte"),
    (b"seed: 0\nsteps: 40\n", "found key 'steps' twice"),
    (b"seed: 0\nhyperparams: {gamma: .nan}\n", "found '.nan' (NaN): expected a number"),
])
def test_cli_a_corrupt_grid_is_one_line_naming_it(tmp_path, capsys, monkeypatch, text, what):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    grid = _grid(tmp_path, text)
    assert main(["sweep", str(grid), "--out", str(tmp_path / "sw")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 sweep: error: {grid}: expected YAML") and what in err and err.count("\n") == 1, err
    assert not (tmp_path / "sw").exists()


@pytest.mark.parametrize("text, what", [
    (b'{"cells": [{"name": "a"', "expected JSON, got JSONDecodeError"),
    (b"\xff\xfe{}", "expected JSON, got JSONDecodeError"),
    (b"[]", "expected an object with a list of cells, got list"),
    (b'{"grid": "g.yaml"}', "expected an object with a list of cells, got ['grid']"),
    (b'{"cells": [{"name": "a", "hash": "h", "state": "done", "params": {}}]}', "cells[0].target: expected int, got None"),
    (b'{"cells": [{"name": "a", "hash": "h", "state": "lost", "target": 1, "params": {}}]}',
     "cells[0].state: expected one of pending, running, done, failed, got 'lost'"),
])
def test_cli_a_corrupt_manifest_is_one_line_naming_it(tmp_path, capsys, monkeypatch, text, what):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    (tmp_path / "manifest.json").write_bytes(text)
    assert main(["sweep", "--status", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 sweep: error: {tmp_path / 'manifest.json'}: not a sweep manifest ({what}"), err
    assert err.count("\n") == 1


@pytest.mark.parametrize("text, what", [
    (b"algo: sac\nenv_id: [cobot7/Reach", "config.yaml: expected YAML, got while parsing a flow sequence"),
    (b"\x89PNG\r\n\x1a\n\0\0", "config.yaml: expected YAML, got unacceptable character"),
    (b"algo: sac\nenv_id: x\nalgo: td3\n", "config.yaml: expected YAML, got while constructing a mapping"),
])
def test_cli_a_corrupt_run_config_is_one_line_naming_it(tmp_path, capsys, monkeypatch, text, what):
    pytest.importorskip("stable_baselines3")
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_bytes(text)
    assert main(["train", "--algo", "sac", "--env", LINE, "--out", str(run), "--resume", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 train: error: --out {run}: {what}") and err.count("\n") == 1, err
    assert (run / "config.yaml").read_bytes() == text
