"""Bad inputs of the motion layer: one table per entry point of (bad input, exception, words the
message must contain), and a property test of random paths (issue 13, item 3)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from cobot7_env.errors import (Cobot7Error, Cobot7TypeError, Cobot7ValueError, IKError,
                               SingularOrientationError, TrajectoryError)
from cobot7_env.motion import clik as ik
from cobot7_env.motion.ik import solve_ik  # 0.1's clik.solve_ik alias is gone
from cobot7_env.motion.cases import CASE_POINTS, paper_case, start_configuration
from cobot7_env.motion.objectives import JointMidrange, ObstacleDistance
from cobot7_env.motion.trajectory import TOOL_DOWN, Arc, Line, Trajectory, timing_law
from cobot7_env.motion.workspace import reach_radius, shoulder

NAN, INF = float("nan"), float("inf")
P = [0.3, -0.3, 0.3]                       # a point well inside the workspace
Q = [0.4, -0.2, 0.35]
X, Y = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]
A = CASE_POINTS["line"][0]


def _raises(exc, words, call):
    with pytest.raises(exc) as info:
        call()
    assert isinstance(info.value, Cobot7Error), type(info.value)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


LINE_CASES = {
    "nan start": ((([NAN, 0, 0.3], Q)), TrajectoryError, ["Line start", "NaN"]),
    "inf end": (((P, [0.3, INF, 0.3])), TrajectoryError, ["Line end", "inf"]),
    "2 coordinates": (((P, [0.3, 0.2])), TrajectoryError, ["Line end", "shape (3,)", "(2,)"]),
    "str": ((("abc", Q)), Cobot7TypeError, ["Line start", "'abc'"]),
    "None": (((P, None)), Cobot7TypeError, ["Line end", "None"]),
}


@pytest.mark.parametrize("args, exc, words", LINE_CASES.values(), ids=LINE_CASES.keys())
def test_line_rejects(args, exc, words):
    _raises(exc, words, lambda: Line(*args))


ARC_CASES = {
    "nan center": (([NAN, 0, 0.3], 0.1, X, Y), TrajectoryError, ["arc center", "NaN"]),
    "radius 0": ((P, 0.0, X, Y), TrajectoryError, ["arc radius", "> 0 m", "0.0"]),
    "radius nan": ((P, NAN, X, Y), TrajectoryError, ["arc radius", "nan"]),
    "radius inf": ((P, INF, X, Y), TrajectoryError, ["arc radius", "inf"]),
    "radius str": ((P, "0.1", X, Y), Cobot7TypeError, ["arc radius", "'0.1'", "str"]),
    "radius bool": ((P, True, X, Y), Cobot7TypeError, ["arc radius", "True"]),
    "non-orthonormal": ((P, 0.1, X, [1.0, 1.0, 0.0]), TrajectoryError, ["orthonormal", "e1.u"]),
    "not unit": ((P, 0.1, [2.0, 0, 0], Y), TrajectoryError, ["orthonormal", "|e1| = 2"]),
    "nan axis": ((P, 0.1, X, [NAN, 1, 0]), TrajectoryError, ["arc axis u", "NaN"]),
    "zero sweep": ((P, 0.1, X, Y, 0.0, 0.0), TrajectoryError, ["arc sweep", "zero-length", "Line(p, p)"]),
    "sweep > 2 pi": ((P, 0.1, X, Y, 0.0, 7.0), TrajectoryError, ["arc sweep", "2 pi", "7.0"]),
    "nan start angle": ((P, 0.1, X, Y, NAN), TrajectoryError, ["arc start_angle", "nan"]),
}


@pytest.mark.parametrize("args, exc, words", ARC_CASES.values(), ids=ARC_CASES.keys())
def test_arc_rejects(args, exc, words):
    _raises(exc, words, lambda: Arc(*args))


FROM_PLANE_CASES = {
    "zero normal": ((P, 0.1, [0, 0, 0]), {}, TrajectoryError, ["arc plane normal", "nonzero"]),
    "nan normal": ((P, 0.1, [0, NAN, 1]), {}, TrajectoryError, ["arc plane normal", "NaN"]),
    "reference parallel": ((P, 0.1, [0, 0, 1]), {"reference": [0, 0, 2]}, TrajectoryError,
                           ["arc reference", "parallel"]),
    "reference nan": ((P, 0.1, [0, 0, 1]), {"reference": [NAN, 0, 0]}, TrajectoryError, ["arc reference", "NaN"]),
    "zero sweep": ((P, 0.1, [0, 0, 1], 0.0, 0.0), {}, TrajectoryError, ["arc sweep", "zero-length"]),
    "negative radius": ((P, -0.1, [0, 0, 1]), {}, TrajectoryError, ["arc radius", "-0.1"]),
    "nan center": (([0.3, NAN, 0.3], 0.1, [0, 0, 1]), {}, TrajectoryError, ["arc center", "NaN"]),
    "str sweep": ((P, 0.1, [0, 0, 1], 0.0, "pi"), {}, Cobot7TypeError, ["arc sweep", "'pi'"]),
}


@pytest.mark.parametrize("args, kwargs, exc, words", FROM_PLANE_CASES.values(), ids=FROM_PLANE_CASES.keys())
def test_arc_from_plane_rejects(args, kwargs, exc, words):
    _raises(exc, words, lambda: Arc.from_plane(*args, **kwargs))


LINE = Line(P, Q)
PITCH_88 = [0.0, math.radians(88.0), 0.0]
TRAJECTORY_CASES = {
    "t_f nan": ((LINE, NAN), TrajectoryError, ["t_f", "finite duration > 0 s", "nan"]),
    "t_f inf": ((LINE, INF), TrajectoryError, ["t_f", "inf"]),
    "t_f 0": ((LINE, 0.0), TrajectoryError, ["t_f", "0.0"]),
    "t_f 1e-9": ((LINE, 1e-9), TrajectoryError, ["t_f", "at least 1e-06 s", "1e-09"]),
    "t_f negative": ((LINE, -1.0), TrajectoryError, ["t_f", "-1.0"]),
    "t_f str": ((LINE, "3"), Cobot7TypeError, ["t_f", "'3'", "str"]),
    "t_f bool": ((LINE, True), Cobot7TypeError, ["t_f", "True", "bool"]),
    "path not a path": (([P, Q], 2.0), Cobot7TypeError, ["path", "Line or an Arc", "list"]),
    "eta2 nan": ((LINE, 2.0, [0, NAN, 0]), TrajectoryError, ["eta2_start", "NaN"]),
    "eta2 shape": ((LINE, 2.0, TOOL_DOWN, [0, 0]), TrajectoryError, ["eta2_end", "(3,)", "(2,)"]),
    "name not str": ((LINE, 2.0, TOOL_DOWN, TOOL_DOWN, 5), Cobot7TypeError, ["name", "str", "5"]),
    "pitch at end": ((LINE, 2.0, [0, 0, 0], PITCH_88), TrajectoryError, ["pitch theta = 85.", "t = 1.650 s", "p = "]),
    "pitch crosses 90 deg": ((LINE, 2.0, [0, 0, 0], [0, math.pi, 0]), TrajectoryError,
                             ["pitch theta = 86.401 deg", "t = 0.980 s", "p = [", "+-90 deg"]),
    "pitch crosses -90 deg": ((LINE, 2.0, [0, 1.0, 0], [0, -2.0, 0]), TrajectoryError, ["pitch theta = -8"]),
    "below the floor": ((Line(P, [0.4, -0.2, -0.1]), 2.0), TrajectoryError,
                        ["below the floor", "t = 1.", "z = -0.00", "z >= 0.0 m"]),
    "arc dips below the floor": ((Arc.from_plane([0.35, -0.3, 0.05], 0.1, [0, 1, 0], 0.0, 2 * np.pi), 2.0),
                                 TrajectoryError, ["below the floor", "t = 0.490 s", "z = -0.0014 m"]),
    "out of reach": ((Line(P, [1.4, -0.5, 0.3]), 2.0), TrajectoryError,
                     ["leaves the reachable workspace", "t = 1.", "reach 0.980 m"]),
}


@pytest.mark.parametrize("args, exc, words", TRAJECTORY_CASES.values(), ids=TRAJECTORY_CASES.keys())
def test_trajectory_rejects(args, exc, words):
    _raises(exc, words, lambda: Trajectory(*args))


@pytest.mark.parametrize("args, exc, words", [
    ((LINE, 2.0), Cobot7ValueError, ["dt", "finite duration", "nan"]),
], ids=["dt nan"])
def test_trajectory_times_rejects(args, exc, words):
    _raises(exc, words, lambda: Trajectory(*args).times(NAN))


TIMING_CASES = {
    "t_f 0": ((0.5, 0.0), TrajectoryError, ["t_f", "> 0 s", "0.0"]),
    "t_f negative": ((0.5, -1.0), TrajectoryError, ["t_f", "-1.0"]),
    "t_f nan": ((0.5, NAN), TrajectoryError, ["t_f", "nan"]),
    "t_f inf": ((0.5, INF), TrajectoryError, ["t_f", "inf"]),
    "t_f str": ((0.5, "3"), Cobot7TypeError, ["t_f", "'3'", "str"]),
    "t_f bool": ((0.5, True), Cobot7TypeError, ["t_f", "True"]),
    "t nan": ((NAN, 1.0), Cobot7ValueError, ["t", "finite times", "nan"]),
    "t str": (("0.5", 1.0), Cobot7TypeError, ["t", "'0.5'"]),
    "s_f inf": ((0.5, 1.0, 0.0, INF), Cobot7ValueError, ["s_f", "inf"]),
}


@pytest.mark.parametrize("args, exc, words", TIMING_CASES.values(), ids=TIMING_CASES.keys())
def test_timing_law_rejects(args, exc, words):
    _raises(exc, words, lambda: timing_law(*args))


class _Duck:
    """A trajectory that skips Trajectory's checks (clik checks its samples again)."""

    def __init__(self, t_f=2.0, point=None, pitch=None):
        self.t_f, self.point, self.pitch = t_f, point, pitch

    def times(self, dt):
        return np.arange(int(round(self.t_f / dt)) + 1) * dt

    def sample(self, t):
        t = np.asarray(t, float)
        eta = np.tile(np.r_[A, TOOL_DOWN], t.shape + (1,))
        late = t > self.t_f / 2
        if self.point is not None:
            eta[late, :3] = self.point
        if self.pitch is not None:
            eta[..., 4] = np.where(late, self.pitch, 0.0)
        return eta, np.zeros_like(eta), np.zeros_like(eta)


@pytest.fixture(scope="module")
def q_line(model):
    return start_configuration(model, "line")


def _below_base():
    return Trajectory(Line(A, np.array([A[0], A[1], -0.05])), 2.0)


def _clik_cases(model, q_line):
    hold = Trajectory(Line(A, A), 0.5)
    q_out = q_line.copy()
    q_out[3] = model.q_max[3] + 0.1
    return {
        "t_f 1e-5": ((_Duck(t_f=1e-5),), {}, Cobot7ValueError, ["dt", "at most t_f / 2 = 5e-06 s", "got 0.001 s"]),
        "t_f 1e-9": ((_Duck(t_f=1e-9),), {}, Cobot7ValueError, ["trajectory.t_f", "at least 1e-06 s", "1e-09"]),
        "dt longer than the path": ((hold,), {"dt": 1.0}, Cobot7ValueError, ["dt", "t_f = 0.5 s", "got 1 s"]),
        "dt nan": ((hold,), {"dt": NAN}, Cobot7ValueError, ["dt", "nan"]),
        "dt 0": ((hold,), {"dt": 0.0}, Cobot7ValueError, ["dt", "> 0 s"]),
        "dt str": ((hold,), {"dt": "1e-3"}, Cobot7TypeError, ["dt", "'1e-3'"]),
        "q0 shape": ((hold, np.zeros(6)), {}, Cobot7ValueError, ["q0", "(7,)", "(6,)"]),
        "q0 nan": ((hold, np.r_[q_line[:6], NAN]), {}, Cobot7ValueError, ["q0", "NaN"]),
        "q0 outside limits": ((hold, q_out), {}, IKError, ["q0: joint 4 is outside its limits", "t = 0.000 s"]),
        "config not a config": ((hold,), {"config": {"K": 1}}, Cobot7TypeError, ["config", "ClikConfig", "dict"]),
        "trajectory not one": ((np.zeros(6),), {}, Cobot7TypeError, ["trajectory", "t_f, times, sample"]),
        "position_tol 0": ((hold,), {"position_tol": 0.0}, Cobot7ValueError, ["position_tol", "> 0 m"]),
        "orientation_tol nan": ((hold,), {"orientation_tol": NAN}, Cobot7ValueError, ["orientation_tol", "nan"]),
        "check_limits str": ((hold,), {"check_limits": "yes"}, Cobot7TypeError, ["check_limits", "'yes'"]),
        "progress not callable": ((hold,), {"progress": 3}, Cobot7TypeError, ["progress", "callable"]),
        "nan in a duck path": ((_Duck(point=[NAN, 0, 0.3]),), {}, TrajectoryError, ["not finite", "t = 1.001 s"]),
        "duck path below the floor": ((_Duck(point=[0.3, -0.3, -0.1]),), {}, TrajectoryError,
                                      ["below the floor", "t = 1.001 s", "p = [ 0.3 -0.3 -0.1] m"]),
        "duck path out of reach": ((_Duck(point=[1.4, 0, 0.3]),), {}, TrajectoryError,
                                   ["leaves the reachable workspace", "t = 1.001 s"]),
        "duck path singular pitch": ((_Duck(pitch=math.pi / 2),), {}, TrajectoryError,
                                     ["pitch theta = 90.000 deg", "t = 1.001 s", "p = "]),
        "duck path beyond tolerance": ((_Duck(point=[0.33, -0.3, 0.3]),), {}, IKError,
                                       ["CLIK lost the path at t = 1.001 s", "p_d = [ 0.33 -0.3   0.3 ] m",
                                        "position error", "position_tol 1e-06 m"]),
    }


CLIK_IDS = ["t_f 1e-5", "t_f 1e-9", "dt longer than the path", "dt nan", "dt 0", "dt str", "q0 shape", "q0 nan",
            "q0 outside limits", "config not a config", "trajectory not one", "position_tol 0",
            "orientation_tol nan", "check_limits str", "progress not callable", "nan in a duck path",
            "duck path below the floor", "duck path out of reach", "duck path singular pitch",
            "duck path beyond tolerance"]


@pytest.mark.parametrize("case", CLIK_IDS)
def test_clik_rejects(model, q_line, case):
    args, kwargs, exc, words = _clik_cases(model, q_line)[case]
    args = args if len(args) > 1 else args + (q_line,)
    _raises(exc, words, lambda: ik.clik(model, *args, **kwargs))


def test_clik_below_base_is_refused_when_built():
    """The issue's line below the base no longer returns with a 3.5 cm error: it is refused."""
    _raises(TrajectoryError, ["below the floor", "p = ["], _below_base)


def test_clik_tolerance_can_be_loosened(model, q_line):
    res = ik.clik(model, _Duck(t_f=0.2, point=[0.301, -0.3, 0.3]), q_line, position_tol=math.inf)
    assert np.isfinite(res.q).all()


def _solve(model, q_line, **kw):
    args = dict(position=A, eta2=TOOL_DOWN, q_seed=q_line)
    args.update(kw)
    return lambda: solve_ik(model, **args)


SOLVE_CASES = {
    "tol -1": ({"tol": -1.0}, Cobot7ValueError, ["tol", "> 0", "-1.0"]),
    "tol 0": ({"tol": 0.0}, Cobot7ValueError, ["tol", "0.0"]),
    "tol nan": ({"tol": NAN}, Cobot7ValueError, ["tol", "nan"]),
    "tol str": ({"tol": "1e-9"}, Cobot7TypeError, ["tol", "'1e-9'"]),
    "max_iter 0": ({"max_iter": 0}, Cobot7ValueError, ["max_iter", ">= 1", "0"]),
    "max_iter float": ({"max_iter": 2.5}, Cobot7TypeError, ["max_iter", "2.5"]),
    "max_iter bool": ({"max_iter": True}, Cobot7TypeError, ["max_iter", "True"]),
    "limit_margin negative": ({"limit_margin": -0.1}, Cobot7ValueError, ["limit_margin", ">= 0 rad", "-0.1"]),
    "limit_margin too big": ({"limit_margin": 10.0}, Cobot7ValueError, ["limit_margin", "half the smallest"]),
    "position nan": ({"position": [NAN, 0, 0]}, Cobot7ValueError, ["position", "NaN"]),
    "position shape": ({"position": [0.3, 0.2]}, Cobot7ValueError, ["position", "(2,)"]),
    "eta2 inf": ({"eta2": [0, INF, 0]}, Cobot7ValueError, ["eta2", "inf"]),
    "pitch 90 deg": ({"eta2": [0, math.pi / 2, 0]}, SingularOrientationError, ["eta2", "90"]),
    "q_seed shape": ({"q_seed": np.zeros(3)}, Cobot7ValueError, ["q_seed", "(7,)"]),
    "out of reach": ({"position": [1.5, 0, 0.3]}, IKError, ["beyond the arm's reach", "p = [1.5 0.  0.3] m"]),
    "iterations run out": ({"max_iter": 1, "position": [0.45, -0.25, 0.25]}, IKError,
                           ["no in-limit IK solution", "after 1 iterations", "> tol 1e-12"]),
}


@pytest.mark.parametrize("kwargs, exc, words", SOLVE_CASES.values(), ids=SOLVE_CASES.keys())
def test_solve_ik_rejects(model, q_line, kwargs, exc, words):
    _raises(exc, words, _solve(model, q_line, **kwargs))


CONFIG_CASES = {
    "K nan": ({"K": NAN}, Cobot7ValueError, ["ClikConfig.K", "nan"]),
    "K negative": ({"K": -1.0}, Cobot7ValueError, ["ClikConfig.K", ">= 0", "-1.0"]),
    "K shape": ({"K": np.ones(5)}, Cobot7ValueError, ["ClikConfig.K", "(6,)"]),
    "K str": ({"K": "5"}, Cobot7ValueError, ["ClikConfig.K", "'5'"]),
    "alpha inf": ({"alpha": INF}, Cobot7ValueError, ["ClikConfig.alpha", "inf"]),
    "alpha str": ({"alpha": "1"}, Cobot7TypeError, ["ClikConfig.alpha", "'1'"]),
    "W not SPD": ({"W": -np.eye(7)}, Cobot7ValueError, ["ClikConfig.W", "positive-definite"]),
    "W shape": ({"W": np.eye(6)}, Cobot7ValueError, ["ClikConfig.W", "(7, 7)"]),
    "dls_threshold negative": ({"dls_threshold": -0.1}, Cobot7ValueError, ["dls_threshold", ">= 0"]),
    "dls_lambda_max nan": ({"dls_lambda_max": NAN}, Cobot7ValueError, ["dls_lambda_max", "nan"]),
    "null_space str": ({"null_space": "no"}, Cobot7TypeError, ["null_space", "'no'"]),
    "objective not a pair": ({"objectives": (JointMidrange(),)}, Cobot7TypeError, ["objectives", "pair"]),
    "objective without gradient": ({"objectives": ((1.0, "x"),)}, Cobot7TypeError,
                                   ["objectives[0]", "value_and_gradient"]),
    "objective weight nan": ({"objectives": ((NAN, JointMidrange()),)}, Cobot7ValueError,
                             ["objectives[0] weight", "nan"]),
}


@pytest.mark.parametrize("kwargs, exc, words", CONFIG_CASES.values(), ids=CONFIG_CASES.keys())
def test_clik_config_rejects(kwargs, exc, words):
    _raises(exc, words, lambda: ik.ClikConfig(**kwargs))


OBJECTIVE_CASES = {
    "midrange weights shape": (JointMidrange, {"weights": [1, 2]}, Cobot7ValueError, ["JointMidrange.weights", "(2,)"]),
    "midrange weights nan": (JointMidrange, {"weights": [NAN] * 7}, Cobot7ValueError, ["JointMidrange.weights", "NaN"]),
    "midrange weights str": (JointMidrange, {"weights": "1"}, Cobot7TypeError, ["JointMidrange.weights", "'1'"]),
    "obstacle centers nan": (ObstacleDistance, {"centers": [[NAN, 0, 0]], "radii": 0.1}, Cobot7ValueError,
                             ["ObstacleDistance.centers", "finite"]),
    "obstacle centers shape": (ObstacleDistance, {"centers": [[0, 0]], "radii": 0.1}, Cobot7ValueError,
                               ["ObstacleDistance.centers", "(1, 2)"]),
    "obstacle radius negative": (ObstacleDistance, {"centers": [P], "radii": -0.1}, Cobot7ValueError,
                                 ["ObstacleDistance.radii", ">= 0 m", "-0.1"]),
    "obstacle radii count": (ObstacleDistance, {"centers": [P, Q], "radii": [0.1, 0.1, 0.1]}, Cobot7ValueError,
                             ["ObstacleDistance.radii", "2 finite radii"]),
    "obstacle points 0": (ObstacleDistance, {"centers": [P], "radii": 0.1, "points_per_link": 0}, Cobot7ValueError,
                          ["points_per_link", ">= 1", "0"]),
    "obstacle links 8": (ObstacleDistance, {"centers": [P], "radii": 0.1, "links": (2, 8)}, Cobot7ValueError,
                         ["ObstacleDistance.links", "1..7", "8"]),
    "obstacle links empty": (ObstacleDistance, {"centers": [P], "radii": 0.1, "links": ()}, Cobot7ValueError,
                             ["ObstacleDistance.links"]),
    "obstacle beta 0": (ObstacleDistance, {"centers": [P], "radii": 0.1, "beta": 0.0}, Cobot7ValueError,
                        ["ObstacleDistance.beta", "> 0"]),
    "obstacle centers str": (ObstacleDistance, {"centers": "abc", "radii": 0.1}, Cobot7TypeError,
                             ["centers and radii", "'abc'"]),
}


@pytest.mark.parametrize("cls, kwargs, exc, words", OBJECTIVE_CASES.values(), ids=OBJECTIVE_CASES.keys())
def test_objectives_reject(cls, kwargs, exc, words):
    _raises(exc, words, lambda: cls(**kwargs))


CASE_CASES = {
    "unknown case": (("square",), {}, Cobot7ValueError, ["case must be one of", "'square'"]),
    "case not str": ((["line"],), {}, Cobot7TypeError, ["case", "a str", "list"]),
    "yaw nan": (("line",), {"yaw_change": NAN}, Cobot7ValueError, ["yaw_change", "nan"]),
    "yaw str": (("line",), {"yaw_change": "0.1"}, Cobot7TypeError, ["yaw_change", "'0.1'"]),
}


@pytest.mark.parametrize("args, kwargs, exc, words", CASE_CASES.values(), ids=CASE_CASES.keys())
def test_paper_case_rejects(args, kwargs, exc, words):
    _raises(exc, words, lambda: paper_case(*args, **kwargs))


START_CASES = {
    "unknown case": ("model", "square", Cobot7ValueError, ["case must be one of", "'square'"]),
    "case not str": ("model", 2, Cobot7TypeError, ["case", "int"]),
    "model not a model": ("str", "line", Cobot7TypeError, ["model", "Model", "str"]),
}


@pytest.mark.parametrize("which, case, exc, words", START_CASES.values(), ids=START_CASES.keys())
def test_start_configuration_rejects(model, which, case, exc, words):
    m = model if which == "model" else "cobot7"
    _raises(exc, words, lambda: start_configuration(m, case))


def test_valid_inputs_still_build(model):
    """Neighbours of the bad inputs that are fine: a stationary target, K = 0, a scalar midrange weight."""
    Trajectory(Line(A, A), 3.0)
    ik.ClikConfig(K=0.0)
    assert JointMidrange(weights=2.0).weights == (2.0,) * 7
    Arc.from_plane(P, 0.05, [0, 0, -1], 1.0, -2 * np.pi)


# --- property: a random path either builds with finite, reachable samples or raises our own error --

BAD = st.sampled_from([NAN, INF, -INF])


def _value(draw, lo: float, hi: float, bad_one_in: int = 40) -> float:
    """Mostly a float in [lo, hi]; now and then NaN or +-inf."""
    return draw(BAD) if draw(st.integers(0, bad_one_in - 1)) == 0 else draw(st.floats(lo, hi))


def _point(draw, lo=(-0.1, -0.8, -0.2), hi=(0.8, 0.3, 0.9)):
    return [_value(draw, lo[i], hi[i]) for i in range(3)]


@st.composite
def paths(draw):
    """A Line or Arc around (and beyond) the workspace, built lazily (construction may raise)."""
    if draw(st.booleans()):
        start, end = _point(draw), _point(draw)
        return lambda: Line(start, end)
    center, normal = _point(draw), _point(draw, (-1, -1, -1), (1, 1, 1))
    radius, start, sweep = _value(draw, 1e-4, 0.5), _value(draw, -7, 7), _value(draw, -7, 7)
    return lambda: Arc.from_plane(center, radius, normal, start, sweep)


@st.composite
def orientations(draw):
    return [_value(draw, -7, 7), _value(draw, -2.5, 2.5), _value(draw, -7, 7)]


@st.composite
def durations(draw):
    if draw(st.integers(0, 19)) == 0:
        return draw(st.sampled_from([0.0, -1.0, 1e-9, 1e-7, NAN, INF, -INF]))
    return draw(st.floats(1e-6, 20.0))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(paths(), durations(), orientations(), orientations())
def test_random_paths_build_valid_or_raise_our_error(model, path, t_f, eta2_start, eta2_end):
    try:
        traj = Trajectory(path(), t_f, eta2_start, eta2_end)
    except Cobot7Error:
        return
    t = np.linspace(0.0, traj.t_f, 501)
    eta, eta_d, eta_dd = traj.sample(t)
    assert np.isfinite(eta).all() and np.isfinite(eta_d).all() and np.isfinite(eta_dd).all()
    dist = np.linalg.norm(eta[:, :3] - shoulder(model), axis=1)
    assert (dist <= reach_radius(model) + 1e-9).all()
    assert (eta[:, 2] >= -1e-9).all()
    assert (np.abs(np.cos(eta[:, 4])) >= math.sin(math.radians(5.0)) - 1e-9).all()
