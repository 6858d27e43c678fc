"""csrc/c7ref.c c7_task_reference, the env's joint reference (tasks/base.py make_reference), against
its numpy oracle (joint_reference_numpy: clik() at the knots, then hermite), to the bit, and its
refusals: the same exceptions, with the same messages, as the numpy pipeline."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import IKError, SingularOrientationError, TrajectoryError
from cobot7_env.model import kinematics as kin
from cobot7_env.model._core import _c7
from cobot7_env.motion.cases import CASE_POINTS, paper_case, start_configuration
from cobot7_env.motion.trajectory import TOOL_DOWN, Line, Trajectory
from cobot7_env.tasks import base
from cobot7_env.tasks.reach import ReachTask
from cobot7_env.tasks.track import random_reference
from tests.motion.test_clik import _pitch_singular_q


def _ticks(traj, dt=1e-3):
    return np.arange(base.check_reference_ticks("t_f", traj.t_f, dt) + 1) * dt


def _same_bits(ref, traj, q0, model):
    oracle = base.joint_reference_numpy(model, traj, q0, _ticks(traj, ref.dt))
    return all(a.tobytes() == b.tobytes() for a, b in zip((ref.q, ref.qd, ref.qdd), oracle))


def _c_code(model, traj, q0, dt=1e-3):
    """c7_task_reference's return code on (traj, q0) at ticks of dt."""
    t = _ticks(traj, dt)
    out = [np.empty((len(t), 7)) for _ in range(3)]
    return _c7.task_reference(model.c_params(), base.knot_clik_opts(model), base.reference_opts(model),
                              traj._c_path(), np.asarray(q0, np.float64), dt, *out, len(t))


@pytest.mark.parametrize("case", ["line", "circle"])
def test_the_paper_cases_references_are_the_numpy_pipelines_to_the_bit(model, case):
    q0 = start_configuration(model, case)
    ref = base.make_reference(model, paper_case(case), q0)
    assert _c_code(model, paper_case(case), q0) == 0  # the C path was taken
    assert _same_bits(ref, paper_case(case), q0, model)
    assert ref.n == round(paper_case(case).t_f / 1e-3) and np.abs(ref.qd).max() > 0.1  # a real motion


def test_random_track_references_are_the_numpy_pipelines_to_the_bit(model):
    for seed in range(20):
        q0, ref = random_reference(model, np.random.default_rng(seed), 1e-3)
        traj = ref.joint_solver.trajectory
        assert _c_code(model, traj, q0) == 0
        assert _same_bits(ref, traj, q0, model), seed


def test_reach_references_to_twenty_goals_are_the_numpy_pipelines_to_the_bit(model):
    task, rng, goals = ReachTask(model), np.random.default_rng(3), set()
    for _ in range(20):
        q0 = task.reset(rng)
        traj = task.reference.joint_solver.trajectory
        goals.add(tuple(task.goal))
        assert _c_code(model, traj, q0) == 0
        assert _same_bits(task.reference, traj, q0, model), task.goal
    assert len(goals) == 20


def test_another_tick_and_knot_step_are_the_numpy_pipelines_too(model):
    q0, traj = start_configuration(model, "line"), paper_case("line")
    ref = base.make_reference(model, traj, q0, dt=2e-3, knot_dt=0.013)
    oracle = base.joint_reference_numpy(model, traj, q0, _ticks(traj, 2e-3), 0.013)
    assert all(a.tobytes() == b.tobytes() for a, b in zip((ref.q, ref.qd, ref.qdd), oracle))


def _refusal(model, traj, q0):
    """(code, exception type, message) of make_reference on (traj, q0), after checking that the
    numpy oracle raises the same exception with the same message."""
    with pytest.raises(Exception) as got:
        base.make_reference(model, traj, q0)
    with pytest.raises(Exception) as oracle:
        base.joint_reference_numpy(model, traj, q0, _ticks(traj))
    assert type(got.value) is type(oracle.value) and str(got.value) == str(oracle.value)
    return _c_code(model, traj, q0), type(got.value), str(got.value)


def test_clik_leaving_the_limits_is_refused_as_clik_refuses_it(model):
    q0 = start_configuration(model, "line")
    ref = base.make_reference(model, paper_case("line"), q0)
    j = int(np.argmax(ref.q.max(axis=0) - q0))  # the joint that rises most along the path
    q_max = model.q_max.copy()
    q_max[j] = 0.5 * (q0[j] + ref.q[:, j].max())  # crossed halfway along its rise
    code, kind, message = _refusal(model.replace(q_max=q_max), paper_case("line"), q0)
    assert code == _c7.ERR_LIMITS and kind is IKError and f"joint {j + 1} left its limits" in message


def test_a_start_outside_the_limits_is_refused(model):
    q0 = start_configuration(model, "line").copy()
    q0[2] = model.q_max[2] + 0.01
    code, kind, message = _refusal(model, paper_case("line"), q0)
    assert code == _c7.ERR_LIMITS and kind is IKError and "q0: joint 3 is outside its limits" in message


def test_a_singular_orientation_is_refused_as_clik_refuses_it(model):
    q0 = _pitch_singular_q(model)
    p = kin.fk(model, q0)[:3, 3]
    code, kind, message = _refusal(model, Trajectory(Line(p, p), 1.0, TOOL_DOWN, TOOL_DOWN), q0)
    assert code == _c7.ERR_SINGULAR_PITCH and kind is SingularOrientationError
    assert message.startswith("CLIK at t = 0.000 s") and "90 deg" in message


def test_losing_the_path_is_refused_as_clik_refuses_it(model):
    q0 = start_configuration(model, "line") + np.r_[0.01, np.zeros(6)]  # ~5 mm off the path's start
    code, kind, message = _refusal(model, paper_case("line"), q0)
    assert code == _c7.ERR_TRACKING and kind is IKError and message.startswith("CLIK lost the path at t = 0.000 s")


def test_a_path_beyond_the_models_reach_is_refused_as_clik_refuses_it(model):
    short = model.replace(d=model.d * 0.5)  # the paper's line is beyond this arm's reach sphere
    code, kind, message = _refusal(short, paper_case("line"), short.q_mid)
    assert code == _c7.ERR_WORKSPACE and kind is TrajectoryError and "leaves the reachable workspace" in message


def test_too_short_a_path_for_two_knots_is_refused(model):
    start = CASE_POINTS["line"][0]
    traj = Trajectory(Line(start, start + [0.001, 0, 0]), 0.012)  # one knot of 10 ms: no two steps
    code, kind, message = _refusal(model, traj, start_configuration(model, "line"))
    assert code == _c7.ERR_ARG and issubclass(kind, ValueError) and message.startswith("dt: expected a step of at most")


def test_the_binding_checks_its_buffers(model):
    traj, q0 = paper_case("line"), start_configuration(model, "line")
    args = (model.c_params(), base.knot_clik_opts(model), base.reference_opts(model), traj._c_path(), q0, 1e-3)
    with pytest.raises(ValueError, match="q must hold 21 float64 values, got 7"):
        _c7.task_reference(*args, np.empty(7), np.empty(21), np.empty(21), 3)
    with pytest.raises(ValueError, match=r"q0\[0\] is not finite"):
        _c7.task_reference(*args[:4], np.full(7, np.nan), 1e-3, *(np.empty(21) for _ in range(3)), 3)
    with pytest.raises(ValueError, match="n must be >= 1, got 0"):
        _c7.task_reference(*args, np.empty(0), np.empty(0), np.empty(0), 0)


def test_a_tick_count_whose_buffer_size_overflows_is_refused_before_any_write():
    """n = 7^-1 mod 2^61: n * 7 float64 values wrap to 8 bytes, the size of a 1-value buffer, so a
    size check done in Py_ssize_t passed and the C wrote n * 7 values into it (a segfault). Run in
    a child: before the bound, the child died of the write."""
    import subprocess
    import sys

    code = """if True:
        import numpy as np
        from cobot7_env.model import Model
        from cobot7_env.model._core import _c7
        from cobot7_env.motion.cases import paper_case, start_configuration
        from cobot7_env.tasks import base
        model = Model.load()
        n = pow(7, -1, 2**61)
        out = [np.empty(1) for _ in range(3)]
        try:
            _c7.task_reference(model.c_params(), base.knot_clik_opts(model), base.reference_opts(model),
                               paper_case("line")._c_path(), start_configuration(model, "line"), 1e-3, *out, n)
        except ValueError as exc:
            print(exc)
    """
    proc = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip() == (f"task_reference(): n = {pow(7, -1, 2**61)}: expected 1 <= n <= "
                                   f"{(2**63 - 1) // 56} (n x 7 float64 values in q, qd and qdd)")


def test_a_path_of_more_knots_than_its_work_can_hold_is_refused_at_once(model):
    """t_f = 2^61 knot steps: c7_ref_work's 3 x 7 x 8 bytes a knot wrapped to 168 bytes (a heap
    write past them, after 2^61 workspace checks: a hang first). Refused before any knot is checked."""
    import subprocess
    import sys

    code = """if True:
        import numpy as np
        from cobot7_env.model import Model
        from cobot7_env.model._core import _c7
        from cobot7_env.motion.cases import start_configuration
        from cobot7_env.motion.trajectory import Line, Trajectory
        from cobot7_env.tasks import base
        model = Model.load()
        traj = Trajectory(Line(np.array([0.4, 0.0, 0.4]), np.array([0.4, 0.1, 0.4])), 1.0)
        path = traj._c_path().copy()
        path[19] = 2.0**61 * base.KNOT_DT_S  # t_f, Trajectory._c_path's layout
        out = [np.empty((1, 7)) for _ in range(3)]
        print(_c7.task_reference(model.c_params(), base.knot_clik_opts(model), base.reference_opts(model),
                                 path, start_configuration(model, "line"), 1e-3, *out, 1))
    """
    proc = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert int(proc.stdout) == _c7.ERR_ARG


@pytest.mark.parametrize("call, message", [
    (lambda e: _c7.clik_run(*[e(k) for k in (_c7.NPARAMS, _c7.CLIK_NOPTS, 7, 0, 0)], 1e-3, 2**60, e(7), e(7), e(1)),
     f"clik_run(): n = {2**60}: expected 0 <= n <= {(2**63 - 1) // 8 // 18 - 1}"),
    (lambda e: _c7.hermite_eval(*[e(0)] * 4, *[e(0)] * 3, 0, 2**60, 1),
     f"hermite_eval(): dims = {2**60}: expected 1 <= dims <= {(2**63 - 1) // 8 // 6}"),
    (lambda e: _c7.hermite_eval(*[e(0)] * 4, *[e(0)] * 3, 0, 7, 2**59),
     f"hermite_eval(): intervals = {2**59}: expected 1 <= intervals <= {(2**63 - 1) // 8 // 6 // 7}"),
    (lambda e: _c7.hermite_eval(*[e(0)] * 4, *[e(0)] * 3, 2**61, 7, 1),
     f"hermite_eval(): m = {2**61}: expected 0 <= m <= {(2**63 - 1) // 8 // 7}"),
])
def test_the_other_counted_bindings_refuse_counts_whose_sizes_overflow(call, message):
    """The bound of task_reference's n on clik_run's and hermite_eval's counts too (sizes that
    wrap to a buffer's size passed acquire's check)."""
    with pytest.raises(ValueError) as info:
        call(np.zeros)
    assert str(info.value).startswith(message)


@pytest.mark.parametrize("kind", [1.5, 2.25, np.nan, 1e300, -1e300, np.inf])
def test_a_packed_path_of_no_kind_is_refused(kind):
    """The packed path's kind is exactly 1.0 (a line) or 2.0 (an arc): (int) made 1.5 a line and
    2.25 an arc, and was undefined behaviour for NaN, inf and 1e300 (out of int's range)."""
    packed = paper_case("line")._c_path().copy()
    packed[0] = kind
    out = [np.empty(6) for _ in range(3)]
    assert _c7.path_sample(packed, np.array([0.5]), *out, 1) == _c7.ERR_ARG  # check_path: no kind
    assert _c7.path_sample(paper_case("line")._c_path(), np.array([0.5]), *out, 1) == 0
