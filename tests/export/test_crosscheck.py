"""``cobot7 fmu crosscheck`` (cobot7_env/export/crosscheck.py): the dynamics FMU in the FMI
cross-check layout, its reference from the numpy dynamics, FMPy's results; FMPy's
``validate_repo`` finds no problem in it (it checks FMI 2.0), and a re-simulation of every FMU
there (FMI 3.0 too) stays within the reference's tolerance."""

from __future__ import annotations

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.util import read_csv  # noqa: E402

from cobot7_env.errors import Cobot7ValueError  # noqa: E402
from cobot7_env.export import crosscheck as xc  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.model import dynamics as dyn  # noqa: E402


@pytest.fixture(scope="module")
def repo(tmp_path_factory, c_compiler):
    out = tmp_path_factory.mktemp("xc")
    return out, xc.crosscheck(out)


def test_validate_repo_finds_no_problem_and_every_result_passed(repo):
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    out, problems = repo
    assert len(problems) == 4 and all(p is None for p in problems.values()), problems
    assert all((folder / "passed").is_file() for folder in problems)
    fmu_count, result_count, found = validate_repo(str(out))
    assert (fmu_count, result_count, found) == (4, 4, [])
    folders = sorted(out.glob("fmus/*/*/*/cobot7_env/*/Cobot7Dynamics"))
    assert [f.parts[-6:-4] for f in folders] == [("2.0", "cs"), ("2.0", "me"), ("3.0", "cs"), ("3.0", "me")]
    for f in folders:
        assert {p.name for p in f.iterdir()} == {
            "Cobot7Dynamics.fmu", "Cobot7Dynamics_in.csv", "Cobot7Dynamics_ref.csv",
            "Cobot7Dynamics_ref.opt", "ReadMe.txt"}


def test_the_reference_is_the_numpy_dynamics(repo):
    """_ref.csv is an RK4 of dyn.forward_dynamics written here again, under _in.csv's torque."""
    out, _ = repo
    folder = next(out.glob("fmus/2.0/cs/*/cobot7_env/*/Cobot7Dynamics"))
    ref, tau_in = read_csv(str(folder / "Cobot7Dynamics_ref.csv")), read_csv(str(folder / "Cobot7Dynamics_in.csv"))
    model = Model.default()
    tau = np.array([tau_in[n][0] for n in xc.TAU])
    q, qd = np.array([ref[n][0] for n in xc.Q]), np.zeros(7)
    h = xc.STEP_SIZE
    for _ in range(round(xc.OUTPUT_INTERVAL / h)):  # the first output interval, by hand
        f = lambda q, qd: (qd, dyn.forward_dynamics(model, q, qd, tau))  # noqa: E731
        k1 = f(q, qd)
        k2 = f(q + h / 2 * k1[0], qd + h / 2 * k1[1])
        k3 = f(q + h / 2 * k2[0], qd + h / 2 * k2[1])
        k4 = f(q + h * k3[0], qd + h * k3[1])
        q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    np.testing.assert_allclose([ref[n][1] for n in xc.Q], q, rtol=0, atol=1e-12)
    assert min(np.ptp(ref[n]) for n in xc.Q) > 0.1  # every joint moves


def test_every_fmu_resimulated_is_within_the_reference_tolerance(repo):
    """The project's own check of what validate_repo skips (FMI 3.0): each FMU simulated again
    from its folder; Co-Simulation is the reference's RK4 (to rounding), Model Exchange CVode at
    the _ref.opt RelTol (within 100 RelTol rad, the global error of a local tolerance: 6.7e-6 rad
    measured)."""
    out, _ = repo
    for folder in sorted(out.glob("fmus/*/*/*/cobot7_env/*/Cobot7Dynamics")):
        ref = read_csv(str(folder / "Cobot7Dynamics_ref.csv"))
        result = xc.simulate(folder)
        np.testing.assert_allclose(result[:, 0], ref["time"], atol=1e-12)
        err = np.abs(result[:, 1:] - np.column_stack([ref[n] for n in xc.Q])).max()
        bound = 1e-12 if folder.parts[-5] == "cs" else 1e2 * xc.REL_TOL
        assert err <= bound, (folder, err)


def test_a_folder_outside_the_layout_is_refused(tmp_path):
    with pytest.raises(Cobot7ValueError, match="is not a cross-check model folder"):
        xc.simulate(tmp_path / "a" / "b" / "c" / "d" / "e" / "f" / "g")
