"""A sweep directory's ``manifest.json`` and what a sweep prints: the live progress lines and
``cobot7 sweep --status``.

The manifest (written atomically by the sweep process alone: on every change of a cell's state,
and with the running cells' steps every few seconds) lists every cell of the grid::

    {"grid" (relative to DIR), "backend", "workers", "pid", "state": running|finished|interrupted|failed,
     "updated", "axes", "counts": {pending, running, done, failed},
     "cells": [{"name", "hash", "params", "state", "steps", "target", "phase", "pid", "rate",
                "started", "finished", "error", "summary", ("retried": [pids of dead Ray workers])}],
     "outside_grid": [cell directories of DIR/cells that the grid no longer has],
     "invocations": [{"started", "ended", "workers", "trained": [cell names], "status",
                      ("address": the Ray cluster's)}]}

A cell is ``pending`` (not started, or stopped with a checkpoint to resume from: ``steps``),
``running`` (``pid`` is its worker), ``done`` (result.json written) or ``failed`` (``error``, one
line). The truth is in the cell directories: a sweep recomputes every state from them when it
starts, so a manifest left by a killed sweep says ``running`` only until the next one.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from . import locking, runs

MANIFEST = "manifest.json"
CELLS = "cells"
STATES = ("pending", "running", "done", "failed")


def read_manifest(out: str | Path, arg: str = "--status") -> dict:
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise runs.missing_path(arg, out, f"no {MANIFEST} there (not a cobot7 sweep directory)")
    try:
        manifest = json.loads(path.read_bytes())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:  # truncated, garbled
        raise _bad(path, f"expected JSON, got {type(exc).__name__}: {exc}") from None
    _check_manifest(path, manifest)
    return manifest


#: The keys of a manifest's cell that reading it relies on (the sweep and --status), their types;
#: the optional ones may also be null (absent). A done cell's summary has SUMMARY_KEYS, numbers.
CELL_KEYS = {"name": (str,), "hash": (str,), "state": (str,), "target": (int,), "params": (dict,)}
OPTIONAL_CELL_KEYS = {"steps": (int,), "rate": (int, float), "phase": (str,), "error": (str,), "summary": (dict,)}
SUMMARY_KEYS = ("success", "pos_err_rms_m", "pos_err_final_m")
#: The manifest's own optional keys that --status reads.
OPTIONAL_KEYS = {"grid": (str,), "axes": (list,), "outside_grid": (list,)}


def _bad(path: Path, what: str):
    from cobot7_env.errors import Cobot7ValueError

    return Cobot7ValueError(f"{path}: not a sweep manifest ({' '.join(what.split())})")


def _check_types(path: Path, where: str, mapping: dict, kinds: dict, optional: bool) -> None:
    for key, types in kinds.items():
        value = mapping.get(key)
        if (value is None and optional) or (isinstance(value, types) and not isinstance(value, bool)):
            continue
        raise _bad(path, f"{where}{key}: expected {' or '.join(t.__name__ for t in types)}, got {value!r}")


def _check_manifest(path: Path, manifest) -> None:
    """A Cobot7ValueError naming ``path`` and the first key missing or of the wrong type."""
    if not isinstance(manifest, dict) or not isinstance(manifest.get("cells"), list):
        got = sorted(manifest) if isinstance(manifest, dict) else type(manifest).__name__
        raise _bad(path, f"expected an object with a list of cells, got {got}")
    _check_types(path, "", manifest, OPTIONAL_KEYS, True)
    for key in ("axes", "outside_grid"):
        if not all(isinstance(v, str) for v in manifest.get(key) or []):
            raise _bad(path, f"{key}: expected a list of names, got {manifest[key]!r}")
    for k, cell in enumerate(manifest["cells"]):
        if not isinstance(cell, dict):
            raise _bad(path, f"cells[{k}]: expected an object, got {type(cell).__name__}")
        _check_types(path, f"cells[{k}].", cell, CELL_KEYS, False)
        _check_types(path, f"cells[{k}].", cell, OPTIONAL_CELL_KEYS, True)
        if cell["state"] not in STATES:
            raise _bad(path, f"cells[{k}].state: expected one of {', '.join(STATES)}, got {cell['state']!r}")
        if cell.get("summary"):
            number = (int, float)
            _check_types(path, f"cells[{k}].summary.", cell["summary"], dict.fromkeys(SUMMARY_KEYS, number), False)


def counts(cells: list[dict]) -> dict:
    return {s: sum(c["state"] == s for c in cells) for s in STATES}


def write_manifest(out: Path, manifest: dict) -> None:
    manifest["updated"] = runs.now()
    manifest["counts"] = counts(manifest["cells"])
    runs.write_json(Path(out) / MANIFEST, manifest)


def duration(seconds: float | None) -> str:
    """``42s``, ``3m05s``, ``2h07m`` (``?`` when unknown)."""
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "?"
    s = int(round(max(0.0, seconds)))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


def cell_line(c: dict) -> str:
    """One running cell: steps, steps/s and ETA (or what it is doing instead of training)."""
    steps, target, rate = c.get("steps") or 0, c.get("target") or 0, c.get("rate") or 0.0
    phase = c.get("phase") or "starting"
    if phase != "training":
        return f"  {c['name']}  {steps}/{target} steps  {phase}"
    eta = (target - steps) / rate if rate > 0 else None
    return f"  {c['name']}  {steps}/{target} steps  {rate:.0f} steps/s  ETA {duration(eta)}"


def summary_line(cells: list[dict], elapsed: float | None = None) -> str:
    """The sweep's line: cells by state, steps, the running cells' steps/s and the ETA."""
    n = counts(cells)
    done_steps = sum(c["target"] if c["state"] == "done" else (c.get("steps") or 0) for c in cells)
    total = sum(c["target"] for c in cells)
    rate = sum(c.get("rate") or 0.0 for c in cells if c["state"] == "running" and c.get("phase") == "training")
    eta = (total - done_steps) / rate if rate > 0 else (0.0 if done_steps >= total else None)
    text = f"sweep: {n['done']}/{len(cells)} done, {n['running']} running, {n['pending']} pending, {n['failed']} failed"
    if n["running"]:
        text += f", ETA {duration(eta)}; {done_steps}/{total} steps at {rate:.0f} steps/s"
    else:
        text += f"; {done_steps}/{total} steps"
    return text + (f"; elapsed {duration(elapsed)}" if elapsed is not None else "")


def status_text(out: str | Path) -> str:
    """What ``cobot7 sweep --status DIR`` prints: one line per cell, then the counts."""
    manifest = read_manifest(out)
    alive = locking.is_locked(out)
    if not alive:  # a killed sweep's manifest: the steps its cells' checkpoints reached, nothing running
        for c in manifest["cells"]:
            if c["state"] != "done":
                cell_dir = Path(out) / CELLS / c["name"]
                ck = runs.latest_checkpoint(cell_dir) if cell_dir.is_dir() else None
                c["steps"], c["rate"] = (ck["steps"] if ck else 0), None
    axes = manifest.get("axes") or []
    who = f"a sweep is running it (pid {manifest.get('pid')})" if alive else "no sweep is running it"
    grid = runs.resolve_path(manifest["grid"], out) if manifest.get("grid") else None
    lines = [(f"{out}: {len(manifest['cells'])} cells of {grid}; {who}; updated {manifest.get('updated')}")]
    rows = [("state", "steps", "cell", *axes, "result")]
    for c in manifest["cells"]:
        state = c["state"]
        if state == "running" and not alive:
            state = "stopped"  # its sweep was killed: the next sweep resumes it
        if state == "done" and c.get("summary"):
            s = c["summary"]
            note = f"success {s['success']:.2f}, pos RMS {s['pos_err_rms_m']:.2e} m, final {s['pos_err_final_m']:.2e} m"
        elif state == "failed":
            note = c.get("error") or "?"
        elif state == "running":
            note = cell_line(c).split("steps", 1)[1].strip()
        else:
            note = "resumes from its checkpoint" if c.get("steps") else ""
        rows.append(
            (
                state,
                f"{c.get('steps') or 0}/{c['target']}",
                c["name"],
                *(_value(c["params"].get(a)) for a in axes),
                note,
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r[:-1], widths)) + "  " + r[-1] for r in rows]
    if manifest.get("outside_grid"):
        lines.append(f"not in the grid (kept, not listed above): {', '.join(manifest['outside_grid'])}")
    lines.append(
        summary_line(
            [
                {**c, "state": "pending" if c["state"] == "running" and not alive else c["state"]}
                for c in manifest["cells"]
            ]
        )
    )
    return "\n".join(line.rstrip() for line in lines)


def _value(v) -> str:
    return json.dumps(v, separators=(",", ":")) if isinstance(v, (dict, list)) else str(v)


class Display:
    """The sweep's output: event lines, and a block of one line per running cell plus the summary
    line, redrawn in place on a terminal (``live``) or printed every ``every_s`` seconds otherwise."""

    def __init__(self, stream, live: bool | None = None, every_s: float = 30.0):
        self.stream = stream
        self.live = bool(getattr(stream, "isatty", lambda: False)()) if live is None else live
        self.every_s = 0.5 if self.live else every_s
        self.drawn, self.last = 0, time.time()
        self.lines: list[str] = []

    def _clear(self) -> None:
        if self.live and self.drawn:
            self.stream.write(f"\x1b[{self.drawn}F\x1b[J")
            self.drawn = 0

    def _draw(self) -> None:
        width = shutil.get_terminal_size().columns - 1 if self.live else None
        for line in self.lines:
            self.stream.write((line[:width] if width else line) + "\n")
        self.drawn = len(self.lines) if self.live else 0
        self.stream.flush()

    def event(self, line: str) -> None:
        """A line above the block (the block is drawn again by the next :meth:`update`)."""
        self._clear()
        self.stream.write(line + "\n")
        self.stream.flush()

    def update(self, lines: list[str], force: bool = False) -> None:
        self.lines = lines
        if force or (self.live and not self.drawn) or time.time() - self.last >= self.every_s:
            self.last = time.time()
            self._clear()
            self._draw()

    def close(self, final: str) -> None:
        self._clear()
        self.stream.write(final + "\n")
        self.stream.flush()
