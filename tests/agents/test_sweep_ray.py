"""``cobot7 sweep --backend ray`` against real Ray clusters (a head started with ``ray start`` in a
subprocess, and the local cluster the sweep starts itself), each with a temporary HOME (Ray's
token file) and nothing else of this machine: every listening socket of the cluster is on
127.0.0.1; a grid through the head gives the local backend's results bit for bit, though a
worker killed mid-cell is retried by Ray and kill -9 of the sweep ends its tasks
before a rerun resumes them; a rerun of the finished grid trains nothing; Ctrl-C stops every cell
at a checkpoint and a rerun resumes; bad input is one error line."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("ray")

from cobot7_agents import cell as cellmod  # noqa: E402
from cobot7_agents import locking, runs  # noqa: E402
from cobot7_agents.manifest import CELLS  # noqa: E402
from cobot7_agents.sweep_ray import LOOPBACK_ENV  # noqa: E402

from .test_sweep import LONG, TINY, _cell_dirs, _ck, _cobot7, _manifest, _segments, _sweep, _wait_for  # noqa: E402

RAY = str(Path(sys.executable).with_name("ray"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pids_with_home(home: Path) -> list[int]:
    """The processes whose environment has HOME=home: the cluster's (they inherit it)."""
    needle = f"HOME={home}".encode() + b"\0"
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if needle in Path(f"/proc/{entry}/environ").read_bytes():
                    out.append(int(entry))
            except OSError:
                pass
    return out


def _listening(pids: list[int]) -> list[tuple[int, str]]:
    """(pid, local address) of every listening TCP socket of ``pids`` (/proc/net/tcp{,6})."""
    inodes = {}
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                link = os.readlink(f"/proc/{pid}/fd/{fd}")
                if link.startswith("socket:["):
                    inodes[link[8:-1]] = pid
        except OSError:
            pass
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # LISTEN
                hexaddr, port = f[1].split(":")
                raw = bytes.fromhex(hexaddr)
                words = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))  # per-word little endian
                ip = socket.inet_ntop(socket.AF_INET if len(raw) == 4 else socket.AF_INET6, words)
                out.append((inodes[f[9]], f"{ip}:{int(port, 16)}"))
    return out


def _loopback(addr: str) -> bool:
    ip = addr.rsplit(":", 1)[0]
    return ip in ("127.0.0.1", "::1", "::ffff:127.0.0.1")


def _stop(home: Path) -> None:
    # a raylet outlives its SIGTERM by seconds (it drains its workers): 2 s of grace, then SIGKILL
    for sig, grace in ((signal.SIGTERM, 2), (signal.SIGKILL, 10)):
        for pid in _pids_with_home(home):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        t0 = time.time()
        while _pids_with_home(home) and time.time() - t0 < grace:
            time.sleep(0.1)


def _env(home: Path) -> dict:
    return {**os.environ, "HOME": str(home), LOOPBACK_ENV: "0"}


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    """A Ray head of 2 CPUs on 127.0.0.1, started as a user would (``ray start --head``)."""
    home = tmp_path_factory.mktemp("rayhome")
    port = _free_port()
    env = _env(home)
    subprocess.run([RAY, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
                    "--disable-usage-stats", "--object-store-memory=100000000"],
                   env=env, check=True, capture_output=True, text=True, timeout=120)
    try:
        yield {"address": f"127.0.0.1:{port}", "home": home, "env": env}
    finally:
        _stop(home)


def _results(out) -> dict:
    return {d.name: cellmod.read_result(d) for d in sorted((out / CELLS).iterdir())}


def _same(a: dict, b: dict) -> bool:
    """The same final model and evaluation, and the same evaluation at every checkpoint both have
    (an interrupted cell has more: those of its interruptions)."""
    theirs = {c["steps"]: c for c in b["checkpoints"]}
    common = [c for c in a["checkpoints"] if c["steps"] in theirs]
    return a["hash"] == b["hash"] and a["final"] == b["final"] and bool(common) and \
        all(c == theirs[c["steps"]] for c in common)


@pytest.mark.slow  # a Ray cluster
def test_the_head_listens_on_loopback_only(head):
    sockets = _listening(_pids_with_home(head["home"]))
    assert len(sockets) >= 3, sockets  # the GCS, the raylet's two servers, ...
    assert all(_loopback(addr) for _, addr in sockets), sockets
    assert any(addr.endswith(":" + head["address"].rsplit(":", 1)[1]) for _, addr in sockets)


@pytest.mark.slow  # a Ray cluster
def test_through_the_head_a_killed_worker_is_retried_kill_9_ends_the_tasks_and_the_results_are_the_local_ones(
        head, long_reference, tmp_path):
    """One sweep of LONG through the head, interrupted twice. A worker killed mid-cell is retried by
    Ray from its checkpoint (said in one line, recorded in the manifest). Then kill -9 of the sweep
    while that retry trains: the driver's death ends its job, Ray stops the cells' workers (their
    newest checkpoints stay), nothing is left running or locked, and the next sweep resumes every
    unfinished cell. Every cell ends as the local backend's cells never interrupted, and a rerun
    trains nothing (and joins no cluster: nothing to run)."""
    grid, out = tmp_path / "grid.yaml", tmp_path / "ray"
    grid.write_text(LONG)
    args = ("sweep", str(grid), "--out", str(out), "--backend", "ray", "--address", head["address"])
    proc = _cobot7(*args, env=head["env"])

    def mid_cell():
        dirs = _cell_dirs(out)
        return dirs and _ck(dirs[0]) >= 200 and _manifest(out)["cells"][0].get("pid")

    _wait_for(mid_cell, proc, timeout=300)
    m = _manifest(out)
    assert m["backend"] == "ray" and m["workers"] == 2 and m["invocations"][-1]["address"] == head["address"]
    victim, killed_at = _manifest(out)["cells"][0]["pid"], _ck(_cell_dirs(out)[0])
    os.kill(victim, signal.SIGKILL)
    first = _cell_dirs(out)[0]

    def retry_trains():  # the retry's own first checkpoint, recorded in the manifest
        cell = _manifest(out)["cells"][0]
        return cell.get("retried") == [victim] and _ck(first) > killed_at and \
            runs.read_meta(first)["segments"][-1]["end_step"] == _ck(first)

    _wait_for(retry_trains, proc, timeout=300)
    running = [d for d in _cell_dirs(out) if not (d / cellmod.RESULT).exists()]
    proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert f"2 cells, 0 done, 2 to run (0 resume from a checkpoint); 2 worker(s) on the Ray cluster at " \
           f"{head['address']}" in err
    m = _manifest(out)
    assert m["cells"][0]["retried"] == [victim] and "retried" not in m["cells"][1]
    assert f"retrying {m['cells'][0]['name']}: its worker (pid {victim}) died; attempt 2 of 4 resumes from " \
           "its checkpoint" in err
    _wait_for(lambda: not any(locking.is_locked(d) for d in _cell_dirs(out)), timeout=60)
    assert first in running
    steps = {d: _ck(d) for d in running}
    # the other cell may have trained to its end (not yet evaluated) while the retry started: on a
    # quiet machine its 1000 steps take about as long as Ray's restart of the killed worker
    assert 200 <= steps[first] < 1000 and all(200 <= s <= 1000 for s in steps.values()), steps
    proc = _cobot7(*args, env=head["env"])
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0 and f"{len(running)} to run ({len(running)} resume from a checkpoint)" in err, err
    # the first segment "killed" (SIGKILL) or "failed" (Ray's SIGTERM), then the retry's, then the rerun's
    (s0, e0), (s1, e1), (s2, e2) = _segments(first)
    assert (s0, e0, e2) == (0, "killed", "finished") and s1 >= 200 and e1 in ("killed", "failed") and s2 == steps[first]
    for d in (d for d in running[1:] if steps[d] < 1000):
        (start, ended), resumed = _segments(d)
        assert start == 0 and ended in ("killed", "failed") and resumed == (steps[d], "finished")
    assert all(runs.read_meta(d)["steps"] == 1000 for d in _cell_dirs(out))
    mine = _results(out)  # the same as the local backend's cells, never interrupted
    assert list(mine) == list(long_reference) and all(_same(mine[k], long_reference[k]) for k in mine)
    proc = _cobot7(*args, env=head["env"])
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and "2 cells, 2 done, 0 to run" in err and "started" not in err
    assert _manifest(out)["invocations"][-1]["trained"] == []


@pytest.mark.slow  # a Ray cluster
def test_a_sweep_starts_its_own_loopback_cluster_and_ctrl_c_stops_at_checkpoints(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    grid, out = tmp_path / "grid.yaml", tmp_path / "out"
    grid.write_text(LONG)
    env = _env(home)
    env.pop(LOOPBACK_ENV)  # the sweep sets it itself for the cluster it starts
    try:
        proc = _cobot7("sweep", str(grid), "--out", str(out), "--backend", "ray", "--workers", "2", env=env)
        _wait_for(lambda: len(_cell_dirs(out)) == 2 and all(_ck(d) >= 200 for d in _cell_dirs(out)), proc,
                  timeout=300)
        sockets = _listening(_pids_with_home(home))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=300)
    finally:
        _stop(home)
    assert len(sockets) >= 3 and all(_loopback(addr) for _, addr in sockets), sockets
    assert proc.returncode == 130, err
    assert err.splitlines()[-1] == (f"cobot7 sweep: interrupted; 2 cell(s) to finish (each resumes from its newest "
                                    f"checkpoint); continue with: cobot7 sweep {grid} --out {out} --backend ray "
                                    "--workers 2")
    assert "Traceback" not in err
    stopped = _manifest(out)
    steps = [_ck(d) for d in _cell_dirs(out)]
    assert stopped["state"] == "interrupted" and [c["state"] for c in stopped["cells"]] == ["pending", "pending"]
    assert all(200 <= s < 1000 for s in steps) and [c["steps"] for c in stopped["cells"]] == steps
    assert [_segments(d) for d in _cell_dirs(out)] == [[(0, "interrupted")]] * 2
    rc, text = _sweep(grid, out)  # resumed on the local backend: a cell's directory is the same either way
    assert rc == 0 and "2 to run (2 resume from a checkpoint)" in text
    for d, s in zip(_cell_dirs(out), steps):
        assert _segments(d) == [(0, "interrupted"), (s, "finished")]


@pytest.mark.parametrize("argv, message", [
    (["--backend", "ray", "--address", "localhost"],
     "--address localhost: expected HOST:PORT of a Ray cluster's head (as `ray start --head` prints it"),
    (["--backend", "ray", "--address", "127.0.0.1:{port}"],
     "--address 127.0.0.1:{port}: no Ray cluster answers there (Connection refused); start one with "
     "`ray start --head`"),
])
def test_bad_ray_options_are_one_error_line_and_write_nothing(tmp_path, capsys, monkeypatch, argv, message):
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    port = _free_port()  # nothing listens there
    grid, out = tmp_path / "grid.yaml", tmp_path / "out"
    grid.write_text(TINY)
    t0 = time.time()
    assert main(["sweep", str(grid), "--out", str(out)] + [a.format(port=port) for a in argv]) == 2
    assert time.time() - t0 < 30  # refused at once, not after Ray's minutes of retries
    err = capsys.readouterr().err
    assert err.startswith(f"cobot7 sweep: error: {message.format(port=port)}") and err.count("\n") == 1, err
    assert not out.exists()


def test_without_the_ray_extra_it_is_one_line_naming_the_pip_command(tmp_path, capsys, monkeypatch):
    from cobot7_env.cli import main

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ModuleNotFoundError
    grid, out = tmp_path / "grid.yaml", tmp_path / "out"
    grid.write_text(TINY)
    assert main(["sweep", str(grid), "--out", str(out), "--backend", "ray"]) == 2
    err = capsys.readouterr().err
    assert err == ("cobot7 sweep: error: needs the ray extra (ray is not installed): "
                   "pip install 'cobot7-env[ray]'\n"), err
    assert not out.exists()
