"""cobot7_agents.locking: the run's OS lock and the writability check of --out."""
from __future__ import annotations

import subprocess
import sys

import pytest

from cobot7_agents import locking


def test_run_lock_is_exclusive_and_released(tmp_path):
    from cobot7_agents import runs

    lock = locking.RunLock(tmp_path)
    assert locking.is_locked(tmp_path)
    assert (tmp_path / ".lock").read_text().strip() == str(__import__("os").getpid())
    with pytest.raises(FileExistsError, match=f"--out {tmp_path}: is being trained by another process"):
        locking.RunLock(tmp_path)  # another open file description: flock refuses it as it would another process
    lock.release()
    assert not locking.is_locked(tmp_path)
    with locking.RunLock(tmp_path):
        assert locking.is_locked(tmp_path)
    assert not locking.is_locked(tmp_path)


def test_check_writable_names_the_option(tmp_path):
    from cobot7_agents import runs

    assert locking.check_writable("--out", tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert list((tmp_path / "a" / "b").iterdir()) == []
    (tmp_path / "file").write_text("")
    with pytest.raises(PermissionError) as err:
        locking.check_writable("--out", tmp_path / "file" / "x")
    assert err.value.filename == str(tmp_path / "file" / "x")
    assert str(err.value).startswith(f"--out {tmp_path / 'file' / 'x'}: cannot write there (")


# --- without fcntl (Windows): the msvcrt path ----------------------------------------------------

# A child with fcntl hidden from locking.py, as on Windows. This is Linux, so it has no msvcrt: the
# child gets one whose locking() is flock on the descriptor (the real fcntl, taken before it is
# hidden), which has msvcrt.locking's semantics here: a non-blocking exclusive lock per open
# handle, allowed on a read-only one, refused while another handle holds it (OSError), dropped
# when the process dies. (os.lockf would not do: it needs a writable descriptor and its locks
# belong to the process, not the handle.)
WITHOUT_FCNTL = """
import os, sys, types
import fcntl as real_fcntl
sys.modules["fcntl"] = None
import cobot7_agents.runs  # what locking imports, before the stand-in (subprocess takes it for Windows)
msvcrt = types.ModuleType("msvcrt")
msvcrt.LK_UNLCK, msvcrt.LK_NBLCK = 0, 2
msvcrt.locking = lambda fd, mode, n: real_fcntl.flock(
    fd, real_fcntl.LOCK_EX | real_fcntl.LOCK_NB if mode == msvcrt.LK_NBLCK else real_fcntl.LOCK_UN)
sys.modules["msvcrt"] = msvcrt if {with_msvcrt} else None
from cobot7_agents import locking
del sys.modules["msvcrt"]
assert locking.fcntl is None and locking.msvcrt is (msvcrt if {with_msvcrt} else None)
run_dir = sys.argv[1]
"""


def _child(code: str, run_dir, with_msvcrt: bool = True, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", WITHOUT_FCNTL.format(with_msvcrt=with_msvcrt) + code,
                             str(run_dir)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _result(proc: subprocess.Popen) -> str:
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    return out.strip()


TRY = """
try:
    lock = locking.RunLock(run_dir)
    print("took", locking.is_locked(run_dir), open(os.path.join(run_dir, ".lock")).read().strip() == str(os.getpid()))
except FileExistsError as exc:
    print("refused", locking.is_locked(run_dir), exc)
"""


def test_without_fcntl_the_lock_excludes_a_second_process_until_the_holder_is_killed(tmp_path):
    holder = _child("lock = locking.RunLock(run_dir)\nprint('held', flush=True)\nsys.stdin.read()\n",
                    tmp_path, stdin=subprocess.PIPE)
    try:
        assert holder.stdout.readline().strip() == "held"
        second = _result(_child(TRY, tmp_path))
        assert second == (f"refused True --out {tmp_path}: is being trained by another process "
                          f"(pid {holder.pid}); wait for it to end or stop it (Ctrl-C) first")
    finally:
        holder.kill()  # SIGKILL: no Python cleanup, only the OS releases the lock
        holder.wait(timeout=60)
    assert _result(_child(TRY, tmp_path)) == "took True True"
    assert _result(_child("print(locking.is_locked(run_dir))", tmp_path)) == "False"


def test_without_fcntl_or_msvcrt_the_lock_says_so(tmp_path):
    out = _result(_child("try:\n    locking.RunLock(run_dir)\nexcept Exception as exc:\n"
                         "    print(type(exc).__name__, exc)\n", tmp_path, with_msvcrt=False))
    assert out == ("Cobot7Error cannot lock a run directory: this platform has neither fcntl (POSIX) "
                   "nor msvcrt (Windows)")
