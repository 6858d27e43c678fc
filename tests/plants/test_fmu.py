"""FmuPlant (cobot7_env.plants.fmu): the FMU through FMPy with the plants' interface, step for
step equal to IdealPlant (the model's own RK4). The FMU is built by tests/export/test_fmu.py's
fixture; without fmpy or a C compiler these tests are skipped.
"""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model import Model
from cobot7_env.model import dynamics as dyn

from ..export.test_fmu import Q0, fmu_path  # noqa: F401 (fmu_path is a fixture)


def test_fmu_plant_interface(fmu_path):
    from cobot7_env.plants.fmu import FmuPlant
    from cobot7_env.plants.ideal import IdealPlant

    model = Model.default()
    plant, ideal = FmuPlant(fmu_path=fmu_path), IdealPlant(model)
    try:
        assert plant.dt == 1e-3
        for attempt in range(2):  # the second reset goes through fmi2Reset
            plant.reset(Q0)
            ideal.reset(Q0)
            tau = dyn.compute_gravity(model, Q0) + 0.5
            for _ in range(10):
                plant.step(tau)
                ideal.step(tau)
            q, qd = plant.state()
            q_i, qd_i = ideal.state()
            np.testing.assert_array_equal(q, q_i)
            np.testing.assert_array_equal(qd, qd_i)
        q[:] = 0.0
        assert not np.array_equal(plant.state()[0], q)  # state() returns copies
        with pytest.raises(ValueError, match="tau"):
            plant.step(np.full(7, np.nan))
        with pytest.raises(ValueError, match="shape"):
            plant.step(np.zeros(6))
    finally:
        plant.close()
        plant.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        plant.state()


def test_a_file_that_is_not_an_fmu_is_named(tmp_path):
    from cobot7_env.errors import FmuBuildError
    from cobot7_env.plants.fmu import FmuPlant

    bad = tmp_path / "broken.fmu"
    bad.write_bytes(b"not a zip archive")
    with pytest.raises(FmuBuildError, match="broken.fmu: not a readable FMU"):
        FmuPlant(fmu_path=bad)


def test_without_a_path_the_plant_loads_the_cached_fmu(fmu_path, tmp_path, monkeypatch):
    """FmuPlant() takes the model file's FMU from the user's cache (here: one copied there, so
    nothing is built), never from the installation."""
    import shutil

    from cobot7_env.export import fmu as fmu_tools
    from cobot7_env.plants.fmu import FmuPlant

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    cached = fmu_tools.cached_fmu_path()
    cached.parent.mkdir(parents=True)
    shutil.copy(fmu_path, cached)
    stamp = cached.stat().st_mtime_ns
    with FmuPlant() as plant:
        assert plant.fmu_path == cached and plant.guid == fmu_tools.fmu_guid(fmu_path)
        plant.reset(Q0)
        plant.step(np.zeros(7))
    assert cached.stat().st_mtime_ns == stamp


def test_limit_stops_are_the_fmus_own_and_equal_the_ideal_plants_until_a_contact(fmu_path):
    """limit_stops=True: the FMU's own stops (its parameter limit_stops = 1; no restart from a
    corrected state). Under random full torques: to the bit the ideal plant's trajectory up to the
    tick before the first contact (the same RK4; after it the ideal plant's stops act at the
    tick's end, the FMU's at the located event, tests/export/test_fmu_stops.py), every tick inside
    the limits (tolerance 0, as before: the event puts the joint on its limit), a joint on a limit
    at rest on it, contacts found, and the FMU's time runs on."""
    from cobot7_env.plants.fmu import FmuPlant
    from cobot7_env.plants.ideal import IdealPlant

    model, rng = Model.default(), np.random.default_rng(0)
    fmu, ideal = FmuPlant(fmu_path=fmu_path, limit_stops=True), IdealPlant(model, limit_stops=True)
    with fmu:
        for p in (fmu, ideal):
            p.reset(Q0)
        hits, contact = 0, False
        for _ in range(150):
            tau = rng.uniform(-1.0, 1.0, 7) * model.tau_max
            for _ in range(10):
                fmu.step(tau)
                ideal.step(tau)
                (q, qd), (qi, qdi) = fmu.state(), ideal.state()
                on = (q == model.q_min) | (q == model.q_max)
                contact = contact or bool(on.any() or np.any((qi == model.q_min) | (qi == model.q_max)))
                if not contact:
                    np.testing.assert_array_equal(q, qi)
                    np.testing.assert_array_equal(qd, qdi)
                assert np.all(q >= model.q_min) and np.all(q <= model.q_max)
                assert np.all(qd[on] == 0.0)
                hits += int(on.any())
        assert hits > 0 and fmu.time == pytest.approx(1.5, abs=1e-12)


def test_fmu_plants_in_threads_equal_a_serial_run(fmu_path):
    """FMPy changes the working directory to load the library: plants made in 4 threads at once
    leave it, and stdout and stderr, where they were (plants/quiet.py), with the serial numbers."""
    import os
    from concurrent.futures import ThreadPoolExecutor

    from cobot7_env.plants.fmu import FmuPlant

    where = [os.getcwd(), os.fstat(1).st_ino, os.fstat(2).st_ino]
    tau = np.linspace(-1.0, 1.0, 7)

    def run(_) -> np.ndarray:
        with FmuPlant(fmu_path=fmu_path) as plant:
            plant.reset(Q0)
            plant.step_many(tau, 20)
            return np.concatenate(plant.state())

    serial = run(None)
    with ThreadPoolExecutor(4) as ex:
        for x in ex.map(run, range(4)):
            np.testing.assert_array_equal(x, serial, strict=True)
    assert [os.getcwd(), os.fstat(1).st_ino, os.fstat(2).st_ino] == where


def test_a_diverging_step_is_a_nan_state_until_the_next_reset(fmu_path):
    """The FMU refuses a step whose solution runs away (fmi2Error); the plant reports it as MuJoCo's
    does, a NaN state until reset, which the envs end as a non-finite state."""
    from cobot7_env.plants.fmu import FmuPlant

    with FmuPlant(fmu_path=fmu_path) as plant:
        plant.reset(Q0)
        plant.step(np.full(7, 1e7))
        assert all(np.isnan(x).all() for x in plant.state())
        plant.step(np.zeros(7))  # no-op while diverged
        assert np.isnan(plant.state()[0]).all()
        plant.reset(Q0)
        np.testing.assert_array_equal(plant.state()[0], Q0)
        plant.step(np.zeros(7))
        assert np.isfinite(plant.state()[0]).all()


@pytest.mark.slow  # builds an FMU twice (issue 22 item 9: the fast lane within 2 min)
def test_a_models_fmu_is_built_once_into_the_cache_and_takes_its_payload_at_reset(tmp_path, monkeypatch, c_compiler):
    """FmuPlant(model) builds the model's FMU into the user's cache once (later plants load it),
    and set_payload gives the dynamics of the model with that payload (the ideal plant's, built
    for it) without a new FMU; a payload the model refuses changes nothing."""
    from cobot7_env.errors import ModelError
    from cobot7_env.export import fmu as fmu_tools
    from cobot7_env.plants.fmu import FmuPlant
    from cobot7_env.plants.ideal import IdealPlant

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    builds = []
    build = fmu_tools.build_fmu
    monkeypatch.setattr(fmu_tools, "build_fmu", lambda *a, **k: builds.append(a) or build(*a, **k))
    model = Model.default()
    with FmuPlant(model):
        pass
    assert len(builds) == 1
    offset = np.array([0.01, -0.02, 0.05])
    tau = dyn.compute_gravity(model, Q0) + 0.3
    with FmuPlant(model) as plant:
        assert len(builds) == 1 and plant.fmu_path == fmu_tools.cached_fmu_path(model)
        assert plant.fmu_path.is_relative_to(tmp_path)
        for mass in (1.5, 0.0, 1.5):
            plant.set_payload(mass, offset)
            with IdealPlant(model.replace(payload_mass=mass, payload_offset=offset)) as ideal:
                for p in (plant, ideal):
                    p.reset(Q0)
                    for _ in range(20):
                        p.step(tau)
                np.testing.assert_array_equal(np.concatenate(plant.state()), np.concatenate(ideal.state()))
        before = plant.state()
        with pytest.raises(ModelError, match="payload_mass"):
            plant.set_payload(-1.0, offset)
        assert plant.payload[0] == 1.5 and all(np.array_equal(a, b) for a, b in zip(plant.state(), before))


DEAD_LOGGER = """
import sys
import numpy as np
import fmpy
from cobot7_env.model import Model
from cobot7_env.plants.fmu import FmuPlant

fmpy.simulate_fmu(sys.argv[1], stop_time=0.01, logger=lambda *args: None)  # FMPy's proxy now calls it
plant = FmuPlant(Model.default(), fmu_path=sys.argv[1])
plant.reset(np.zeros(7))
plant.step(np.full(7, 1e9))  # diverges: the FMU logs an error
print("nan state:", bool(np.isnan(plant.state()[0]).all()))
plant.close()
"""


def test_a_log_message_after_fmpys_simulate_fmu_with_a_logger_does_not_crash(fmu_path):
    """fmpy.simulate_fmu(logger=f) points FMPy's process-wide logger proxy at f, freed when it
    returns; the plant's instance has its own callbacks, so its next log message (a diverged step)
    prints instead of calling freed memory (it was a segfault, rc -11)."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", DEAD_LOGGER, str(fmu_path)], capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "[ERROR] fmi2DoStep: the solution diverged" in proc.stdout and "nan state: True" in proc.stdout
