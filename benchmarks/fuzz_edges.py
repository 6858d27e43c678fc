"""A hostile user's run over issue 23's file edges (items 1 and 2): what every writing command does
with a node that is not a regular file as its output, under a full disk, a read-only file system
or no permission, and with corrupt input files.

    python benchmarks/fuzz_edges.py [--classes nodes oserrors corrupt] [--out FUZZ.md]

Each case runs ``cobot7_env.cli.main`` in this process (the OS errors injected at the OS boundary by
tests/faults.py, as the tests do, but here with the real work: a full reproduce, cosim, training
step, bench episode) and is judged: exit 2, one stderr line ``cobot7 <cmd>: error: ...`` that
names the file, no traceback, no node replaced, nothing half-written under the output folder.
Prints (and with ``--out`` writes) a Markdown table, one row a case. Needs the rl extra and a C
compiler (the FMUs of the cosim cases are built into a temporary folder).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import socket
import stat
import sys
import tempfile
import time
import traceback
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pytest  # noqa: E402  (its MonkeyPatch, for the OS errors of tests/faults.py)

from tests.faults import FAULTS, inject, leftovers, snapshot  # noqa: E402

LINE, REACH = "cobot7/TrackLine-v0", "cobot7/Reach-v0"
GRID = f"algo: sac\nenv: {REACH}\ncontrol: task\nsteps: 30\nseed: 0\n"
GRID += (
    "hyperparams: {learning_starts: 10, buffer_size: 100}\nenv_kwargs: {max_episode_steps: 10}\neval: {episodes: 1}\n"
)


def run(argv: list[str]) -> tuple[int | str, str, float]:
    """(exit status or the exception's name, stderr, seconds) of ``cobot7 argv`` in-process."""
    from cobot7_env.cli import main

    err = io.StringIO()
    t = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc: int | str = main(argv)
        except SystemExit as exc:
            rc = f"SystemExit({exc.code})"
        except BaseException as exc:  # noqa: BLE001  (a bug: the traceback is the outcome)
            traceback.print_exc(file=err)
            rc = type(exc).__name__
    lines = [ln for ln in err.getvalue().splitlines() if not ln.startswith("pybullet build time")]
    return rc, "\n".join(lines), time.perf_counter() - t


def verdict(rc, err: str, names: str, extra_ok: bool = True) -> str:
    one = rc == 2 and len(err.splitlines()) == 1 and ": error: " in err and "Traceback" not in err
    return "ok" if one and names in err and extra_ok else "FAIL"


# --- item 1: nodes that are not regular files as --out ---------------------------------------------


def _make_node(kind: str, d: Path) -> Path:
    p = d / "node"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "socket":
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
        s.close()
    elif kind == "char device":
        os.mknod(p, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    elif kind == "directory":
        p.mkdir()
    elif kind == "file":
        p.write_text("old")
    return p


NODE_CASES = [  # (case, node kind at the end, links before it, expected: refused or written through)
    ("FIFO", "fifo", 0, "refused"),
    ("UNIX socket", "socket", 0, "refused"),
    ("character device (mknod 1,3)", "char device", 0, "refused"),
    ("directory", "directory", 0, "refused"),
    ("symlink -> FIFO", "fifo", 1, "refused"),
    ("symlink -> socket", "socket", 1, "refused"),
    ("symlink -> device", "char device", 1, "refused"),
    ("symlink -> directory", "directory", 1, "refused"),
    ("chain of 3 symlinks -> FIFO", "fifo", 3, "refused"),
    ("symlink -> regular file", "file", 1, "written"),
    ("chain of 3 symlinks -> regular file", "file", 3, "written"),
    ("dangling symlink", "absent", 1, "written"),
    ("symlink loop", "loop", 0, "refused"),
]


def nodes(tmp: Path, rows: list) -> None:
    from cobot7_env.export import fmu

    real_build = fmu.build_binaries
    for command in (["urdf"], ["fmu", "build"], ["fmu", "ssp"]):
        for case, kind, links, expect in NODE_CASES:
            d = Path(tempfile.mkdtemp(dir=tmp))
            if kind == "loop":
                (d / "a").symlink_to(d / "b")
                (d / "b").symlink_to(d / "a")
                path = d / "a"
            else:
                path = _make_node(kind, d) if kind != "absent" else d / "missing" / "node"
                for k in range(links):
                    (d / f"l{k}").symlink_to(path)
                    path = d / f"l{k}"
            before = {p.name: os.lstat(p)[:3] for p in d.iterdir()}
            if command[0] == "fmu" and expect == "written":
                continue  # a build that goes through: the tests run it (urdf here)
            fmu.build_binaries = _never_built
            try:
                rc, err, secs = run([*command, "--out", str(path)])
            finally:
                fmu.build_binaries = real_build
            after = {p.name: os.lstat(p)[:3] for p in d.iterdir() if p.name in before}
            if expect == "refused":
                ok = verdict(rc, err, str(path), after == before)
            else:
                target = Path(os.path.realpath(path))
                ok = (
                    "ok"
                    if rc == 0 and target.is_file() and target.read_text() != "old" and path.is_symlink()
                    else "FAIL"
                )
            rows.append(("nodes", f"`{' '.join(command)} --out` {case}", expect, rc, err or "(wrote it)", ok, secs))


def _never_built(*args, **kwargs):
    raise AssertionError("compiled although --out is refused")


# --- item 2: OS errors per command -------------------------------------------------------------------


def oserrors(tmp: Path, rows: list, fmus: dict) -> None:
    runs_dir = tmp / "runs_empty"
    runs_dir.mkdir(exist_ok=True)
    grid = tmp / "grid.yaml"
    grid.write_text(GRID)
    commands = {
        "urdf": ["urdf", "--out", "OUT/arm.urdf"],
        "fmu build": ["fmu", "build", "--out", "OUT/x.fmu"],
        "fmu generate": ["fmu", "generate", "--out", "OUT/gen"],
        "fmu ssp": ["fmu", "ssp", "--out", "OUT/loop.ssp"],
        "reproduce": ["reproduce", "--no-figures", "--out", "OUT/res"],
        "cosim": ["cosim", "--case", "line", "--fmu", fmus["dynamics"], "--out", "OUT/cs"],
        "train": ["train", "--algo", "sac", "--env", LINE, "--steps", "10", "--out", "OUT/run", "--no-progress"],
        "bc": ["bc", "--env", LINE, "--episodes", "1", "--epochs", "1", "--out", "OUT/bc"],
        "bench": [
            "bench",
            "--runs",
            str(runs_dir),
            "--episodes",
            "1",
            "--plants",
            "nominal",
            "--expert-env",
            LINE,
            "--out",
            "OUT/b",
        ],
        "sweep": ["sweep", str(grid), "--out", "OUT/sw"],
    }
    mp = pytest.MonkeyPatch()
    for name, argv in commands.items():
        for fault, code in FAULTS.items():
            out = Path(tempfile.mkdtemp(dir=tmp))
            (out / "keep.txt").write_text("the user's")
            before = snapshot(out)
            inject(mp, out, code)
            try:
                rc, err, secs = run([a.replace("OUT", str(out)) for a in argv])
            finally:
                mp.undo()
            left = leftovers(out, before)
            ok = verdict(rc, err, str(out), not left and os.strerror(code) in err)
            rows.append(
                ("oserrors", f"`{name}` {fault}", "one line", rc, err + (f" LEFT {left}" if left else ""), ok, secs)
            )


# --- item 2: corrupt input files ---------------------------------------------------------------------


def _zip(path: Path, members: dict, cut: float = 1.0) -> Path:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for n, data in members.items():
            zf.writestr(n, data)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    return path


def _npz(path: Path, cut: float = 1.0, **arrays) -> Path:
    import numpy as np

    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * cut)])
    return path


def corrupt(tmp: Path, rows: list, fmus: dict) -> None:
    model = {"data": "{}", "policy.pth": b"\0" * 4096}
    obs = {"observations": [[1.0] * 34] * 64, "actions": [[0.0] * 7] * 64, "episode_starts": [True] * 64}
    cases = []  # (case, argv, the path the line must name)
    for case, text in [
        ("recursive alias", b"seed: &s [0, *s]\n"),
        ("mapping alias to itself", b"hyperparams: &h {x: *h}\n"),
        ("bytes not UTF-8", b"seed: 0\nname: \xc3\x28\n"),
        ("Latin-1 text", "seed: 0\nname: caf\xe9\n".encode("latin-1")),
        ("duplicate key", b"seed: 0\nsteps: 40\n"),
        ("duplicate key in a nested mapping", b"seed: 0\nhyperparams: {gamma: 0.9, gamma: 0.8}\n"),
        ("NaN", b"seed: 0\nhyperparams: {gamma: .nan}\n"),
        ("truncated", b"seed: [0, 1\n"),
        ("binary garbage", b"\x00\x01\x02\xff" * 8),
        ("1000 nested lists", b"seed: " + b"[" * 1000 + b"]" * 1000),
    ]:
        g = tmp / f"grid_{len(cases)}.yaml"
        g.write_bytes(f"algo: sac\nenv: {REACH}\ncontrol: task\nsteps: 30\n".encode() + text)  # no seed, no hyperparams
        cases.append((f"grid: {case}", ["sweep", str(g), "--out", str(tmp / f"sw_{len(cases)}")], str(g)))
    for case, text in [
        ("truncated JSON", b'{"cells": [{"name": "a"'),
        ("empty", b""),
        ("bytes not UTF-8", b'{"cells": "\xff"}'),
        ("a list", b"[]"),
        ("no cells", b'{"grid": "g.yaml"}'),
        ("a cell without target", b'{"cells": [{"name": "a", "hash": "h", "state": "done", "params": {}}]}'),
        ("an unknown state", b'{"cells": [{"name": "a", "hash": "h", "state": "lost", "target": 1, "params": {}}]}'),
        ("cells not a list", b'{"cells": {"a": 1}}'),
        ("a cell that is a string", b'{"cells": ["a"]}'),
        ("params not a mapping", b'{"cells": [{"name": "a", "hash": "h", "state": "done", "target": 1, "params": 3}]}'),
    ]:
        d = tmp / f"sweep_{len(cases)}"
        d.mkdir()
        (d / "manifest.json").write_bytes(text)
        cases.append((f"manifest: {case}", ["sweep", "--status", str(d)], str(d / "manifest.json")))
    for case, text in [
        ("truncated", b"algo: sac\nenv_id: [cobot7/Reach"),
        ("PNG bytes", b"\x89PNG\r\n\x1a\n\0\0"),
        ("duplicate key", b"algo: sac\nenv_id: x\nalgo: td3\n"),
        ("NaN", b"algo: sac\nenv_id: cobot7/Reach-v0\ngamma: .nan\n"),
        ("a list", b"- algo\n- sac\n"),
    ]:
        d = tmp / f"run_{len(cases)}"
        d.mkdir()
        (d / "config.yaml").write_bytes(text)
        cases.append(
            (
                f"config.yaml: {case}",
                ["train", "--algo", "sac", "--env", LINE, "--out", str(d), "--resume", "--no-progress"],
                str(d),
            )
        )
    for case, make in [
        ("not a zip", lambda p: p.write_bytes(b"not a zip")),
        ("empty", lambda p: p.write_bytes(b"")),
        ("truncated at 60 %", lambda p: _zip(p, model, 0.6)),
        ("an FMU, not a model", lambda p: _zip(p, {"modelDescription.xml": "<x/>"})),
        ("data not JSON", lambda p: _zip(p, {**model, "data": "{trunc"})),
        ("one byte flipped", lambda p: p.write_bytes(_flip(_zip(p, model).read_bytes()))),
    ]:
        p = tmp / f"actor_{len(cases)}.zip"
        make(p)
        cases.append(
            (
                f"--init-actor: {case}",
                [
                    "train",
                    "--algo",
                    "sac",
                    "--env",
                    LINE,
                    "--steps",
                    "10",
                    "--out",
                    str(tmp / f"r_{len(cases)}"),
                    "--init-actor",
                    str(p),
                    "--no-progress",
                ],
                str(p),
            )
        )
    for case, make in [
        ("garbage", lambda p: p.write_bytes(b"garbage")),
        ("truncated at 50 %", lambda p: _npz(p, 0.5, **obs)),
        ("pickled objects", lambda p: _npz(p, observations=[[1.0]], actions=[[0.0]], episode_starts=[object()])),
        ("missing actions", lambda p: _npz(p, observations=[[1.0]])),
        ("one byte flipped", lambda p: p.write_bytes(_flip(_npz(p, **obs).read_bytes()))),
        ("another env's recording (8 observations)", lambda p: _npz(p, **{**obs, "observations": [[1.0] * 8] * 64})),
    ]:
        p = tmp / f"data_{len(cases)}.npz"
        make(p)
        cases.append(
            (
                f"--data: {case}",
                ["bc", "--env", LINE, "--data", str(p), "--epochs", "1", "--out", str(tmp / f"bc_{len(cases)}")],
                str(p),
            )
        )
    cases += [
        (
            "cosim --fmu: the controller FMU",
            ["cosim", "--case", "line", "--fmu", fmus["controller"]],
            fmus["controller"],
        ),
        ("cosim --fmu: an FMI 3.0 FMU", ["cosim", "--case", "line", "--fmu", fmus["fmi3"]], fmus["fmi3"]),
        (
            "cosim --fmus --fmu: the controller FMU",
            ["cosim", "--fmus", "--case", "line", "--fmu", fmus["controller"]],
            fmus["controller"],
        ),
        (
            "cosim --fmus --controller-fmu: the dynamics FMU",
            ["cosim", "--fmus", "--case", "line", "--controller-fmu", fmus["dynamics"]],
            fmus["dynamics"],
        ),
        (
            "cosim --fmus --controller-fmu: FMI 3.0",
            ["cosim", "--fmus", "--case", "line", "--controller-fmu", fmus["fmi3"]],
            fmus["fmi3"],
        ),
        (
            "cosim --fmu: not a zip",
            ["cosim", "--case", "line", "--fmu", str(ROOT / "README.md")],
            str(ROOT / "README.md"),
        ),
    ]
    for case, argv, names in cases:
        rc, err, secs = run(argv)
        rows.append(("corrupt", case, "one line", rc, err, verdict(rc, err, names), secs))


def _flip(data: bytes) -> bytes:
    k = len(data) // 3
    return data[:k] + bytes([data[k] ^ 0xFF]) + data[k + 1 :]


def build_fmus(tmp: Path) -> dict:
    from cobot7_env.export.fmu import build_fmu

    return {
        "dynamics": str(build_fmu(tmp / "Cobot7Dynamics.fmu")),
        "controller": str(build_fmu(tmp / "Cobot7Controller.fmu", spec="controller")),
        "fmi3": str(build_fmu(tmp / "fmi3" / "Cobot7Dynamics.fmu", fmi_version=3)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--classes", nargs="+", default=["nodes", "oserrors", "corrupt"])
    parser.add_argument("--out", help="also write the table here")
    args = parser.parse_args()
    os.environ.pop("COBOT7_TRACEBACK", None)
    rows: list = []
    with tempfile.TemporaryDirectory(prefix="cobot7_fuzz_edges_") as t:
        tmp = Path(t)
        fmus = build_fmus(tmp) if {"oserrors", "corrupt"} & set(args.classes) else {}
        for name in args.classes:
            {
                "nodes": lambda: nodes(tmp, rows),
                "oserrors": lambda: oserrors(tmp, rows, fmus),
                "corrupt": lambda: corrupt(tmp, rows, fmus),
            }[name]()
            print(f"{name}: {sum(r[0] == name for r in rows)} cases", file=sys.stderr, flush=True)
    out = ["| class | case | expected | exit | stderr (the line) | verdict | s |", "|---|---|---|---|---|---|---|"]
    for cls, case, expect, rc, err, ok, secs in rows:
        line = err.replace(t, "$TMP").replace("|", "\\|").replace("\n", " / ")
        out.append(f"| {cls} | {case} | {expect} | {rc} | `{line[:200]}` | {ok} | {secs:.1f} |")
    fails = sum(r[5] != "ok" for r in rows)
    out.append(f"\n{len(rows)} cases, {len(rows) - fails} ok, {fails} failed")
    text = "\n".join(out) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
