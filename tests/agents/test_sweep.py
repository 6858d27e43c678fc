"""``cobot7 sweep`` on the local backend: a tiny grid (2 algorithms x 2 seeds x 300 steps) runs on
two workers; a rerun trains nothing; a grown grid trains only its new cells; Ctrl-C, kill -9 of a
worker and kill -9 of the sweep lose nothing (the resumed cells end bit for bit as the cells of
another sweep interrupted elsewhere); bad input is one error line."""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("stable_baselines3")

from cobot7_agents import cell as cellmod  # noqa: E402
from cobot7_agents import locking, runs  # noqa: E402
from cobot7_agents.manifest import CELLS, MANIFEST  # noqa: E402
from cobot7_agents.sweep import SweepInterrupted, run_sweep  # noqa: E402

from .common import REACH  # noqa: E402

COMMON = (f"env: {REACH}\ncontrol: task\ncheckpoint_freq: {{freq}}\nenv_kwargs: {{{{max_episode_steps: 50}}}}\n"
          "hyperparams: {{learning_starts: 100, buffer_size: 2000, batch_size: 32, policy_kwargs.net_arch: [16]}}\n"
          "eval: {{episodes: 2, max_episode_steps: 20}}\n")
TINY = "algo: [sac, td3]\nseed: [0, 1]\nsteps: 300\n" + COMMON.format(freq=100)
LONG = "algo: td3\nseed: [0, 1]\nsteps: 1000\n" + COMMON.format(freq=200)


def _manifest(out) -> dict:
    return json.loads((out / MANIFEST).read_text())


def _sweep(grid, out, workers=2):
    buf = io.StringIO()
    rc = run_sweep(grid, out, workers=workers, stream=buf, live=False)
    return rc, buf.getvalue()


def _snapshot(out) -> dict:
    """Per cell: its meta.json segments and result.json text (what training or evaluating changes)."""
    return {d.name: (runs.read_meta(d)["segments"], (d / cellmod.RESULT).read_text())
            for d in sorted((out / CELLS).iterdir())}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    grid = root / "grid.yaml"
    grid.write_text(TINY)
    rc, text = _sweep(grid, root / "out")
    return grid, root / "out", rc, text


@pytest.mark.slow  # trains a sweep
def test_a_tiny_grid_runs_on_two_local_workers(finished, capsys):
    from cobot7_env.cli import main

    grid, out, rc, text = finished
    m = _manifest(out)
    assert rc == 0 and m["state"] == "finished" and m["counts"] == {"pending": 0, "running": 0, "done": 4, "failed": 0}
    assert m["axes"] == ["algo", "seed"] and m["workers"] == 2 and m["pid"] is None
    assert [(c["params"]["algo"], c["params"]["seed"]) for c in m["cells"]] == [
        ("sac", 0), ("sac", 1), ("td3", 0), ("td3", 1)]
    assert m["invocations"][0]["trained"] == [c["name"] for c in m["cells"]]
    for c in m["cells"]:
        result = cellmod.read_result(out / CELLS / c["name"], c["hash"])
        assert c["name"].endswith(c["hash"][:12]) and c["state"] == "done" and c["steps"] == 300
        assert len(result["final"]["episodes"]) == 2 and [k["steps"] for k in result["checkpoints"]] == [100, 200]
        assert c["summary"]["success"] == result["final"]["mean"]["success"]
    lines = text.splitlines()
    assert lines[0] == f"sweep {out}: 4 cells, 0 done, 4 to run (0 resume from a checkpoint); 2 worker(s)"
    assert sum(line.startswith("started ") for line in lines) == 4
    assert sum(line.startswith("done ") for line in lines) == 4
    assert lines[-1].startswith("sweep: 4/4 done, 0 running, 0 pending, 0 failed; 1200/1200 steps; elapsed")
    assert main(["sweep", "--status", str(out)]) == 0
    status = capsys.readouterr().out.splitlines()
    assert len(status) == 1 + 1 + 4 + 1 and all(line.startswith("done ") for line in status[2:6])


@pytest.mark.slow  # trains a sweep
def test_the_sweep_stores_paths_relative_to_its_directory(finished):
    """No absolute path of this machine in the manifest or a result: the folder can move."""
    grid, out, _, _ = finished
    m = _manifest(out)
    assert "out" not in m and not os.path.isabs(m["grid"])
    assert runs.resolve_path(m["grid"], out).parent == grid.parent and m["grid"].startswith("../")
    for c in m["cells"]:
        text = (out / CELLS / c["name"] / cellmod.RESULT).read_text()
        config_file = json.loads(text)["config"]["config_file"]
        assert not os.path.isabs(config_file) and runs.resolve_path(config_file, out).is_file()
        assert str(out.parent) not in text
    assert str(out.parent) not in (out / MANIFEST).read_text()


@pytest.mark.slow  # trains a sweep
def test_a_rerun_of_a_finished_sweep_trains_nothing(finished):
    grid, out, _, _ = finished
    before = _snapshot(out)
    rc, text = _sweep(grid, out)
    m = _manifest(out)
    assert rc == 0 and m["invocations"][-1]["trained"] == [] and m["invocations"][-1]["status"] == "finished"
    assert _snapshot(out) == before and m["counts"]["done"] == 4
    assert "4 cells, 4 done, 0 to run" in text and "started" not in text


@pytest.mark.slow  # trains a sweep
def test_a_grown_grid_trains_only_the_new_cells(finished):
    grid, out, _, _ = finished
    before = _snapshot(out)
    grown = grid.parent / "grown.yaml"
    grown.write_text(TINY.replace("seed: [0, 1]", "seed: [0, 1, 2]"))
    rc, _ = _sweep(grown, out)
    m = _manifest(out)
    new = [c["name"] for c in m["cells"] if c["params"]["seed"] == 2]
    assert rc == 0 and len(m["cells"]) == 6 and m["counts"]["done"] == 6
    assert m["invocations"][-1]["trained"] == new and len(new) == 2
    after = _snapshot(out)
    assert {k: after[k] for k in before} == before
    rc, _ = _sweep(grid, out)  # the first grid again: the new cells are kept, named outside it
    m = _manifest(out)
    assert rc == 0 and m["outside_grid"] == sorted(new) and m["invocations"][-1]["trained"] == []


# --- separate processes: Ctrl-C, kill -9 of a worker, kill -9 of the sweep ---------------------------
def _cobot7(*args, env=None, **popen):
    """``cobot7 ARGS`` in a subprocess, in ``env`` (default this one's), unbuffered, without COBOT7_TRACEBACK."""
    cmd = [sys.executable, "-c", "import sys; from cobot7_env.cli import main; sys.exit(main())", *args]
    env = {**(os.environ if env is None else env), "PYTHONUNBUFFERED": "1"}
    env.pop("COBOT7_TRACEBACK", None)
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **popen)


def _wait_for(predicate, proc=None, timeout=120.0):
    t0 = time.time()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode} early: {proc.communicate()}")
        if time.time() - t0 > timeout:
            if proc is not None:
                proc.kill()
            raise AssertionError("timed out")
        time.sleep(0.05)


def _cell_dirs(out) -> list:
    try:
        return [out / CELLS / c["name"] for c in _manifest(out)["cells"]]
    except (OSError, ValueError):
        return []


def _ck(cell_dir) -> int:
    ck = runs.latest_checkpoint(cell_dir) if (cell_dir / runs.CHECKPOINTS).is_dir() else None
    return ck["steps"] if ck else 0


def _segments(cell_dir) -> list:
    return [(s["start_step"], s["status"]) for s in runs.read_meta(cell_dir)["segments"]]


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A sweep of LONG stopped by SIGINT once both cells have a checkpoint, then resumed here."""
    root = tmp_path_factory.mktemp("sigint")
    grid, out = root / "grid.yaml", root / "out"
    grid.write_text(LONG)
    proc = _cobot7("sweep", str(grid), "--out", str(out), "--workers", "2")
    _wait_for(lambda: len(_cell_dirs(out)) == 2 and all(_ck(d) >= 200 for d in _cell_dirs(out)), proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    stopped = _manifest(out)
    steps = [_ck(d) for d in _cell_dirs(out)]
    segments = [_segments(d) for d in _cell_dirs(out)]
    rc, _ = _sweep(grid, out)
    return {"grid": grid, "out": out, "rc": proc.returncode, "err": err, "stopped": stopped, "steps": steps,
            "segments": segments, "rerun_rc": rc}


@pytest.mark.slow  # trains a sweep
def test_sigint_stops_every_cell_at_a_checkpoint_and_a_rerun_resumes(interrupted, long_reference):
    grid, out = interrupted["grid"], interrupted["out"]
    assert interrupted["rc"] == 130, interrupted["err"]
    assert interrupted["err"].splitlines()[-1] == (
        f"cobot7 sweep: interrupted; 2 cell(s) to finish (each resumes from its newest checkpoint); "
        f"continue with: cobot7 sweep {grid} --out {out} --workers 2")
    assert "Traceback" not in interrupted["err"]
    stopped = interrupted["stopped"]
    assert stopped["state"] == "interrupted" and [c["state"] for c in stopped["cells"]] == ["pending", "pending"]
    assert all(200 <= s < 1000 for s in interrupted["steps"])
    assert [c["steps"] for c in stopped["cells"]] == interrupted["steps"]
    assert interrupted["segments"] == [[(0, "interrupted")]] * 2  # each took its Ctrl-C checkpoint
    assert interrupted["rerun_rc"] == 0 and _manifest(out)["counts"]["done"] == 2
    for d, steps in zip(_cell_dirs(out), interrupted["steps"]):
        assert _segments(d) == [(0, "interrupted"), (steps, "finished")]
        assert runs.read_meta(d)["steps"] == 1000
        mine, theirs = cellmod.read_result(d), long_reference[d.name]  # as the sweep never interrupted
        assert mine["final"] == theirs["final"] and mine["hash"] == theirs["hash"]


@pytest.mark.slow  # trains a sweep
def test_kill_9_of_a_worker_and_of_the_sweep_lose_nothing(interrupted, tmp_path):
    out = tmp_path / "out"
    proc = _cobot7("sweep", str(interrupted["grid"]), "--out", str(out), "--workers", "2")
    _wait_for(lambda: len(_cell_dirs(out)) == 2 and _ck(_cell_dirs(out)[0]) >= 200, proc)
    first, second = _cell_dirs(out)
    os.kill(_manifest(out)["cells"][0]["pid"], signal.SIGKILL)  # a worker dies: its cell fails, the sweep goes on
    _wait_for(lambda: _manifest(out)["cells"][0]["state"] == "failed", proc)
    assert _manifest(out)["cells"][0]["error"].startswith("worker died (killed by signal SIGKILL; its output is in ")
    assert _manifest(out)["cells"][1]["state"] == "running"
    _wait_for(lambda: _ck(second) >= 400, proc)
    proc.send_signal(signal.SIGKILL)  # the sweep dies: its worker saves a checkpoint and stops by itself
    proc.communicate(timeout=60)
    _wait_for(lambda: not locking.is_locked(second), timeout=60)
    assert _ck(second) < 1000 and _segments(second) == [(0, "interrupted")]
    assert not (second / cellmod.RESULT).exists()
    rc, text = _sweep(interrupted["grid"], out)
    assert rc == 0 and "2 to run (2 resume from a checkpoint)" in text
    m = _manifest(out)
    assert m["counts"]["done"] == 2 and m["invocations"][-1]["trained"] == [first.name, second.name]
    assert [s for s, _ in _segments(first)][1] > 0 and _segments(first)[0][1] == "killed"
    # nothing lost: the same cells as the sweep stopped by Ctrl-C at other steps, bit for bit
    for d in (first, second):
        mine, theirs = (cellmod.read_result(o / CELLS / d.name) for o in (out, interrupted["out"]))
        assert mine["final"] == theirs["final"] and mine["hash"] == theirs["hash"]
        common = {c["steps"] for c in mine["checkpoints"]} & {c["steps"] for c in theirs["checkpoints"]}
        assert common and all(a == b for a in mine["checkpoints"] for b in theirs["checkpoints"]
                              if a["steps"] == b["steps"])


@pytest.mark.slow  # trains a sweep
def test_sigterm_to_the_sweeps_process_group_ends_every_worker_and_loses_nothing(interrupted, tmp_path):
    """What a batch scheduler or ``systemctl stop`` sends: SIGTERM to the whole process group (the
    sweep and its forkserver). Every worker stops at a checkpoint before the sweep exits 143, the
    manifest names the steps on disk, and the resumed cells equal those of the SIGINT sweep."""
    out = tmp_path / "out"
    proc = _cobot7("sweep", str(interrupted["grid"]), "--out", str(out), "--workers", "2", start_new_session=True)
    _wait_for(lambda: len(_cell_dirs(out)) == 2 and all(_ck(d) >= 200 for d in _cell_dirs(out)), proc)
    os.killpg(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.splitlines()[-1].startswith("cobot7 sweep: terminated; 2 cell(s) to finish") and "Traceback" not in err
    cells = _cell_dirs(out)
    assert not any(locking.is_locked(d) for d in cells) and not locking.is_locked(out)  # no worker left
    stopped = _manifest(out)
    assert stopped["state"] == "interrupted" and [c["state"] for c in stopped["cells"]] == ["pending", "pending"]
    assert [c["steps"] for c in stopped["cells"]] == [_ck(d) for d in cells] and all(_ck(d) < 1000 for d in cells)
    assert [_segments(d) for d in cells] == [[(0, "interrupted")]] * 2
    assert _sweep(interrupted["grid"], out)[0] == 0
    for d in cells:
        mine, theirs = (cellmod.read_result(o / CELLS / d.name) for o in (out, interrupted["out"]))
        assert mine["final"] == theirs["final"] and mine["hash"] == theirs["hash"]


# --- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, message", [
    (["sweep"], "expected GRID.yaml and --out DIR (or --status DIR)"),
    (["sweep", "{grid}"], "expected GRID.yaml and --out DIR (or --status DIR)"),
    (["sweep", "{grid}", "--out", "{out}", "--workers", "0"],
     "--workers: expected a number of worker processes >= 1, got 0"),
    (["sweep", "{grid}", "--out", "{out}", "--address", "127.0.0.1:6379"],
     "--address 127.0.0.1:6379: only with --backend ray (the address of a Ray cluster)"),
    (["sweep", "{bad}", "--out", "{out}"],
     "{bad}: 'algos' (= ['sac', 'td3']): not a grid key; expected one of algo, env,"),
    (["sweep", "{cell}", "--out", "{out}"], "{cell}: cell algo=sac seed=0: 'gama': not a sac hyperparameter"),
    (["sweep", "{none}", "--out", "{out}"], "GRID {none}: no such grid file"),
    (["sweep", "--status", "{out}"], "--status {out}: no manifest.json there (not a cobot7 sweep directory)"),
    (["sweep", "{grid}", "--status", "{out}"], "--status {out}: expected no GRID.yaml or --out with it"),
    (["sweep", "{grid}", "--out", "{locked}"], "--out {locked}: is being trained by another process (pid "),
])
def test_bad_input_is_one_error_line_and_writes_nothing(tmp_path, capsys, monkeypatch, argv, message):
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    paths = {"grid": tmp_path / "grid.yaml", "bad": tmp_path / "bad.yaml", "cell": tmp_path / "cell.yaml",
             "none": tmp_path / "none.yaml", "out": tmp_path / "out", "locked": tmp_path / "locked"}
    paths["grid"].write_text(TINY)
    paths["bad"].write_text(TINY.replace("algo:", "algos:"))
    paths["cell"].write_text(TINY.replace("batch_size", "gama"))
    paths["locked"].mkdir()
    with locking.RunLock(paths["locked"]):  # another sweep holds that directory
        assert main([a.format(**paths) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 sweep: error: {message.format(**paths)}"), err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not paths["out"].exists() and sorted(p.name for p in paths["locked"].iterdir()) == [".lock"]

