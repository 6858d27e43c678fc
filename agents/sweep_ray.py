"""``cobot7 sweep --backend ray``: every cell a Ray core task, on a cluster that ``--address``
names or on a local one the sweep starts (and stops) itself.

- **A cell is one task** (:func:`cell_task`: one CPU, a fresh worker process per cell, one torch
  thread) that trains and evaluates the cell's directory exactly as a local worker does
  (:func:`cobot7_agents.cell.run_logged`). The sweep keeps at most ``--workers`` tasks in flight
  (default: the cluster's CPUs).
- **Retries.** A task whose worker process dies (``kill -9``, a lost node, out of memory) is
  retried by Ray up to :data:`RETRIES` times; the retry resumes the cell from its newest
  checkpoint, so a SAC or TD3 cell ends bit for bit as if nothing had happened. A Python error
  is not retried (it would fail again): the cell is failed with its one-line reason.
- **Progress** goes through one small actor (:class:`Progress`): each task reports its pid,
  steps, steps/s and phase there every half second and reads whether the sweep asks it to stop;
  a new pid for the same cell is a retry, which the sweep prints and records in the manifest.
- **Ctrl-C** asks every task to stop at its next episode boundary after a checkpoint (as
  ``cobot7 train`` does on Ctrl-C) and cancels the cells that have not started; a second Ctrl-C
  cancels the running tasks at once (their newest checkpoint stays).
- **A local cluster listens on 127.0.0.1 only**: Ray 2.60 otherwise binds its GCS, raylet and
  workers to every interface (and resolves 127.0.0.1 to the node's interface address on Linux);
  with ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` in the environment of the processes it starts,
  every socket is on loopback (tested). Ray's token authentication stays on (its token file is
  under the home directory).
- **A cluster of several machines**: ``ray start --head`` on one, ``ray start --address HEAD:6379``
  on the others, each with the same cobot7 installed, and DIR (and any hyperparameter file the
  grid names) on a filesystem every node mounts at the same path (a cell may be retried on
  another node and resumes from the checkpoint in its directory); then ``cobot7 sweep GRID --out
  DIR --backend ray --address HEAD:6379`` on any node.
"""

from __future__ import annotations

import contextlib
import os
import socket
from typing import Any

from cobot7_env.errors import Cobot7ValueError, require

from . import cell as cellmod

#: Times Ray retries a cell whose worker process died.
RETRIES = 3
#: The environment variable that keeps a local Ray 2.60 cluster on 127.0.0.1 (set to "0").
LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
#: Seconds to wait for a TCP connection to --address (ray.init itself retries for minutes).
CONNECT_TIMEOUT_S = 5.0
#: The object store of a local cluster: the tasks pass only small specs and outcomes.
LOCAL_OBJECT_STORE_BYTES = 128 * 2**20
#: Seconds a task waits for the Progress actor's answer before it counts the sweep as gone.
REPORT_TIMEOUT_S = 30.0


def parse_address(address: str) -> tuple[str, int]:
    """``HOST:PORT`` of a Ray head's GCS, checked; a Cobot7ValueError naming it otherwise."""
    host, sep, port = str(address).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise Cobot7ValueError(
            f"--address {address}: expected HOST:PORT of a Ray cluster's head "
            "(as `ray start --head` prints it, e.g. 10.0.0.5:6379)"
        )
    return host.strip("[]"), int(port)


def check_reachable(address: str) -> None:
    """Fail in one line, quickly, when nothing listens at ``address`` (ray.init would hang)."""
    host, port = parse_address(address)
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise Cobot7ValueError(
            f"--address {address}: no Ray cluster answers there "
            f"({exc.strerror or exc}); start one with `ray start --head`"
        ) from None


def _binds_every_interface() -> bool:
    from ray._private import ray_constants  # what ray read of LOOPBACK_ENV when it was imported

    return bool(ray_constants.ENABLE_RAY_CLUSTER)


class Progress:
    """The actor the tasks report to: per cell its worker pids (a new one is a retry) and its
    latest progress; and the stop the sweep asks for (0 none, 1 at a checkpoint)."""

    def __init__(self):
        self.cells: dict[str, dict] = {}
        self.stop = 0

    def report(self, digest: str, pid: int, data: dict) -> int:
        cell = self.cells.setdefault(digest, {"pids": []})
        if pid not in cell["pids"]:
            cell["pids"].append(pid)
        cell.update(data)
        return self.stop

    def set_stop(self, level: int) -> None:
        self.stop = level

    def snapshot(self) -> dict:
        return self.cells


class RayReporter:
    """A task's end of the progress channel (what :class:`cobot7_agents.cell.Reporter` is to a
    local worker): ``parent_gone()`` is true once the sweep asks for a stop or is gone."""

    def __init__(self, progress, digest: str):
        self.progress, self.digest, self.pid = progress, digest, os.getpid()
        self.stop, self.broken = 0, False
        self.send("progress", {"phase": "starting"})

    def send(self, kind: str, data=None) -> None:
        if kind != "progress" or self.broken:
            return  # the outcome is the task's return value
        import ray

        try:
            self.stop = ray.get(self.progress.report.remote(self.digest, self.pid, data), timeout=REPORT_TIMEOUT_S)
        except Exception:  # noqa: BLE001 - the actor (the sweep's) is gone, whatever Ray calls it
            self.broken = True

    def parent_gone(self) -> bool:
        return self.broken or self.stop > 0


def cell_task(spec: dict, progress) -> tuple:
    """The body of a cell's Ray task: the outcome of :func:`cobot7_agents.cell.run_logged`."""
    import torch

    torch.set_num_threads(1)
    report = RayReporter(progress, spec["hash"])
    with cellmod.open_log(spec) as log, contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
        return cellmod.run_logged(spec, report, log)[1]


class RayPool:
    """The ray backend's pool (the interface of :class:`cobot7_agents.sweep_local.LocalPool`)."""

    name = "ray"

    def __init__(self, workers: int | None, address: str | None):
        if address is not None:
            check_reachable(address)
        else:  # read when ray is imported, and inherited by the processes of the cluster it starts
            os.environ[LOOPBACK_ENV] = "0"
        self.ray = require("ray", "ray")
        if address is None and _binds_every_interface():
            raise Cobot7ValueError(
                f"--backend ray: a local cluster must listen on 127.0.0.1 only, but ray was "
                f"imported in this process before {LOOPBACK_ENV}=0 was set; set it in the "
                "environment, or start the sweep in a fresh process"
            )
        self.workers, self.requested_address, self.address = workers, address, address
        self.progress: Any = None  # the Progress actor and the remote cell task, once open()
        self.task: Any = None

    def open(self) -> int:
        ray = self.ray
        if self.requested_address is not None:
            ray.init(address=self.requested_address, log_to_driver=False, logging_level="WARNING")
        else:
            # "local": a new cluster even where another one runs (ray.init() would join that)
            ray.init(
                address="local",
                num_cpus=self.workers or os.cpu_count() or 1,
                include_dashboard=False,
                log_to_driver=False,
                logging_level="WARNING",
                object_store_memory=LOCAL_OBJECT_STORE_BYTES,
            )
            self.address = ray.get_runtime_context().gcs_address
        if self.workers is None:
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.progress = ray.remote(num_cpus=0)(Progress).remote()
        self.task = ray.remote(num_cpus=1, max_calls=1, max_retries=RETRIES, retry_exceptions=False)(cell_task)
        return self.workers

    def start(self, w) -> None:
        w.ref = self.task.options(name=f"cobot7-sweep {w.entry['name']}").remote(w.spec, self.progress)
        return  # its pid is known once the task reports

    def poll(self, running: list, timeout: float) -> tuple[list, list[str]]:
        ray = self.ray
        ready, _ = ray.wait([w.ref for w in running], num_returns=len(running), timeout=timeout)
        snapshot = ray.get(self.progress.snapshot.remote())
        events, ready = [], set(ready)
        for w in running:
            seen = snapshot.get(w.entry["hash"])
            if seen is None:
                continue
            pids = seen["pids"]
            cellmod.take_progress(w.entry, seen)
            w.entry["pid"] = pids[-1]
            for attempt in range(max(len(w.pids), 1), len(pids)):  # each new pid: its predecessor died
                events.append(
                    f"retrying {w.entry['name']}: its worker (pid {pids[attempt - 1]}) died; attempt "
                    f"{attempt + 1} of {RETRIES + 1} resumes from its checkpoint"
                )
            if len(pids) > 1:
                w.entry["retried"] = pids[:-1]  # the pids of the workers that died
            w.pids = list(pids)
        ended = [w for w in running if w.ref in ready]
        for w in ended:
            w.outcome, w.error = self._outcome(w)
        return ended, events

    def _outcome(self, w) -> tuple:
        ray = self.ray
        try:
            return tuple(ray.get(w.ref)), None
        except ray.exceptions.TaskCancelledError:
            return ("interrupted", None), None
        except ray.exceptions.RayError as exc:  # the worker died more often than it is retried
            return None, f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"

    def interrupt(self, w, stops: int) -> None:
        if w.signals >= stops:
            return
        first = w.signals == 0
        w.signals = stops
        if first:
            self.progress.set_stop.remote(1)
        if stops > 1 or not w.pids:  # a second Ctrl-C, or a cell not started yet
            self.ray.cancel(w.ref, force=bool(w.pids), recursive=False)

    def died(self, w) -> str:
        return (
            f"worker died {len(w.pids) or 1} time(s), retried {RETRIES} times by Ray "
            f"({w.error}); its output is in {os.path.join(w.spec['dir'], cellmod.LOG)}"
        )

    def close(self, running: list) -> None:
        """Disconnect (and stop the cluster this sweep started). The loop has waited for every
        task; ``running`` is not empty only after a bug, and those tasks are killed."""
        if self.ray.is_initialized():
            self.ray.shutdown()
