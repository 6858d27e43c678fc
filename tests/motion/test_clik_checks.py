"""motion/clik_checks.py: CLIK's failures raise at their first time, alike on both loops."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.errors import IKError
from cobot7_env.motion import clik as ik
from cobot7_env.motion.cases import paper_case, start_configuration
from cobot7_env.motion.clik_checks import _first_failure


def _messages(model, q0):
    out = []
    for progress in (None, lambda _: None):  # the compiled loop, then the stepwise one
        with pytest.raises(IKError) as err:
            ik.clik(model, paper_case("line"), q0, dt=0.01, progress=progress)
        out.append(str(err.value))
    return out


def test_a_joint_leaving_its_limits_raises_the_same_error_on_both_loops(model):
    q0 = start_configuration(model, "line")
    sol = ik.clik(model, paper_case("line"), q0, dt=0.01)
    j = int(np.argmax(sol.q.max(axis=0) - q0))  # the joint that rises most along the path
    q_max = model.q_max.copy()
    q_max[j] = 0.5 * (q0[j] + sol.q[:, j].max())  # crossed halfway along its rise
    tight = model.replace(q_max=q_max)
    fast, slow = _messages(tight, q0)
    assert fast == slow and f"joint {j + 1} left its limits" in fast


def test_first_failure_names_the_first_bad_row(model):
    q = np.tile(0.5 * (model.q_min + model.q_max), (5, 1))
    q[3, 0] = np.nan
    q[4, 1] = model.q_max[1] + 1.0
    t, eta = np.arange(5) * 0.01, np.zeros((5, 6))
    with pytest.raises(IKError, match="diverged at t = 0.030 s"):
        _first_failure(model, q, t, eta, 5, True)
    _first_failure(model, q, t, eta, 3, True)  # rows 1..2 are fine
