"""Every formula the C core shares (csrc/c7geom.h, c7_merge_payload) against its Python home.

The C copies run in the extension (CLIK) and in the FMU (end-effector pose, payload parameters);
here they are called through ``cobot7_env._c7`` and compared with cobot7_env.model.kinematics
(rpy_from_rotation, wrap_angle, PITCH_SINGULARITY_TOL) and Model.body_inertials(), and each
result is also checked against a property of its own (the rotation it reconstructs, the range of
a wrapped angle, the mass moments a merge must keep), so that two equal wrong copies still fail.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from cobot7_env import _c7
from cobot7_env.errors import SingularOrientationError
from cobot7_env.model import Model
from cobot7_env.model import kinematics as kin

EPS = np.finfo(float).eps


def c_rpy(R) -> tuple[np.ndarray, bool]:
    out = np.empty(3)
    singular = _c7.rpy_from_rotation(np.ascontiguousarray(R, dtype=np.float64), out)
    return out, singular


def random_rotations(n: int, seed: int) -> np.ndarray:
    """n uniformly random rotations (n, 3, 3), from unit quaternions (independent of the RPY
    code under test)."""
    w, x, y, z = np.random.default_rng(seed).normal(size=(4, n))
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return np.stack([
        np.stack([1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)], -1),
        np.stack([s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)], -1),
        np.stack([s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)], -1),
    ], -2)


def _skew_shift(m: float, r: np.ndarray) -> np.ndarray:
    return m * (r @ r * np.eye(3) - np.outer(r, r))


# --- the tolerance ---------------------------------------------------------------------------

def test_pitch_singularity_tolerance_is_one_number():
    """c7geom.h's C7_PITCH_SINGULARITY_TOL (the extension and the FMU) is Python's."""
    assert isinstance(_c7.PITCH_SINGULARITY_TOL, float)
    assert _c7.PITCH_SINGULARITY_TOL == kin.PITCH_SINGULARITY_TOL
    assert 0.0 < _c7.PITCH_SINGULARITY_TOL < 1e-3


# --- RPY (Z-Y-X angles) ----------------------------------------------------------------------

def test_rpy_random_rotations_equal_python():
    Rs = random_rotations(2000, seed=11)
    batch = kin.rpy_from_rotation(Rs)  # the vectorised numpy path
    for R, eta_batch in zip(Rs, batch):
        eta, singular = c_rpy(R)
        assert not singular
        # The scalar path uses math.hypot, which CPython computes itself (not libm's hypot), and
        # the batch path numpy's loops: both may differ from C's libm in the last bit.
        np.testing.assert_allclose(eta, kin.rpy_from_rotation(R), rtol=0, atol=4 * EPS * math.pi)
        np.testing.assert_allclose(eta, eta_batch, rtol=0, atol=4 * EPS * math.pi)
        # independent: the angles rebuild the rotation, theta in [-pi/2, pi/2]
        np.testing.assert_allclose(kin.rotation_from_rpy(eta), R, rtol=0, atol=1e-14)
        assert abs(eta[1]) <= math.pi / 2
        assert np.all(np.abs(eta) <= math.pi)


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("delta", [1e-3, 1e-5, 2e-6, 5e-7, 1e-8, 0.0])
def test_rpy_near_singular_pitch_equals_python(sign, delta):
    """Around theta = +-pi/2 the C function flags the singularity exactly where Python's strict
    path raises, and returns Python's strict=False angles (phi = 0 in the singular case)."""
    tol = kin.PITCH_SINGULARITY_TOL
    R = kin.rotation_from_rpy([0.7, sign * (math.pi / 2 - delta), -0.4])
    eta, singular = c_rpy(R)
    cth = math.hypot(R[0, 0], R[1, 0])
    assert singular == (cth < tol)
    np.testing.assert_allclose(eta, kin.rpy_from_rotation(R, strict=False), rtol=0,
                               atol=4 * EPS * math.pi)
    if singular:
        with pytest.raises(SingularOrientationError):
            kin.rpy_from_rotation(R)
        assert eta[2] == 0.0
        # with phi = 0 chosen the rotation is rebuilt up to the O(cos theta) that was dropped
        np.testing.assert_allclose(kin.rotation_from_rpy(eta), R, rtol=0, atol=4 * tol)
    else:
        np.testing.assert_allclose(eta, kin.rpy_from_rotation(R), rtol=0, atol=4 * EPS * math.pi)
        np.testing.assert_allclose(kin.rotation_from_rpy(eta), R, rtol=0, atol=1e-9)


def test_rpy_of_end_effector_poses_equal_pose_vector(model):
    """The FMU reads the rotation block of a 4x4 pose (row stride 4); the 3x3 path is the same."""
    from ..conftest import random_q

    for q in random_q(model, 200, seed=12):
        T = kin.fk(model, q)
        eta, _ = c_rpy(T[:3, :3])
        np.testing.assert_allclose(eta, kin.pose_vector(T, strict=False)[3:], rtol=0,
                                   atol=4 * EPS * math.pi)


# --- angle wrap ------------------------------------------------------------------------------

def test_wrap_angle_equals_python():
    rng = np.random.default_rng(13)
    pi = math.pi
    xs = np.concatenate([
        rng.uniform(-50, 50, 2000),
        [0.0, -0.0, pi, -pi, 2 * pi, -2 * pi, 3 * pi, -3 * pi, np.nextafter(pi, 4.0),
         np.nextafter(-pi, -4.0), 1e-300, -1e-300, 1e6 + 0.5, -1e6 - 0.5],
        np.arange(-8, 9) * pi,
    ])
    expected = kin.wrap_angle(xs)
    got = np.array([_c7.wrap_angle(float(x)) for x in xs])
    np.testing.assert_array_equal(np.signbit(got), np.signbit(expected))
    np.testing.assert_array_equal(got, expected)
    # independent: the range and a whole number of turns removed. The range is (-pi, pi] up to
    # rounding: one ulp above pi, pi - mod(pi - x, 2 pi) rounds to -pi (both copies do, by the
    # same operations), hence >= -pi here.
    assert np.all(got >= -pi) and np.all(got <= pi)
    assert np.all(got[np.abs(xs) <= pi] > -pi)
    turns = (xs - got) / (2 * pi)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-9)
    assert math.isnan(_c7.wrap_angle(float("nan")))


# --- payload merge ---------------------------------------------------------------------------

def _link7(params: np.ndarray):
    return (params[_c7.P_MASS + 6], params[_c7.P_COM + 18:_c7.P_COM + 21],
            params[_c7.P_INERTIA + 54:_c7.P_INERTIA + 63].reshape(3, 3))


def test_merge_payload_equals_body_inertials():
    base = Model.default().replace(payload_mass=0.0, payload_offset=np.zeros(3))
    p0 = np.array(base.c_params())
    m7, c7, I7 = _link7(p0)
    rng = np.random.default_rng(14)
    for _ in range(300):
        mass = float(rng.uniform(1e-3, 10.0))
        offset = rng.uniform(-0.3, 0.3, 3)
        got = _c7.merge_payload(p0, mass, offset, np.empty_like(p0))
        want = base.replace(payload_mass=mass, payload_offset=offset).c_params()
        np.testing.assert_allclose(got, want, rtol=4 * EPS, atol=4 * EPS * np.abs(want).max())
        mass_py, com_py, inertia_py = base.replace(payload_mass=mass,
                                                   payload_offset=offset).body_inertials()
        m, c, Ic = _link7(got)
        assert m == pytest.approx(mass_py[6], rel=EPS)
        np.testing.assert_allclose(c, com_py[6], rtol=0, atol=8 * EPS)
        np.testing.assert_allclose(Ic, inertia_py[6], rtol=0, atol=8 * EPS * np.abs(Ic).max())
        # links 1-6, gravity and damping untouched
        mask = np.ones(p0.size, bool)
        mask[[_c7.P_MASS + 6, *range(_c7.P_COM + 18, _c7.P_COM + 21),
              *range(_c7.P_INERTIA + 54, _c7.P_INERTIA + 63)]] = False
        np.testing.assert_array_equal(got[mask], p0[mask])
        # independent: mass, first moment and the inertia about the frame-7 origin are additive
        assert m == pytest.approx(m7 + mass, rel=EPS)
        np.testing.assert_allclose(m * c, m7 * c7 + mass * offset, rtol=0, atol=1e-14)
        np.testing.assert_allclose(Ic + _skew_shift(m, c),
                                   I7 + _skew_shift(m7, c7) + _skew_shift(mass, offset),
                                   rtol=0, atol=1e-13)
        np.testing.assert_allclose(Ic, Ic.T, rtol=0, atol=1e-16)


def test_merge_payload_zero_mass_and_in_place():
    p0 = np.array(Model.default().replace(payload_mass=0.0).c_params())
    np.testing.assert_array_equal(_c7.merge_payload(p0, 0.0, np.ones(3), np.empty_like(p0)), p0)
    p = p0.copy()
    assert _c7.merge_payload(p, 2.0, np.array([0.0, 0.0, 0.1]), p) is p  # out may be params
    want = Model.default().replace(payload_mass=2.0, payload_offset=[0.0, 0.0, 0.1]).c_params()
    np.testing.assert_allclose(p, want, rtol=4 * EPS, atol=1e-16)


def test_merge_payload_rejects_bad_arguments():
    p0 = np.array(Model.default().c_params())
    with pytest.raises(ValueError, match="payload_mass is not finite"):
        _c7.merge_payload(p0, float("nan"), np.zeros(3), np.empty_like(p0))
    with pytest.raises(ValueError, match=r"payload_offset\[1\] is not finite"):
        _c7.merge_payload(p0, 1.0, np.array([0.0, np.inf, 0.0]), np.empty_like(p0))
    with pytest.raises(ValueError, match="must hold 3 float64 values"):
        _c7.merge_payload(p0, 1.0, np.zeros(4), np.empty_like(p0))
    with pytest.raises(TypeError, match="takes exactly 4 arguments"):
        _c7.merge_payload(p0, 1.0, np.zeros(3))


def test_without_the_compiled_core_the_import_says_so():
    """No pure-Python fallback (model/_core.py): hiding the extension gives one clear ImportError."""
    import subprocess
    import sys

    code = ("import sys, importlib.abc\n"
            "class Hide(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'cobot7_env._c7': raise ImportError('hidden for the test')\n"
            "sys.meta_path.insert(0, Hide())\n"
            "import cobot7_env\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: cobot7_env._c7, the compiled dynamics core, is not built")
    assert "no pure-Python fallback" in last and "pip install" in last
