"""cobot7_agents.locking: the run's OS lock and the writability check of --out."""
from __future__ import annotations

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
