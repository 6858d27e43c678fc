"""The FMU as a plant: ``FmuPlant`` (FMPy's ``FMU2Slave``, Co-Simulation, 1 kHz).

``FmuPlant`` has the interface of the other plants (:class:`cobot7_env.plants.base.Plant`)::

    plant.dt; plant.reset(q0, qd0=None); plant.step(tau); plant.step_many(tau, n);
    plant.state() -> (q, qd); plant.close()

so that :func:`cobot7_env.experiments.reproduce.run_dynamic` closes the paper's controller (CLIK joint path
-> computed torque, eq. 25) around the FMU exactly as it does around PyBullet: a fixed-step master
like Simulink's, the torque held over each 1 ms step. The FMU is instantiated once; ``reset`` is
``fmi2Reset`` followed by a new initialisation with q0, qd0 as its start parameters.

The model's hard joint-speed limit ``qd_limit`` (none by default) is held here too, as on every
plant (:func:`~cobot7_env.plants.base.hold_speed_limit`): after a step that outran it the state
is corrected and the FMU restarts from it.

``limit_stops=True`` switches on the FMU's own joint-limit stops (its parameter ``limit_stops = 1``
with the limits of ``model`` as ``q_min``, ``q_max``; docs/fmu.md#joint-stops): rigid and
inelastic, with the impulse of :class:`~cobot7_env.plants.stops.LimitStops`, but as state events
located inside each RK4 step, the joint held on its limit while pushed outward and released when
the push reverses. The wrapper no longer corrects the state after a step (the ideal plant's
stops act at the tick's end instead: the two agree up to the first contact, to the bit, and differ
after it by the event's location within the tick; tests/plants/test_fmu.py).

Divergence. The FMU ends a step whose solution leaves its runaway bounds with fmi2Error; the plant
then reports a NaN state until the next ``reset``, as :class:`~cobot7_env.plants.mujoco.MujocoPlant`
does, so that the envs end the episode as a non-finite state (:func:`~.base.runaway`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import Cobot7ValueError, PlantClosedError, PlantNotResetError
from ..model.kinematics import check_q
from ..model.params import N_JOINTS, Model
from .base import PlantBase, check_damping, hold_speed_limit, speed_limit
from .quiet import same_cwd
from .stops import check_limit_stops

if TYPE_CHECKING:
    from typing_extensions import Self  # typing.Self from Python 3.11

_N = N_JOINTS


def _print_log(component, instance_name, status, category, message) -> None:
    """FMPy's printLogMessage for this project's FMUs, which format their messages themselves and
    double each '%' (instance.c) for a logger that would format again."""
    labels = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")
    label = labels[status] if 0 <= status < len(labels) else str(status)
    print(f"[{label}] {message.decode('utf-8', 'replace').replace('%%', '%')}")


def _own_callbacks():
    """The instance's own FMI 2.0 callbacks. FMPy's default ones log through its logging library's
    proxy, which calls one process-wide logger that every ``fmpy.simulate_fmu(logger=...)`` replaces
    with its own, freed when that call returns: the plant's next log message then called freed
    memory (a segfault). These call no proxy."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(_print_log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


class FmuPlant(PlantBase):
    """``Cobot7Dynamics.fmu`` driven through FMPy as a Co-Simulation slave.

    Args:
        model: the plant's model (``None``: the model file's). Its FMU comes from the user's
            cache (``$XDG_CACHE_HOME/cobot7``, else ``~/.cache/cobot7``:
            ``fmu/<guid>/Cobot7Dynamics.fmu``, the GUID a hash of the model and the C sources),
            built there once, atomically, when missing (:func:`cobot7_env.export.fmu.ensure_fmu`):
            every later plant of that model, in any process, loads it. The payload and the
            damping are the FMU's parameters: :meth:`set_payload` and :meth:`set_damping` change
            them at a reset without a new FMU.
        fmu_path: an existing FMU to load instead (its start values are used as they are).
        dt: the communication step and the FMU's RK4 step ``step_size``, s.
        limit_stops: False (default): the FMU's free joints; True: the FMU's rigid, inelastic stops
            at the joint limits of ``model`` (the model file's if None), its parameters (the
            module docstring).
    """

    def __init__(
        self,
        model: Model | None = None,
        fmu_path: str | os.PathLike | None = None,
        dt: float = 1e-3,
        limit_stops: bool = False,
    ):
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave

        from ..export import fmu as fmu_tools

        dt = float(dt)
        if not (dt > 0 and np.isfinite(dt)):
            raise Cobot7ValueError(f"dt: must be finite and > 0 s, got {dt}")
        self.limit_stops = check_limit_stops(limit_stops)
        self.dt = dt
        self._model = model if model is not None else Model.default()  # the stops', set_payload's and the limit's
        tmp = Path(tempfile.mkdtemp(prefix="cobot7_fmu_plant_"))
        self._tmp: Path | None = tmp  # None once closed
        try:
            path = Path(fmu_path) if fmu_path is not None else fmu_tools.ensure_fmu(model=model)
            self.fmu_path = path
            fmu_tools.fmu_guid(path)  # an unreadable archive: FmuBuildError naming the file
            md = read_model_description(str(path))
            self.guid = md.guid
            vrs = {v.name: v.valueReference for v in md.modelVariables}
            unzipdir = extract(str(path), unzipdir=str(tmp / "unzipped"))
            with same_cwd():  # FMPy changes the directory to load the library (quiet.py)
                self._fmu = FMU2Slave(
                    guid=md.guid,
                    unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="cobot7_plant",
                )
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

        def arr(names):
            return (ctypes.c_uint * len(names))(*[vrs[n] for n in names])

        self._vr_tau = arr([f"tau[{i + 1}]" for i in range(_N)])
        self._vr_state = arr([f"q[{i + 1}]" for i in range(_N)] + [f"qd[{i + 1}]" for i in range(_N)])
        self._vr_start = arr([f"q0[{i + 1}]" for i in range(_N)] + [f"qd0[{i + 1}]" for i in range(_N)] + ["step_size"])
        self._vr_damping = arr([f"damping[{i + 1}]" for i in range(_N)])
        self._vr_payload = arr(["payload_mass"] + [f"payload_offset[{k + 1}]" for k in range(3)])
        if self.limit_stops and "limit_stops" not in vrs:
            shutil.rmtree(tmp, ignore_errors=True)
            raise Cobot7ValueError(
                f"fmu_path: {path} has no limit_stops parameter (an FMU built before the FMU's own "
                "stops); rebuild it with `cobot7 fmu build`"
            )
        drives = "gear_viscous[1]" in vrs  # an FMU built before the drives has none
        if self._model.has_drives and not drives:
            shutil.rmtree(tmp, ignore_errors=True)
            raise Cobot7ValueError(
                f"fmu_path: {path} has no drive parameters (an FMU built before the drive trains) but "
                "the model has drives; rebuild it with `cobot7 fmu build`"
            )
        # set_damping's b is the joints' whole viscous friction: the gears' share is in it
        self._vr_gear_viscous = arr([f"gear_viscous[{i + 1}]" for i in range(_N)]) if drives else None
        stops = ["limit_stops"] + [f"q_{s}[{i + 1}]" for s in ("min", "max") for i in range(_N)]
        self._vr_stops = arr(stops) if self.limit_stops else None
        self.damping: np.ndarray | None = None  # None: the FMU's own damping parameters
        self.payload: tuple[float, np.ndarray] | None = None  # None: the FMU's own payload parameters
        self._qd_limit = speed_limit(self._model)  # held here, as the stops: the FMU is the free arm
        self._tau = (ctypes.c_double * _N)()
        self._x = (ctypes.c_double * (2 * _N))()
        self._callbacks = _own_callbacks()  # kept alive as long as the instance
        self._fmu.instantiate(callbacks=self._callbacks)
        self._initialized = False
        self._steps = 0
        self._call_error = FMICallException
        self._diverged = False  # the FMU refused a step (its runaway bounds): NaN until a reset

    def reset(self, q0, qd0=None) -> None:
        """Start again at rest (or at ``qd0``) in ``q0`` (size 7, rad; rad/s), time 0."""
        q0 = check_q(q0, "q0")
        qd0 = np.zeros(_N) if qd0 is None else check_q(qd0, "qd0")
        self._require()
        self._steps, self._diverged = 0, False
        self._start(q0, qd0)

    def _start(self, q0, qd0) -> None:
        """(Re)initialise the FMU at (q0, qd0) at the time of the step count."""
        fmu = self._fmu
        if self._initialized:
            fmu.reset()
            self._initialized = False
        fmu.setupExperiment(startTime=self._steps * self.dt)
        start = (ctypes.c_double * (2 * _N + 1))(*q0, *qd0, self.dt)
        fmu.fmi2SetReal(fmu.component, self._vr_start, len(start), start)
        if self.damping is not None:
            b = (ctypes.c_double * _N)(*self.damping.tolist())
            fmu.fmi2SetReal(fmu.component, self._vr_damping, _N, b)
            if self._vr_gear_viscous is not None:
                fmu.fmi2SetReal(fmu.component, self._vr_gear_viscous, _N, (ctypes.c_double * _N)())
        if self._vr_stops is not None:
            stops = (ctypes.c_double * (2 * _N + 1))(1.0, *self._model.q_min, *self._model.q_max)
            fmu.fmi2SetReal(fmu.component, self._vr_stops, 2 * _N + 1, stops)
        if self.payload is not None:
            mass, offset = self.payload
            load = (ctypes.c_double * 4)(mass, *offset.tolist())
            fmu.fmi2SetReal(fmu.component, self._vr_payload, 4, load)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        self._initialized = True

    def set_damping(self, b) -> None:
        """The joints' viscous damping b (7,), N m s/rad (>= 0; with drives the gears' viscous
        friction included, which the FMU's ``gear_viscous`` then leaves to it): the FMU's
        ``damping`` parameters, from the next tick on (an initialised FMU restarts at its state, as at a stop). Its
        Co-Simulation step integrates the damping exactly, half a step on either side of the RK4
        step (fmu/src/solver.c), as the ideal plant does: the same bits."""
        b = check_damping(b)
        if self.damping is not None and np.array_equal(b, self.damping):
            return  # as it is: no restart (the envs set it at every reset)
        self.damping = b
        if self._initialized and not self._diverged:
            self._start(*self.state())

    def set_payload(self, mass, offset) -> None:
        """The payload point mass (kg, >= 0) at ``offset`` (3,) in frame 7, m: the FMU's
        ``payload_mass`` and ``payload_offset`` parameters, checked as the model checks them
        (``Model.replace``), from the next tick on (an initialised FMU restarts at its state, as
        at a stop); the dynamics are those of an FMU built for the model with that payload."""
        checked = self._model.replace(payload_mass=mass, payload_offset=offset)
        payload = (float(checked.payload_mass), np.array(checked.payload_offset, dtype=np.float64))
        if self.payload is not None and payload[0] == self.payload[0] and np.array_equal(payload[1], self.payload[1]):
            return  # as it is: no restart (the envs set it at every reset)
        self.payload = payload
        if self._initialized and not self._diverged:
            self._start(*self.state())

    def step(self, tau) -> None:
        """Advance one ``dt`` with ``tau`` (size 7, N m) held."""
        tau = np.asarray(tau, dtype=np.float64)
        if tau.shape != (_N,):
            raise Cobot7ValueError(f"tau: expected shape (7,), got {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise Cobot7ValueError(f"tau: contains NaN or inf: {tau.tolist()}")
        fmu = self._require(initialized=True)
        if self._diverged:
            return
        start = self.state()[0] if self._qd_limit is not None else None
        self._tau[:] = tau.tolist()
        fmu.fmi2SetReal(fmu.component, self._vr_tau, _N, self._tau)
        try:
            # The communication point from the step count, like the FMU's own time: no drift.
            fmu.fmi2DoStep(fmu.component, self._steps * self.dt, self.dt, 1)
        except self._call_error:  # the step's only error in this sequence: the solution diverged
            self._diverged = True  # reported as MuJoCo's is: a NaN state until the next reset
            return
        self._steps += 1
        if self._qd_limit is not None and start is not None:
            q, qd = self.state()
            if hold_speed_limit(self._qd_limit, self.dt, start, q, qd).any():
                self._start(q, qd)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd), copies, rad and rad/s."""
        fmu = self._require(initialized=True)
        if self._diverged:
            return np.full(_N, np.nan), np.full(_N, np.nan)
        fmu.fmi2GetReal(fmu.component, self._vr_state, 2 * _N, self._x)
        x = np.frombuffer(self._x, dtype=np.float64).copy()  # type: ignore[call-overload]  # a ctypes array is a buffer
        return x[:_N], x[_N:]

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def close(self) -> None:
        """Terminate and free the instance, unload the library, remove the unzipped FMU.
        Idempotent."""
        fmu, self._fmu = getattr(self, "_fmu", None), None
        if fmu is not None:
            with contextlib.suppress(Exception):  # an instance that an error terminated already
                if self._initialized and not self._diverged:  # a diverged step terminated it
                    fmu.terminate()
            fmu.freeInstance()
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            self._tmp = None

    def _require(self, initialized: bool = False):
        if self._fmu is None:
            raise PlantClosedError("FmuPlant: closed")
        if initialized and not self._initialized:
            raise PlantNotResetError("FmuPlant: call reset(q0) first")
        return self._fmu

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        with contextlib.suppress(Exception):  # at interpreter exit, what close() needs may be gone
            self.close()
