"""``cobot7 fmu crosscheck`` (cobot7_env/export/crosscheck.py): the dynamics and controller FMUs
in the FMI cross-check layout, their references from the numpy reference model, FMPy's results;
FMPy's ``validate_repo`` finds no problem in it (it checks FMI 2.0), a re-simulation of every
FMU there (FMI 3.0 too) stays within the reference's tolerance, and each FMU's documentation/
holds the same files. The other platforms: test_crosscheck_platforms.py.

The repository is written once per module (~45 s here: the numpy reference of the dynamics is the
slow part, 4000 evaluations of the analytic dM/dq).
"""

from __future__ import annotations

import os
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.util import read_csv  # noqa: E402

from cobot7_env.errors import Cobot7ValueError  # noqa: E402
from cobot7_env.experiments.reproduce import run_kinematic  # noqa: E402
from cobot7_env.export import crosscheck as xc  # noqa: E402
from cobot7_env.export import crosscheck_models as xm  # noqa: E402
from cobot7_env.model import Model  # noqa: E402
from cobot7_env.model import dynamics as dyn  # noqa: E402
from cobot7_env.motion.control import ComputedTorqueController  # noqa: E402

SLOW = pytest.mark.slow  # the tests of the module's repository (its FMUs built, FMPy's results)
FILES = ("{m}.fmu", "{m}_in.csv", "{m}_ref.csv", "{m}_ref.opt", "ReadMe.txt")


#: The dynamics scenario's length in these tests: a quarter of the shipped 1 s (the numpy reference's
#: RK4 is most of the module's time); the same code writes the same files, shorter.
STOP_TIME = 0.25


@pytest.fixture(scope="module")
def repo(tmp_path_factory, c_compiler):
    out = tmp_path_factory.mktemp("xc")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(xm, "DYNAMICS_STOP_TIME", STOP_TIME)
        return out, xc.crosscheck(out)


def folders(out, name="*"):
    return sorted(out.glob(f"fmus/*/*/*/cobot7_env/*/{name}"))


@SLOW
def test_validate_repo_finds_no_problem_and_every_result_passed(repo):
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    out, problems = repo
    assert len(problems) == 6 and all(p is None for p in problems.values()), problems
    assert all((folder / "passed").is_file() for folder in problems)
    assert validate_repo(str(out)) == (6, 6, [])
    assert [(f.name, *f.parts[-6:-4]) for f in folders(out)] == [
        ("Cobot7Controller", "2.0", "cs"), ("Cobot7Dynamics", "2.0", "cs"), ("Cobot7Dynamics", "2.0", "me"),
        ("Cobot7Controller", "3.0", "cs"), ("Cobot7Dynamics", "3.0", "cs"), ("Cobot7Dynamics", "3.0", "me")]
    umask = os.umask(0)
    os.umask(umask)
    for f in folders(out):
        assert {p.name for p in f.iterdir()} == {n.format(m=f.name) for n in FILES}
        assert {p.stat().st_mode & 0o777 for p in f.iterdir()} == {0o666 & ~umask}  # written as open() would


@SLOW
def test_the_dynamics_reference_is_the_numpy_model(repo, monkeypatch):
    """_ref.csv's first rows again with every C function of the dynamics made to fail (so the
    reference cannot come from the C core the FMU is compiled from): the same numbers; and the C
    core's own rk4_step (an independent implementation) agrees with them to rounding."""
    out, _ = repo
    folder = folders(out, "Cobot7Dynamics")[0]
    ref, tau_in = read_csv(str(folder / "Cobot7Dynamics_ref.csv")), read_csv(str(folder / "Cobot7Dynamics_in.csv"))
    model = Model.default()
    q_names = [f"q[{i}]" for i in range(1, 8)]
    expected = np.column_stack([ref["time"], *[ref[n] for n in q_names]])[:3]
    tau = np.array([tau_in[f"tau[{i}]"][0] for i in range(1, 8)])
    q, qd = expected[0, 1:], np.zeros(7)
    for _ in range(round(xm.OUTPUT_INTERVAL / xm.STEP_SIZE)):
        q, qd = dyn.rk4_step(model, q, qd, tau, xm.STEP_SIZE)
    np.testing.assert_allclose(expected[1, 1:], q, rtol=0, atol=1e-13)

    def no_c(*args, **kwargs):
        raise AssertionError("the reference called the C core")

    for name in ("rk4_step", "forward_dynamics", "rnea", "mass_matrix", "compute_gravity", "compute_coriolis_matrix"):
        monkeypatch.setattr(dyn, name, no_c)
    monkeypatch.setattr(xm, "DYNAMICS_STOP_TIME", 2 * xm.OUTPUT_INTERVAL)
    tau_again, rows = xm.dynamics_scenario(model)
    np.testing.assert_array_equal(tau_again, tau)
    np.testing.assert_array_equal(rows, expected)
    assert ref["time"][-1] == STOP_TIME and min(np.ptp(ref[n]) for n in q_names) > 1e-3  # every joint moves


@SLOW
def test_the_controller_reference_is_the_python_controller(repo):
    """_ref.csv of the controller at every output time against ComputedTorqueController (the
    package's own controller, on the fast dynamics) toward run_kinematic's sample there; the
    torque changes, and saturates on some joint, within the path."""
    out, _ = repo
    folder = folders(out, "Cobot7Controller")[0]
    ref, inputs = read_csv(str(folder / "Cobot7Controller_ref.csv")), read_csv(str(folder / "Cobot7Controller_in.csv"))
    model = Model.default()
    kin = run_kinematic(model, "line")
    q = np.array([inputs[f"q_meas[{i}]"][0] for i in range(1, 8)])
    np.testing.assert_array_equal(q, kin["q"][0])
    assert all(inputs[f"qd_meas[{i}]"][0] == 0.0 for i in range(1, 8))
    ctl, saturated = ComputedTorqueController(model), False
    for row, t in enumerate(ref["time"]):
        k = round(t / xm.STEP_SIZE)
        ctl.set_goal(kin["q"][k], kin["qd"][k], kin["qdd"][k])
        expected = ctl.run_controller(q, np.zeros(7))
        saturated |= ctl.saturated
        np.testing.assert_allclose([ref[f"tau[{i}]"][row] for i in range(1, 8)], expected, rtol=0, atol=1e-9)
    assert saturated and ref["time"][-1] == kin["t"][-1]
    assert min(np.ptp(ref[f"tau[{i}]"]) for i in range(1, 7)) > 1e-3


@SLOW
def test_every_fmu_resimulated_is_within_the_reference_tolerance(repo):
    """The project's own check of what validate_repo skips (FMI 3.0): each FMU simulated again
    from its folder; Co-Simulation is the reference's RK4 and eq. (25) (to rounding), Model
    Exchange CVode at the _ref.opt RelTol (within 100 RelTol rad, the global error of a local
    tolerance: 6.7e-6 rad measured)."""
    out, _ = repo
    for folder in folders(out):
        cm = xm.MODELS[folder.name]
        ref = read_csv(str(folder / f"{cm.name}_ref.csv"))
        result = xc.simulate(folder)
        np.testing.assert_allclose(result[:, 0], ref["time"], atol=1e-12)
        err = np.abs(result[:, 1:] - np.column_stack([ref[n] for n in cm.outputs])).max()
        bound = 1e-9 if folder.parts[-5] == "cs" else 1e2 * xm.REL_TOL
        assert err <= bound, (folder, err)


@SLOW
def test_each_fmu_documents_its_cross_check_files(repo):
    """documentation/ of each FMU: the folder's _in.csv, _ref.csv and _ref.opt byte for byte, a
    ReadMe of its interfaces and an index.html that links every file."""
    out, _ = repo
    for folder in folders(out):
        with zipfile.ZipFile(folder / f"{folder.name}.fmu") as zf:
            docs = {n.split("/", 1)[1]: zf.read(n) for n in zf.namelist() if n.startswith("documentation/")}
        for suffix in ("_in.csv", "_ref.csv", "_ref.opt"):
            assert docs[folder.name + suffix] == (folder / (folder.name + suffix)).read_bytes()
        index = docs.pop("index.html").decode()
        assert all(f'href="{n}"' in index for n in docs)
        assert b"Co-Simulation" in docs["ReadMe.txt"]


@SLOW
def test_the_fmus_with_their_documentation_pass_both_validators(repo):
    """FMPy's validate_fmu and fmutool -check on each filed FMU (documentation/ added), one per
    model and version (the CS and ME folders hold the same archive)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from fmpy.validation import validate_fmu

    out, _ = repo
    exe = shutil.which("fmutool", path=str(Path(sys.executable).parent)) or "fmutool"
    checked = set()
    for folder in folders(out):
        version = folder.parts[-6]
        if (folder.name, version) in checked:
            continue
        fmu = folder / f"{folder.name}.fmu"
        assert validate_fmu(str(fmu)) == [], fmu
        proc = subprocess.run([exe, "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=120,
                              check=False)
        log = proc.stdout + proc.stderr
        assert f"compliant with FMI-{version}" in log and "No semantic error" in log, log
        checked.add((folder.name, version))
    assert len(checked) == 4


def test_a_folder_outside_the_layout_is_refused(tmp_path):
    with pytest.raises(Cobot7ValueError, match="is not a cross-check model folder"):
        xc.simulate(tmp_path / "a" / "b" / "c" / "d" / "e" / "f" / "g")
    with pytest.raises(Cobot7ValueError, match="Cobot7Dynamics"):
        xc.simulate(tmp_path / "fmus" / "2.0" / "me" / "linux64" / "cobot7_env" / "0" / "Cobot7Controller")


def test_unknown_platforms_are_refused_before_anything_is_written(tmp_path):
    with pytest.raises(Cobot7ValueError, match="platforms = \\['solaris'\\]"):
        xc.crosscheck(tmp_path / "out", platforms=["solaris"])
    assert not (tmp_path / "out").exists()


def test_a_reference_is_computed_once_per_model_content():
    """crosscheck_models.reference: equal models (Model compares by identity) share one computation;
    another payload is another reference; the arrays handed back are read-only."""
    import dataclasses

    calls = []

    def scenario(model):
        calls.append(model)
        return np.zeros(7), np.full((2, 8), model.payload_mass)

    cm = dataclasses.replace(xm.MODELS["Cobot7Dynamics"], name="Counted", scenario=scenario)
    first = xm.reference(cm, Model.default())
    assert xm.reference(cm, Model.default()) is first and len(calls) == 1
    heavy = xm.reference(cm, Model.default().replace(payload_mass=2.0))
    assert len(calls) == 2 and heavy[1][0, 0] == 2.0 and first[1][0, 0] == 0.0
    with pytest.raises(ValueError):
        first[1][0, 0] = 1.0
