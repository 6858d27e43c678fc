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


# --- what a write may replace: regular files only; symlinks are followed (issue 23, item 1) -----

import errno  # noqa: E402
import os  # noqa: E402
import socket  # noqa: E402
import stat  # noqa: E402

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from cobot7_env.errors import UnwritablePathError  # noqa: E402

from .faults import FAULTS, inject, reason  # noqa: E402


def _fifo(path):
    os.mkfifo(path)


def _socket(path):
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(path))
    s.close()  # the socket file stays


def _device(path):
    try:
        os.mknod(path, 0o600 | stat.S_IFCHR, os.makedev(1, 3))  # a /dev/null of its own
    except PermissionError:
        pytest.skip("os.mknod of a character device needs root (CAP_MKNOD)")


def _folder(path):
    path.mkdir()


#: The nodes a write must refuse, by the words the error uses.
NODES = {"a FIFO (named pipe)": _fifo, "a socket": _socket, "a character device": _device, "a directory": _folder}


def _write(how: str, path):
    if how == "write_text":
        return atomic.write_text(path, "new")
    with atomic.atomic_path(path) as tmp:
        tmp.write_bytes(b"new")
    return path


@pytest.mark.parametrize("how", ["write_text", "atomic_path"])
@pytest.mark.parametrize("kind", list(NODES))
@pytest.mark.parametrize("via_link", [False, True], ids=["node", "symlink-to-node"])
def test_a_node_that_is_not_a_regular_file_is_refused_and_kept(tmp_path, kind, how, via_link):
    node = tmp_path / "node"
    NODES[kind](node)
    given_path = node
    if via_link:
        given_path = tmp_path / "link"
        given_path.symlink_to(node)
    before = os.lstat(node)
    with pytest.raises(UnwritablePathError) as info:
        _write(how, given_path)
    link = f"links to {node}, " if via_link else ""
    assert str(info.value) == f"{given_path}: {link}{kind}, not a regular file (nothing written)"
    after = os.lstat(node)
    assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)  # the same node, untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({"node", given_path.name})  # no temporary file
    assert info.value.errno == (errno.EISDIR if kind == "a directory" else errno.EINVAL)


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    real = tmp_path / "data" / "real.txt"
    real.parent.mkdir()
    real.write_text("old")
    link = tmp_path / "link.txt"
    link.symlink_to(Path("data") / "real.txt")  # relative, as a user makes them
    chain = tmp_path / "chain.txt"
    chain.symlink_to(link)
    assert atomic.write_text(link, "one") == link
    assert os.readlink(link) == str(Path("data") / "real.txt") and real.read_text() == "one"
    assert atomic.write_text(chain, "two") == chain
    assert os.readlink(chain) == str(link) and real.read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["chain.txt", "data", "link.txt"]
    assert [p.name for p in real.parent.iterdir()] == ["real.txt"]  # written in the target's folder


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "out.urdf"
    link.symlink_to(tmp_path / "elsewhere" / "arm.urdf")
    atomic.write_text(link, "<robot/>")
    assert link.is_symlink() and (tmp_path / "elsewhere" / "arm.urdf").read_text() == "<robot/>"


def test_a_symlink_loop_and_a_file_as_folder_are_one_error(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(UnwritablePathError, match=r"a: cannot write there \(Too many levels of symbolic links\)"):
        atomic.write_text(a, "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(UnwritablePathError, match=r"file/x: cannot write there \(Not a directory\)"):
        atomic.write_text(tmp_path / "file" / "x", "x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "file"]


def test_a_fifo_made_while_the_block_runs_is_not_replaced(tmp_path):
    target = tmp_path / "late.txt"
    with pytest.raises(UnwritablePathError, match="a FIFO"):
        with atomic.atomic_path(target) as tmp:
            tmp.write_text("x")
            os.mkfifo(target)
    assert stat.S_ISFIFO(os.lstat(target).st_mode) and [p.name for p in tmp_path.iterdir()] == ["late.txt"]


def test_check_out_file_and_dir_refuse_before_anything_is_written(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(UnwritablePathError, match=r"^--out .*fifo: a FIFO \(named pipe\), not a regular file"):
        atomic.check_out_file(tmp_path / "fifo", "--out")
    with pytest.raises(UnwritablePathError, match=r"^--out .*fifo: cannot write there \(File exists\)"):
        atomic.check_out_dir(tmp_path / "fifo", "--out")
    assert atomic.check_out_file(tmp_path / "new" / "x.fmu") == tmp_path / "new" / "x.fmu"
    assert atomic.check_out_dir(tmp_path / "dir") == tmp_path / "dir"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["dir", "fifo", "new"]  # probes removed


_KINDS = st.sampled_from(["absent", "file", "fifo", "socket", "folder", "dangling"])


@settings(max_examples=40, deadline=None)
@given(chain=st.lists(st.booleans(), max_size=3), end=_KINDS, relative=st.booleans())
def test_property_a_write_replaces_only_a_regular_file_at_the_end_of_the_links(tmp_path_factory, chain, end, relative):
    """Any chain of symlinks (absolute or relative) ending at any kind of node: the write lands in
    the file at the end (made if absent), or is refused leaving every node as it was; the links stay."""
    root = tmp_path_factory.mktemp("prop")
    node = root / "end"
    {"file": lambda p: p.write_text("old"), "fifo": _fifo, "socket": _socket, "folder": _folder}.get(
        end, lambda p: None
    )(node)
    path = node
    for k, _ in enumerate(chain):
        link = root / f"l{k}"
        link.symlink_to(path.name if relative else path)
        path = link
    before = {p.name: (os.lstat(p).st_ino, os.lstat(p).st_mode) for p in root.iterdir()}
    if end in ("fifo", "socket", "folder"):
        with pytest.raises(UnwritablePathError, match="not a regular file"):
            atomic.write_text(path, "new")
        assert {p.name: (os.lstat(p).st_ino, os.lstat(p).st_mode) for p in root.iterdir()} == before
    else:
        atomic.write_text(path, "new")
        assert node.read_text() == "new" and stat.S_ISREG(os.lstat(node).st_mode)
        for k, _ in enumerate(chain):
            assert (root / f"l{k}").is_symlink()
        assert sorted(p.name for p in root.iterdir()) == sorted({*before, "end"})


# --- OS errors of the write itself: one error naming the path and the OS's reason (item 2) -------


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.parametrize("how", ["write_text", "atomic_path"])
def test_an_os_error_names_the_path_and_keeps_the_old_file(tmp_path, monkeypatch, fault, how):
    target = tmp_path / "out" / "summary.json"
    target.parent.mkdir()
    target.write_text("old")
    inject(monkeypatch, tmp_path / "out", FAULTS[fault])
    with pytest.raises(UnwritablePathError) as info:
        _write(how, target)
    monkeypatch.undo()
    assert str(info.value) == f"{target}: cannot write there ({reason(FAULTS[fault])})"
    assert info.value.errno == FAULTS[fault] and info.value.filename == str(target)
    assert target.read_text() == "old" and [p.name for p in target.parent.iterdir()] == ["summary.json"]


def test_an_os_error_of_a_file_the_block_reads_is_left_as_it_is(tmp_path):
    with pytest.raises(FileNotFoundError) as info:
        with atomic.atomic_path(tmp_path / "x.zip") as tmp:
            tmp.write_bytes((tmp_path / "missing").read_bytes())
    assert not isinstance(info.value, UnwritablePathError) and list(tmp_path.iterdir()) == []


def test_a_real_permission_denied_is_one_error(tmp_path):
    """The real EACCES of chmod (root ignores permission bits: there the fault is injected above)."""
    if os.geteuid() == 0:
        pytest.skip("root ignores permission bits (test_an_os_error_names_the_path_and_keeps_the_old_file injects EACCES)")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(UnwritablePathError, match=r"ro/x\.txt: cannot write there \(Permission denied\)"):
            atomic.check_out_file(folder / "x.txt")
        with pytest.raises(UnwritablePathError, match=r"ro/x\.txt: cannot write there \(Permission denied\)"):
            atomic.write_text(folder / "x.txt", "x")
    finally:
        folder.chmod(0o700)
    assert list(folder.iterdir()) == []
