"""``cobot7 sweep GRID.yaml --out DIR``: every cell of a grid (:mod:`cobot7_agents.grid`) trained and
evaluated (:mod:`cobot7_agents.cell`) on a pool of local worker processes, resumably.

Layout of ``DIR``::

    manifest.json          every cell and its state (:mod:`cobot7_agents.manifest`)
    .lock                  the flock of the sweep process (one sweep per DIR at a time)
    cells/<run name>-<hash[:12]>/   a cobot7 train run directory + cell.json, result.json, ...

Resume: the state of each cell is read from its directory when the sweep starts. A cell with a
result.json of its hash is done and skipped; any other is (re)started with ``cobot7 train
--resume`` semantics, so an interrupted cell continues from its newest checkpoint and a finished
run that lacks its evaluation is only evaluated. A grid that grows adds cells (new hashes) and
trains only those; cells the grid no longer has stay on disk and are named in the manifest.

The loop (:class:`Sweep`) is the same for every backend; a pool runs the cells. ``local``
(:class:`cobot7_agents.sweep_local.LocalPool`): at most ``workers`` processes at a time, one per cell, forked from a
multiprocessing forkserver that imported torch and stable-baselines3 once (no per-cell import
cost, no state shared between cells); each uses one torch thread. A worker that dies (``kill
-9``, out of memory) marks its cell failed with how it ended; the next sweep retries it from its
checkpoint. Ctrl-C (SIGINT or SIGTERM, to the sweep or its process group) is passed to every running
worker once: each finishes its episode, saves a checkpoint and stops, no new cell starts, the sweep
waits for them and exits 130 (143; a second one makes the workers stop at once, after their newest
checkpoint). If the sweep process itself is killed, its workers notice, save a checkpoint at their
next episode boundary and exit.
``ray`` (:class:`cobot7_agents.sweep_ray.RayPool`): one Ray task per cell, retried when its
worker dies.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from cobot7_env.errors import Cobot7ValueError, require_one_of

from . import cell as cellmod
from . import grid as gridmod
from . import locking, runs
from .manifest import CELLS, Display, cell_line, read_manifest, summary_line, write_manifest
from .sweep_local import LocalPool, Worker

BACKENDS = ("local", "ray")
#: Seconds between the manifest writes that only update the running cells' steps.
MANIFEST_EVERY_S = 2.0


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM) stopped a sweep; ``str()`` is the line ``cobot7 sweep`` prints (how to
    continue); ``exit_code``: 128 + the first signal (130, 143)."""

    def __init__(self, message: str, signum: int = signal.SIGINT):
        super().__init__(message)
        self.exit_code = 128 + int(signum)


def check_options(workers, backend: str, address: str | None = None) -> None:
    require_one_of("--backend", backend, BACKENDS, joined=True)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise Cobot7ValueError(f"--workers: expected a number of worker processes >= 1, got {workers!r}")
    if address is not None and backend != "ray":
        raise Cobot7ValueError(f"--address {address}: only with --backend ray (the address of a Ray cluster)")


def _disk_steps(cell_dir: Path) -> int:
    ck = runs.latest_checkpoint(cell_dir) if (cell_dir / runs.CHECKPOINTS).is_dir() else None
    return ck["steps"] if ck else 0


class Sweep:
    """One run of a grid into ``out`` (see the module docstring); :meth:`run` returns the exit status."""

    def __init__(
        self,
        grid_path,
        out,
        workers: int | None = 1,
        stream=None,
        live: bool | None = None,
        every_s: float = 30.0,
        backend: str = "local",
        address: str | None = None,
    ):
        self.grid = gridmod.load_grid(grid_path)
        self.cells = gridmod.cells(self.grid)  # every cell resolved and checked before anything is written
        self.out, self.address = Path(out), address
        self.requested = workers  # None: the pool's default
        self.pool = _pool(backend, workers, address)  # a missing extra or a dead address: before any write
        self.workers = self.pool.workers
        self.display = Display(stream or sys.stderr, live, every_s)
        self.running: dict[str, Worker] = {}
        self.entries: list[dict] = []
        self.manifest: dict = {}
        self.stops, self.t0, self.last_write = 0, time.time(), 0.0
        self.signum = 0  # the first stop's signal

    # --- the plan -------------------------------------------------------------------------------
    def _plan(self) -> None:
        cells_dir = self.out / CELLS
        try:
            previous = read_manifest(self.out, "--out")
            old, history = {c["hash"]: c for c in previous["cells"]}, list(previous.get("invocations", []))
        except (OSError, ValueError, KeyError, TypeError):
            old, history = {}, []
        self.entries, self.specs = [], {}
        for c in self.cells:
            d = cells_dir / c.name
            self.specs[c.hash] = cellmod.prepare(c, d, sys.argv)
            result = cellmod.read_result(d, c.hash)
            entry = {
                "name": c.name,
                "hash": c.hash,
                "params": runs.portable_params(c.params, self.out),
                "target": c.target,
                "state": "done" if result else "pending",
                "steps": c.target if result else _disk_steps(d),
                "phase": None,
                "pid": None,
                "rate": None,
                "started": old.get(c.hash, {}).get("started"),
                "finished": result.get("finished") if result else None,
                "error": None,
                "summary": cellmod.summary(result) if result else None,
            }
            if not result and old.get(c.hash, {}).get("state") == "failed":
                entry["last_error"] = old[c.hash].get("error")
            self.entries.append(entry)
        names = {c.name for c in self.cells}
        outside = (
            sorted(p.name for p in cells_dir.iterdir() if p.is_dir() and p.name not in names)
            if cells_dir.is_dir()
            else []
        )
        self.invocation = {
            "started": runs.now(),
            "ended": None,
            "workers": self.workers,
            "trained": [],
            "status": "running",
        }
        self.manifest = {
            "grid": runs.relative_path(self.grid.path, self.out),
            "backend": self.pool.name,
            "workers": self.workers,
            "pid": os.getpid(),
            "state": "running",
            "axes": list(self.grid.axes),
            "cells": self.entries,
            "outside_grid": outside,
            "invocations": history + [self.invocation],
        }

    def _write(self) -> None:
        self.last_write = time.time()
        write_manifest(self.out, self.manifest)

    # --- workers --------------------------------------------------------------------------------
    def _start(self, entry: dict) -> None:
        w = Worker(entry, self.specs[entry["hash"]])
        pid = self.pool.start(w)
        entry.update(
            state="running", pid=pid, phase="starting" if pid else "queued", rate=None, started=runs.now(), error=None
        )
        self.invocation["trained"].append(entry["name"])
        self.running[entry["hash"]] = w
        resumes = f" (resumes at {entry['steps']} steps)" if entry["steps"] else ""
        self.display.event(f"started {entry['name']}{resumes}")
        self._write()

    def _ended(self, w: Worker) -> None:
        e, d = w.entry, Path(w.spec["dir"])
        data: Any
        kind, data = w.outcome or (None, None)
        e.update(pid=None, rate=None, phase=None)
        result = cellmod.read_result(d, e["hash"]) if kind == "done" else None
        if result is not None:
            e.update(state="done", steps=e["target"], finished=result["finished"], summary=data)
            self.display.event(
                f"done {e['name']}: success {data['success']:.2f}, "
                f"pos RMS {data['pos_err_rms_m']:.2e} m "
                f"(train {data['train_s']:.1f} s, eval {data['eval_s']:.1f} s)"
            )
        elif kind == "interrupted" or (kind is None and self.stops):
            e.update(state="pending", steps=_disk_steps(d))
            self.display.event(f"stopped {e['name']} at its checkpoint ({e['steps']} steps)")
        else:
            why = data if kind == "failed" else self.pool.died(w)
            e.update(state="failed", steps=_disk_steps(d), error=why)
            self.display.event(f"failed {e['name']}: {why}")
        self._write()

    def _on_signal(self, signum, frame) -> None:
        self.stops += 1  # the loop says so; here only flags and the signals passed on
        self.signum = self.signum or int(signum)
        self._forward()

    def _forward(self) -> None:
        """Pass every Ctrl-C so far on to each running worker once (one that started while the
        signal came gets it from the loop)."""
        for w in list(self.running.values()):
            self.pool.interrupt(w, self.stops)

    def _lines(self) -> list[str]:
        return [cell_line(w.entry) for w in self.running.values()] + [summary_line(self.entries, time.time() - self.t0)]

    # --- the loop -------------------------------------------------------------------------------
    def run(self) -> int:
        locking.check_writable("--out", self.out)
        lock = locking.RunLock(self.out, "--out")
        handlers = {}
        try:
            self._plan()
            queue = [e for e in self.entries if e["state"] != "done"]
            if queue:  # a Ray cluster is joined (or started) only when there is a cell to run
                self.workers = self.manifest["workers"] = self.invocation["workers"] = self.pool.open()
                if self.pool.address is not None:
                    self.invocation["address"] = self.pool.address
            self._write()
            n_resume = sum(1 for e in queue if e["steps"])
            self.display.event(
                f"sweep {self.out}: {len(self.entries)} cells, {len(self.entries) - len(queue)} done, "
                f"{len(queue)} to run ({n_resume} resume from a checkpoint); {self.workers} worker(s)"
                + (f" on the Ray cluster at {self.pool.address}" if self.pool.address else "")
            )
            if threading.current_thread() is threading.main_thread():
                for sig in (signal.SIGINT, signal.SIGTERM):
                    handlers[sig] = signal.signal(sig, self._on_signal)
            announced = 0
            while queue or self.running:
                self._forward()
                if self.stops > announced:
                    announced = self.stops
                    self.display.event(
                        "interrupted: the running cells finish their episode and save a checkpoint"
                        if announced == 1
                        else "interrupted again: the running cells stop at once"
                    )
                while not self.stops and queue and len(self.running) < self.workers:
                    self._start(queue.pop(0))
                if not self.running:
                    break
                ended, events = self.pool.poll(list(self.running.values()), 0.5)
                for text in events:
                    self.display.event(text)
                for w in ended:
                    del self.running[w.entry["hash"]]
                    self._ended(w)
                self.display.update(self._lines())
                if time.time() - self.last_write >= MANIFEST_EVERY_S:
                    self._write()
        finally:
            if self.running:  # only on a bug of this loop: the workers stop at a checkpoint
                self.stops = max(self.stops, 1)
                self._forward()
            self.pool.close(list(self.running.values()))
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
            n_failed = sum(e["state"] == "failed" for e in self.entries)
            pending = any(e["state"] == "pending" for e in self.entries)
            status = "interrupted" if self.stops and pending else ("failed" if n_failed else "finished")
            if self.manifest:
                self.invocation.update(ended=runs.now(), status=status)
                self.manifest["state"], self.manifest["pid"] = status, None
                self._write()
            lock.release()
        self.display.close(summary_line(self.entries, time.time() - self.t0))
        left = sum(e["state"] == "pending" for e in self.entries)
        if self.stops and left:
            raise SweepInterrupted(
                f"{'terminated' if self.signum == signal.SIGTERM else 'interrupted'}; {left} cell(s) to "
                f"finish (each resumes from its newest checkpoint); continue with: {self.continue_command()}",
                self.signum or signal.SIGINT,
            )
        if n_failed:
            self.display.event(
                f"{n_failed} cell(s) failed (the next sweep retries them): cobot7 sweep --status {self.out}"
            )
        return 1 if n_failed else 0

    def continue_command(self) -> str:
        import shlex

        cmd = f"cobot7 sweep {shlex.quote(str(self.grid.path))} --out {shlex.quote(str(self.out))}"
        if self.pool.name != "local":
            cmd += f" --backend {self.pool.name}" + (f" --address {self.address}" if self.address else "")
        return cmd + (f" --workers {self.requested}" if self.requested not in (None, 1) else "")


def _pool(backend: str, workers: int | None, address: str | None):
    if backend == "ray":
        from .sweep_ray import RayPool

        return RayPool(workers, address)
    return LocalPool(workers)


def run_sweep(
    grid_path,
    out,
    workers: int | None = 1,
    backend: str = "local",
    stream=None,
    live: bool | None = None,
    every_s: float = 30.0,
    address: str | None = None,
) -> int:
    """Train and evaluate every cell of ``grid_path`` into ``out``; 0 when all are done, 1 when some
    failed. ``workers``: the most cells at a time (local default 1; ray default the cluster's
    CPUs). Raises :class:`SweepInterrupted` after Ctrl-C (the cells resume), a Cobot7ValueError
    (or an OSError naming the path) for a bad grid or option, before anything is written."""
    check_options(workers, backend, address)
    return Sweep(grid_path, out, workers, stream, live, every_s, backend, address).run()
