"""cobot7_env.atomic: a write either replaces the whole file or leaves the old one (or none)."""
from __future__ import annotations

from pathlib import Path

import pytest

from cobot7_env import atomic


def test_atomic_path_leaves_no_partial_file(tmp_path):
    target = tmp_path / "model.zip"
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_atomic_path_keeps_the_suffix_and_replaces_on_success(tmp_path):
    target = tmp_path / "sub" / "model.zip"
    with atomic.atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp.name.endswith(".zip") and tmp != target
        tmp.write_bytes(b"whole")
        assert not target.exists()  # nothing at the target until the block succeeds
    assert target.read_bytes() == b"whole" and [p.name for p in target.parent.iterdir()] == ["model.zip"]


def test_write_text_replaces_the_file(tmp_path):
    target = tmp_path / "config.yaml"
    assert atomic.write_text(target, "a: 1\n") == target
    assert atomic.write_text(target, "a: 2\n") == target
    assert target.read_text() == "a: 2\n" and list(tmp_path.iterdir()) == [target]


def test_write_text_interrupted_leaves_the_old_file_intact(tmp_path, monkeypatch):
    target = tmp_path / "meta.json"
    atomic.write_text(target, '{"steps": 1}\n')
    # a text that cannot be encoded: the write fails, and the target keeps its old content
    with pytest.raises(UnicodeEncodeError):
        atomic.write_text(target, '{"steps": 2, "note": "\udcff"}\n')
    assert target.read_text() == '{"steps": 1}\n' and list(tmp_path.iterdir()) == [target]

    # a kill (KeyboardInterrupt) after half the bytes are written: the same
    def half_then_interrupt(self, text, encoding=None, errors=None, newline=None):
        with open(self, "w", encoding=encoding) as fh:
            fh.write(text[: len(text) // 2])
        raise KeyboardInterrupt

    monkeypatch.setattr(Path, "write_text", half_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        atomic.write_text(target, '{"steps": 3}\n')
    monkeypatch.undo()
    assert target.read_text() == '{"steps": 1}\n' and list(tmp_path.iterdir()) == [target]


# --- file modes: the umask's, as open(path, "w") gives (issue 12, item 7) --------------------------

@pytest.fixture
def umask():
    """Set the process umask for one test (``umask(0o077)``), restored afterwards."""
    import os

    old = os.umask(0o022)
    os.umask(old)
    yield lambda mask: os.umask(mask)
    os.umask(old)


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_have_the_umasks_mode(tmp_path, umask, mask, mode):
    umask(mask)
    text = atomic.write_text(tmp_path / "summary.json", "{}\n")
    with atomic.atomic_path(tmp_path / "model.zip") as tmp:
        assert tmp.stat().st_mode & 0o777 == mode  # already, for writers that open it
        tmp.write_bytes(b"zip")
    with atomic.atomic_path(tmp_path / "replaced.npy") as tmp:
        tmp.unlink()  # a writer that removes and recreates the file
        tmp.write_bytes(b"npy")
    for path in (text, tmp_path / "model.zip", tmp_path / "replaced.npy"):
        assert path.stat().st_mode & 0o777 == mode, path.name


def test_the_umask_is_left_alone(tmp_path, umask, monkeypatch):
    """atomic never changes the (process-global) umask, not even for a moment: it lets the
    kernel apply it (os.open with 0o666)."""
    import os

    umask(0o027)
    calls = []
    real = os.umask
    monkeypatch.setattr(os, "umask", lambda mask: calls.append(mask) or real(mask))
    atomic.write_text(tmp_path / "a.txt", "a")
    assert calls == [] and (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
