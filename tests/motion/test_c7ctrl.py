"""csrc/c7ctrl.c, the paper's controller in plain C (path eq. 26, IK, CLIK eq. 18-19, computed
torque eq. 25), against the Python implementation it mirrors. The C files are compiled here with
the system C compiler into a temporary shared library and called through ctypes."""
from __future__ import annotations

import ctypes
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cobot7_env.experiments.reproduce import pose_of, run_dynamic, run_kinematic
from cobot7_env.motion.cases import CASE_POINTS, CASES, SPEC_START_Q_DEG, paper_case, start_configuration
from cobot7_env.motion.clik import ClikConfig, _pack_opts
from cobot7_env.motion.control import KD_DEFAULT, KP_DEFAULT, ComputedTorqueController
from cobot7_env.motion.trajectory import TOOL_DOWN, Arc, Line, Trajectory
from cobot7_env.plants.base import make_plant
from cobot7_env.plants.ideal import IdealPlant

from ..conftest import random_q

CSRC = Path(__file__).resolve().parents[2] / "cobot7_env" / "csrc"
SOURCES = ("c7ctrl.c", "c7clik.c", "c7dyn.c")
DT = 1e-3
NJ = 7


def _codes() -> dict[str, int]:
    """The C7_OK / C7_ERR_* codes as the headers define them."""
    text = "".join((CSRC / h).read_text() for h in ("c7dyn.h", "c7clik.h", "c7ctrl.h"))
    return {m[1]: int(m[2]) for m in re.finditer(r"#define\s+(C7_(?:OK|ERR_\w+))\s+(\d+)", text)}


CODES = _codes()
OK = CODES["C7_OK"]
PTR = ctypes.c_void_p
D = ctypes.c_double


class CPath(ctypes.Structure):
    """struct c7_path of c7ctrl.h."""
    _fields_ = [("kind", ctypes.c_int), ("a", D * 3), ("b", D * 3), ("centre", D * 3), ("radius", D),
                ("e1", D * 3), ("e2", D * 3), ("s0", D), ("s1", D), ("t_f", D),
                ("eta2_start", D * 3), ("eta2_end", D * 3)]


def c_path(traj: Trajectory) -> CPath:
    cp = CPath()
    path = traj.path
    if isinstance(path, Line):
        cp.kind = 1
        cp.a[:], cp.b[:] = path.start.tolist(), path.end.tolist()
    else:
        cp.kind = 2
        cp.centre[:], cp.radius = path.center.tolist(), path.radius
        cp.e1[:], cp.e2[:] = path.e1.tolist(), path.u.tolist()
        cp.s0, cp.s1 = path.s_range
    cp.t_f = traj.t_f
    cp.eta2_start[:], cp.eta2_end[:] = traj.eta2_start.tolist(), traj.eta2_end.tolist()
    return cp


def ptr(a):
    """The address of a C-contiguous float64 array (None -> NULL)."""
    if a is None:
        return None
    assert a.dtype == np.float64 and a.flags.c_contiguous
    return a.ctypes.data


def f64(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).copy()


@pytest.fixture(scope="module")
def lib(tmp_path_factory, c_compiler):
    out = tmp_path_factory.mktemp("c7ctrl") / "libc7ctrl.so"
    subprocess.run([c_compiler, "-std=c99", "-O2", "-fPIC", "-shared", *[str(CSRC / s) for s in SOURCES],
                    "-o", str(out), "-lm"], check=True, capture_output=True)
    so = ctypes.CDLL(str(out))
    so.c7_path_sample.argtypes = [ctypes.POINTER(CPath), D, PTR, PTR, PTR]
    so.c7_reference_length.argtypes = [ctypes.POINTER(CPath), D, ctypes.POINTER(ctypes.c_long)]
    so.c7_solve_ik.argtypes = [PTR, PTR, PTR, PTR, PTR, D, ctypes.c_int, D, PTR]
    so.c7_reference.argtypes = [PTR, PTR, ctypes.POINTER(CPath), PTR, D, ctypes.c_long, PTR, PTR, PTR]
    so.c7_computed_torque.argtypes = [PTR] * 10 + [ctypes.POINTER(ctypes.c_int)]
    for name in ("c7_path_sample", "c7_reference_length", "c7_solve_ik", "c7_reference", "c7_computed_torque"):
        getattr(so, name).restype = ctypes.c_int
    return so


@pytest.fixture(scope="module")
def params(model) -> np.ndarray:
    return f64(model.c_params())


def opts_of(model, config: ClikConfig) -> np.ndarray:
    """The option vector clik.py packs for the compiled step (a writable copy)."""
    return f64(_pack_opts(model, config))


# --- the C calls, numpy in and out ----------------------------------------------------------------

def sample(lib, cp: CPath, t: float):
    e, ed, edd = np.empty(6), np.empty(6), np.empty(6)
    rc = lib.c7_path_sample(ctypes.byref(cp), t, ptr(e), ptr(ed), ptr(edd))
    assert rc == OK
    return e, ed, edd


def reference_length(lib, cp: CPath, dt: float) -> tuple[int, int]:
    n = ctypes.c_long(-1)
    return lib.c7_reference_length(ctypes.byref(cp), dt, ctypes.byref(n)), n.value


def reference(lib, params, opts, cp: CPath, q0, dt: float, n: int):
    Q, QD, QDD = np.empty((n, NJ)), np.empty((n, NJ)), np.empty((n, NJ))
    q0 = f64(q0)  # held: the address must outlive the call
    rc = lib.c7_reference(ptr(params), ptr(opts), ctypes.byref(cp), ptr(q0), dt, n, ptr(Q), ptr(QD), ptr(QDD))
    return rc, Q, QD, QDD


def solve_ik(lib, params, opts, position, eta2, seed, tol=1e-12, max_iter=200, margin=1e-3):
    q = np.full(NJ, np.nan)
    position, eta2, seed = f64(position), f64(eta2), f64(seed)  # held: the addresses must outlive the call
    rc = lib.c7_solve_ik(ptr(params), ptr(opts), ptr(position), ptr(eta2), ptr(seed), tol, max_iter, margin, ptr(q))
    return rc, q


def torque(lib, params, q, qd, q_d, qd_d, qdd_d, kp, kd, tau_max):
    tau, sat = np.full(NJ, np.nan), ctypes.c_int(-1)
    args = [f64(x) if x is not None else None for x in (q, qd, q_d, qd_d, qdd_d, kp, kd, tau_max)]
    rc = lib.c7_computed_torque(ptr(params), *[ptr(a) for a in args], ptr(tau), ctypes.byref(sat))
    return rc, tau, bool(sat.value)


# --- fixtures shared by the comparisons -----------------------------------------------------------

@pytest.fixture(scope="module")
def kinematic(model):
    """run_kinematic of both cases (with the null space), computed once."""
    return {case: run_kinematic(model, case) for case in CASES}


@pytest.fixture(scope="module")
def c_reference(lib, model, params, kinematic):
    """c7_solve_ik + c7_reference of both cases, as the controller FMU will compute them."""
    out = {}
    opts = opts_of(model, ClikConfig())
    for case in CASES:
        traj, cp = paper_case(case), c_path(paper_case(case))
        rc, q0 = solve_ik(lib, params, opts, CASE_POINTS[case][0], TOOL_DOWN, np.radians(SPEC_START_Q_DEG[case]))
        assert rc == OK
        rc, n = reference_length(lib, cp, DT)
        assert rc == OK and n == len(traj.times(DT)) == len(kinematic[case]["t"])
        rc, Q, QD, QDD = reference(lib, params, opts, cp, q0, DT, n)
        assert rc == OK
        out[case] = (Q, QD, QDD)
    return out


# --- the path -------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("yaw_change", [0.0, 0.7])
def test_path_sample_equals_trajectory_sample(lib, case, yaw_change):
    traj = paper_case(case, yaw_change)
    cp = c_path(traj)
    t = np.concatenate([np.linspace(-0.5, traj.t_f + 0.5, 1201), traj.times(DT)[::37], [0.0, traj.t_f],
                        traj.times(DT)[:-1:53] + DT / 2])
    want = traj.sample(t)
    got = [np.array(x) for x in zip(*(sample(lib, cp, float(tk)) for tk in t))]
    for w, g in zip(want, got):
        scale = max(1.0, float(np.abs(w).max()))
        assert np.abs(g - w).max() <= 1e-14 * scale


def test_path_sample_arc_with_other_angles_and_negative_sweep(lib):
    traj = Trajectory(Arc.from_plane([0.4, 0.0, 0.4], 0.1, [0.3, 0.2, 1.0], 0.4, -4.0),
                      2.0, np.array([0.2, 0.3, 3.0]), np.array([-0.3, -0.1, 2.5]))
    cp = c_path(traj)
    t = np.linspace(-0.1, 2.1, 301)
    for w, g in zip(traj.sample(t), [np.array(x) for x in zip(*(sample(lib, cp, float(tk)) for tk in t))]):
        assert np.abs(g - w).max() <= 1e-14 * max(1.0, float(np.abs(w).max()))


@pytest.mark.parametrize("t_f,dt", [(3.0, 1e-3), (5.0, 1e-3), (1.0, 0.4), (1.0, 0.5), (0.25, 0.1), (2.0, 0.003)])
def test_reference_length_is_len_of_times(lib, t_f, dt):
    traj = Trajectory(Line(CASE_POINTS["line"][0], CASE_POINTS["line"][1]), t_f)
    rc, n = reference_length(lib, c_path(traj), dt)
    assert rc == OK and n == len(traj.times(dt))


def test_default_options_vector_layout(model):
    """What the controller FMU packs without Python: the c7clik.h offsets (equal to the binding's)
    filled from docs/model.md#gains as clik.py's _pack_opts does for ClikConfig()."""
    text = (CSRC / "c7clik.h").read_text()
    offsets = {m[1]: int(m[2]) for m in re.finditer(r"#define\s+C7_(CLIK_\w+)\s+(\d+)", text)}
    from cobot7_env import _c7
    assert offsets == {name: getattr(_c7, name) for name in offsets} and len(offsets) == 11
    want = np.zeros(offsets["CLIK_NOPTS"])
    want[0:6] = 100.0                              # K = 100 I_6 (1/s)
    want[6] = 20.0                                 # alpha
    want[7:14] = 1.0                               # c: one JointMidrange, weight 1, weights None
    want[14:21], want[21:28] = model.q_min, model.q_max
    want[28] = 1.0                                 # null space on
    want[29], want[30] = 0.01, 0.05                # DLS threshold and lambda_max
    assert np.array_equal(opts_of(model, ClikConfig()), want)  # HAS_W = 0, W_inv zeros


# --- IK -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES)
def test_solve_ik_equals_start_configuration(lib, model, params, case):
    rc, q = solve_ik(lib, params, opts_of(model, ClikConfig()), CASE_POINTS[case][0], TOOL_DOWN,
                     np.radians(SPEC_START_Q_DEG[case]))
    assert rc == OK
    assert np.abs(q - start_configuration(model, case)).max() <= 1e-12


def test_solve_ik_ignores_the_controllers_gain_and_null_space(lib, model, params):
    """solve_ik always runs K = 1 without the null space: other CLIK options give the same q."""
    opts = opts_of(model, ClikConfig(K=np.arange(1.0, 7.0), alpha=5.0, W=np.diag(np.arange(1.0, 8.0))))
    rc, q = solve_ik(lib, params, opts, CASE_POINTS["line"][0], TOOL_DOWN, np.radians(SPEC_START_Q_DEG["line"]))
    assert rc == OK and np.abs(q - start_configuration(model, "line")).max() <= 1e-12


# --- the CLIK reference ---------------------------------------------------------------------------

@pytest.mark.parametrize("case", CASES)
def test_reference_equals_run_kinematic(c_reference, kinematic, case):
    Q, QD, QDD = c_reference[case]
    k = kinematic[case]
    assert np.abs(Q - k["q"]).max() <= 1e-12
    assert np.abs(QD - k["qd"]).max() <= 1e-11
    assert np.abs(QDD - k["qdd"]).max() <= 1e-9


def test_reference_without_null_space_equals_run_kinematic(lib, model, params):
    """The null-space switch of the options vector (the line, from the case's start)."""
    q0 = start_configuration(model, "line")
    k = run_kinematic(model, "line", null_space=False, q0=q0)
    cp = c_path(paper_case("line"))
    rc, Q, QD, QDD = reference(lib, params, opts_of(model, ClikConfig(null_space=False)), cp, q0, DT, len(k["t"]))
    assert rc == OK
    assert np.abs(Q - k["q"]).max() <= 1e-12 and np.abs(QD - k["qd"]).max() <= 1e-11
    assert np.abs(QDD - k["qdd"]).max() <= 1e-9
    assert np.abs(Q[-1] - run_kinematic(model, "line", q0=q0)["q"][-1]).max() > 1e-6  # the switch matters


# --- computed torque ------------------------------------------------------------------------------

def test_computed_torque_equals_controller(lib, model, params):
    rng = np.random.default_rng(25)
    qs = random_q(model, 200, seed=26)
    n_sat = 0
    for i, q in enumerate(qs):
        scale = [0.1, 1.0, 10.0][i % 3]  # from well inside the torque limits to far beyond them
        qd, q_d = scale * rng.normal(size=NJ), q + 0.1 * scale * rng.normal(size=NJ)
        qd_d, qdd_d = scale * rng.normal(size=NJ), scale * rng.normal(size=NJ)
        kp, kd = (KP_DEFAULT, KD_DEFAULT) if i % 2 else (rng.uniform(0, 500, NJ), rng.uniform(0, 50, NJ))
        ctl = ComputedTorqueController(model, kp, kd)
        ctl.set_goal(q_d, qd_d, qdd_d)
        want = ctl.run_controller(q, qd)
        rc, tau, sat = torque(lib, params, q, qd, q_d, qd_d, qdd_d, ctl.kp, ctl.kd, model.tau_max)
        assert rc == OK and sat == ctl.saturated
        assert np.abs(tau - want).max() <= 1e-12 * max(1.0, float(np.abs(want).max()))
        n_sat += sat
        # tau_max NULL: the unsaturated torque (saturate=False)
        rc, tau, sat = torque(lib, params, q, qd, q_d, qd_d, qdd_d, ctl.kp, ctl.kd, None)
        raw = ComputedTorqueController(model, kp, kd, saturate=False)
        raw.set_goal(q_d, qd_d, qdd_d)
        want = raw.run_controller(q, qd)
        assert rc == OK and not sat
        assert np.abs(tau - want).max() <= 1e-12 * max(1.0, float(np.abs(want).max()))
    assert 20 < n_sat < 180  # both branches exercised


def test_closed_loop_line_tracks_as_run_dynamic(lib, model, params, c_reference, kinematic):
    """The C controller (reference + eq. 25) on the ideal plant, ticked from Python as run_dynamic does."""
    Q_d, QD_d, QDD_d = c_reference["line"]
    cp = c_path(paper_case("line"))
    n = len(Q_d)
    plant = make_plant("ideal", model, dt=DT)
    plant.reset(Q_d[0])
    kp, kd = np.full(NJ, KP_DEFAULT), np.full(NJ, KD_DEFAULT)
    Q, eta_d, saturated = np.empty((n, NJ)), np.empty((n, 6)), 0
    for k in range(n):
        q, qd = plant.state()
        Q[k] = q
        eta_d[k] = sample(lib, cp, k * DT)[0]
        rc, tau, sat = torque(lib, params, q, qd, Q_d[k], QD_d[k], QDD_d[k], kp, kd, model.tau_max)
        assert rc == OK
        saturated += sat
        if k < n - 1:
            plant.step(tau)
    err_c = np.linalg.norm(pose_of(model, Q)[:, :3] - eta_d[:, :3], axis=1).max()
    py = run_dynamic("line", IdealPlant(model), model=model, kinematic=kinematic["line"])
    err_py = np.linalg.norm(py["eta"][:, :3] - py["eta_d"][:, :3], axis=1).max()
    assert saturated == py["saturated_ticks"] == 0
    assert abs(err_c - err_py) <= 1e-9
    assert np.abs(Q - py["q"]).max() <= 1e-10


# --- bad inputs -----------------------------------------------------------------------------------

def test_bad_inputs_return_error_codes(lib, model, params):
    E = CODES
    opts = opts_of(model, ClikConfig())
    traj = paper_case("line")
    cp = c_path(traj)
    e, ed = np.empty(6), np.empty(6)
    # the path
    assert lib.c7_path_sample(None, 0.0, ptr(e), ptr(ed), None) == E["C7_ERR_NULL"]
    assert lib.c7_path_sample(ctypes.byref(cp), 0.0, None, ptr(ed), None) == E["C7_ERR_NULL"]
    assert lib.c7_path_sample(ctypes.byref(cp), float("nan"), ptr(e), ptr(ed), None) == E["C7_ERR_INPUT"]
    for field, value, code in [("t_f", 0.0, "C7_ERR_ARG"), ("t_f", -1.0, "C7_ERR_ARG"), ("t_f", np.inf, "C7_ERR_INPUT"),
                               ("kind", 7, "C7_ERR_ARG")]:
        bad = c_path(traj)
        setattr(bad, field, value)
        assert lib.c7_path_sample(ctypes.byref(bad), 0.0, ptr(e), ptr(ed), None) == E[code], field
    bad = c_path(traj)
    bad.a[1] = float("nan")
    assert lib.c7_path_sample(ctypes.byref(bad), 0.0, ptr(e), ptr(ed), None) == E["C7_ERR_INPUT"]
    bad = c_path(traj)
    bad.eta2_end[0] = float("inf")
    assert lib.c7_path_sample(ctypes.byref(bad), 0.0, ptr(e), ptr(ed), None) == E["C7_ERR_INPUT"]
    circle = paper_case("circle")
    for field, value in [("radius", 0.0), ("s1", 0.0), ("s1", 7.0)]:
        bad = c_path(circle)
        setattr(bad, field, value)
        assert lib.c7_path_sample(ctypes.byref(bad), 0.0, ptr(e), ptr(ed), None) == E["C7_ERR_ARG"], field
    bad = c_path(circle)
    bad.e2[0] += 1e-6  # not orthonormal
    assert lib.c7_path_sample(ctypes.byref(bad), 0.0, ptr(e), ptr(ed), None) == E["C7_ERR_ARG"]
    # the reference length: dt beyond t_f / 2, below the shortest duration, not finite
    for dt, code in [(2.0, "C7_ERR_ARG"), (1e-7, "C7_ERR_ARG"), (0.0, "C7_ERR_ARG"), (float("nan"), "C7_ERR_INPUT")]:
        assert reference_length(lib, cp, dt)[0] == E[code], dt
    # IK
    seed, A = np.radians(SPEC_START_Q_DEG["line"]), CASE_POINTS["line"][0]
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed)[0] == OK
    nan_seed = seed.copy()
    nan_seed[3] = np.nan
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, nan_seed)[0] == E["C7_ERR_INPUT"]
    assert solve_ik(lib, params, opts, [np.nan, 0, 0], TOOL_DOWN, seed)[0] == E["C7_ERR_INPUT"]
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed, tol=np.nan)[0] == E["C7_ERR_INPUT"]
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed, tol=0.0)[0] == E["C7_ERR_ARG"]
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed, max_iter=0)[0] == E["C7_ERR_ARG"]
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed, margin=-1e-3)[0] == E["C7_ERR_ARG"]
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed, margin=3.1)[0] == E["C7_ERR_ARG"]
    assert solve_ik(lib, params, opts, A, [0.0, np.pi / 2, 0.0], seed)[0] == E["C7_ERR_SINGULAR_PITCH"]
    assert solve_ik(lib, params, opts, [2.0, 0.0, 0.3], TOOL_DOWN, seed)[0] == E["C7_ERR_IK"]  # beyond reach
    assert solve_ik(lib, params, opts, A, TOOL_DOWN, seed, max_iter=2)[0] == E["C7_ERR_IK"]  # not converged
    nan_p, nan_o = params.copy(), opts.copy()
    nan_p[40], nan_o[3] = np.nan, np.nan
    assert solve_ik(lib, nan_p, opts, A, TOOL_DOWN, seed)[0] == E["C7_ERR_INPUT"]
    assert solve_ik(lib, params, nan_o, A, TOOL_DOWN, seed)[0] == E["C7_ERR_INPUT"]
    q, A, down = np.empty(NJ), f64(A), f64(TOOL_DOWN)
    assert lib.c7_solve_ik(None, ptr(opts), ptr(A), ptr(down), ptr(seed), 1e-12, 200, 1e-3, ptr(q)) == E["C7_ERR_NULL"]
    assert lib.c7_solve_ik(ptr(params), ptr(opts), ptr(A), ptr(down), ptr(seed), 1e-12, 200, 1e-3,
                           None) == E["C7_ERR_NULL"]
    # the reference: n too small / too large, q0 outside the limits or not finite, NULL, bad path
    q0 = start_configuration(model, "line")
    n = len(traj.times(DT))
    for bad_n in (0, 2, n - 1, n + 1):
        assert reference(lib, params, opts, cp, q0, DT, bad_n)[0] == E["C7_ERR_ARG"], bad_n
    out = np.empty((n, NJ))
    assert lib.c7_reference(ptr(params), ptr(opts), ctypes.byref(cp), ptr(q0), DT, n, ptr(out), None,
                            ptr(out)) == E["C7_ERR_NULL"]
    assert lib.c7_reference(ptr(params), None, ctypes.byref(cp), ptr(q0), DT, n, ptr(out), ptr(out),
                            ptr(out)) == E["C7_ERR_NULL"]
    outside = q0.copy()
    outside[1] = model.q_min[1] - 1e-3
    assert reference(lib, params, opts, cp, outside, DT, n)[0] == E["C7_ERR_LIMITS"]
    assert reference(lib, params, opts, cp, np.full(NJ, np.nan), DT, n)[0] == E["C7_ERR_INPUT"]
    assert reference(lib, params, opts, cp, q0, np.nan, n)[0] == E["C7_ERR_INPUT"]
    assert reference(lib, params, nan_o, cp, q0, DT, n)[0] == E["C7_ERR_INPUT"]
    bad = c_path(traj)
    bad.t_f = 0.0
    assert reference(lib, params, opts, bad, q0, DT, n)[0] == E["C7_ERR_ARG"]
    # a start far from the path's start: CLIK swings the arm and leaves the joint limits
    far = np.array(model.q_min + 0.02)
    assert reference(lib, params, opts, cp, far, DT, n)[0] in (E["C7_ERR_LIMITS"], E["C7_ERR_NONFINITE"],
                                                               E["C7_ERR_SINGULAR_PITCH"])
    # computed torque
    z, lim = np.zeros(NJ), model.tau_max
    kp, kd = np.full(NJ, KP_DEFAULT), np.full(NJ, KD_DEFAULT)
    assert torque(lib, params, q0, z, q0, z, z, kp, kd, lim)[0] == OK
    for i in range(8):  # each vector input in turn NaN
        args = [q0, z, q0, z, z, kp, kd, lim]
        args[i] = np.full(NJ, np.nan)
        assert torque(lib, params, *args)[0] == E["C7_ERR_INPUT"], i
    assert torque(lib, nan_p, q0, z, q0, z, z, kp, kd, lim)[0] == E["C7_ERR_INPUT"]
    assert torque(lib, params, q0, z, q0, z, z, -kp, kd, lim)[0] == E["C7_ERR_ARG"]
    assert torque(lib, params, q0, z, q0, z, z, kp, -kd, lim)[0] == E["C7_ERR_ARG"]
    assert torque(lib, params, q0, z, q0, z, z, kp, kd, -lim)[0] == E["C7_ERR_ARG"]
    tau = np.empty(NJ)
    assert lib.c7_computed_torque(ptr(params), None, ptr(z), ptr(q0), ptr(z), ptr(z), ptr(kp), ptr(kd), None,
                                  ptr(tau), None) == E["C7_ERR_NULL"]
    assert lib.c7_computed_torque(ptr(params), ptr(q0), ptr(z), ptr(q0), ptr(z), ptr(z), ptr(kp), ptr(kd), None,
                                  None, None) == E["C7_ERR_NULL"]


def test_codes_are_distinct():
    errors = {k: v for k, v in CODES.items() if k != "C7_OK"}
    assert len(set(errors.values())) == len(errors) and OK == 0 and 0 not in errors.values()
    assert {"C7_ERR_INPUT", "C7_ERR_ARG", "C7_ERR_IK", "C7_ERR_LIMITS"} <= set(CODES)


# every C core file (the env's and the FMUs' shared C: c7ref.c is the policy FMU's too), not the
# Python bindings (_c7*.c, whose Python headers are not -pedantic C99)
@pytest.mark.parametrize("source", sorted(p.name for p in CSRC.glob("c7*.c")))
def test_compiles_cleanly_with_all_warnings(tmp_path, c_compiler, source):
    proc = subprocess.run([c_compiler, "-Wall", "-Wextra", "-Werror", "-std=c99", "-pedantic", "-c",
                           str(CSRC / source), "-o", str(tmp_path / "core.o")], check=False, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr
