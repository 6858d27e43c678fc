"""The local backend of ``cobot7 sweep`` (:mod:`cobot7_agents.sweep`): one process per cell, forked
from a multiprocessing forkserver that imported torch and stable-baselines3 once (spawned anew where
there is no forkserver, on Windows), a pipe for the cell's progress and outcome; and
:class:`Worker`, what a sweep keeps of a running cell on any backend."""

from __future__ import annotations

import contextlib
import os
import signal
from pathlib import Path
from typing import Any

from . import cell as cellmod

#: The exit status multiprocessing reads when the forkserver died, not the worker.
FORKSERVER_GONE = 255
#: What the forkserver imports once, so that a worker starts training at once (torch._dynamo: what
#: the first torch optimiser imports, ~1.3 s here; matplotlib.pyplot: the learning-curve plots').
PRELOAD = [
    "cobot7_agents.cell",
    "cobot7_agents.train",
    "cobot7_agents.checkpoints",
    "stable_baselines3",
    "torch",
    "torch._dynamo",
    "matplotlib.pyplot",
    "cobot7_env.envs",
]


def _context():
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods():  # Windows: spawn, each cell imports anew
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def _how_it_ended(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class Worker:
    """A running cell: its manifest entry, its spec and what its pool keeps of it."""

    def __init__(self, entry: dict, spec: dict):
        self.entry, self.spec = entry, spec
        self.outcome: Any = None  # ("done" | "failed" | "interrupted", data)
        self.signals = 0  # the stops passed on to it
        self.proc: Any = None  # LocalPool's: the process and its pipe
        self.conn: Any = None
        self.eof = False  # the local worker closed its end (it is exiting)
        self.ref: Any = None  # RayPool's: the task, its workers' pids, why it died
        self.pids: list[int] = []
        self.error: str | None = None


class LocalPool:
    """The local backend: one forkserver process per cell, a pipe for its progress and outcome."""

    name, address = "local", None

    def __init__(self, workers: int | None):
        self.workers = workers or 1
        self.ctx: Any = None  # the multiprocessing context, once open()

    def open(self) -> int:
        """Ready the pool; the number of cells it runs at a time."""
        return self.workers

    def start(self, w: Worker) -> int:
        if self.ctx is None:
            self.ctx = _context()
        r, wr = self.ctx.Pipe(duplex=False)
        w.proc = self.ctx.Process(target=cellmod.run_cell, args=(w.spec, wr), name=f"cobot7-sweep {w.entry['name']}")
        w.proc.start()
        wr.close()
        w.conn = r
        return w.proc.pid

    @staticmethod
    def _drain(w: Worker) -> None:
        try:
            while w.conn.poll():
                kind, data = w.conn.recv()
                if kind == "progress":
                    cellmod.take_progress(w.entry, data)
                else:
                    w.outcome = (kind, data)
        except (EOFError, OSError):
            w.eof = True

    def poll(self, running: list[Worker], timeout: float) -> tuple[list[Worker], list[str]]:
        """Wait up to ``timeout`` s; take the workers' progress; (the workers that ended, events).
        An exit status of 255 is what a dead forkserver (a SIGTERM to the sweep's process group)
        reads for every worker, running or not: such a worker has ended once its pipe closes."""
        from multiprocessing.connection import wait

        sentinels = [w.proc.sentinel for w in running if w.proc.exitcode is None]
        wait([w.conn for w in running if not w.eof] + sentinels, timeout)
        ended = []
        for w in running:
            self._drain(w)
            if w.proc.exitcode is not None and (w.eof or w.proc.exitcode != FORKSERVER_GONE):
                self._drain(w)
                w.conn.close()
                ended.append(w)
        return ended, []

    def interrupt(self, w: Worker, stops: int) -> None:
        while w.signals < stops:
            w.signals += 1
            with contextlib.suppress(ProcessLookupError):
                os.kill(w.proc.pid, signal.SIGINT)

    def died(self, w: Worker) -> str:
        return f"worker died ({_how_it_ended(w.proc.exitcode)}; its output is in {Path(w.spec['dir']) / cellmod.LOG})"

    def close(self, running: list[Worker]) -> None:
        for w in running:
            w.proc.join()


__all__ = ["PRELOAD", "FORKSERVER_GONE", "Worker", "LocalPool"]
