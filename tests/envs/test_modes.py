"""The control modes (envs/modes.py): spaces, state from __init__, the task box, expert actions."""
from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.envs.arm import Arm, ArmConfig
from cobot7_env.envs.modes import (CONTROL_MODES, MODES, PITCH_LIMIT_RAD, TASK_BOX, TASK_BOX_MARGIN_M,
                                   ResidualMode, TaskMode, TorqueMode)
from cobot7_env.model import Model
from cobot7_env.motion.control import ComputedTorqueController
from cobot7_env.tasks.reach import GOAL_REGION
from cobot7_env.tasks.track import RANDOM_REGION, TrackTask


@pytest.fixture
def parts():
    model = Model.default()
    return model, ComputedTorqueController(model, saturate=False)


def test_registry_and_spaces(parts):
    assert CONTROL_MODES == ("torque", "residual", "task")
    for name, cls in MODES.items():
        mode = cls(*parts, ArmConfig(control=name))
        assert mode.name == name and mode.action_space.shape == ((6,) if name == "task" else (7,))
        assert mode.action_space.low.min() == -1.0 and mode.action_space.high.max() == 1.0


def test_state_exists_before_reset(parts):
    mode = TaskMode(*parts, ArmConfig(control="task"))
    for attr in ("q_r", "qd_r", "eta_c", "v_prev", "v_new", "dv"):
        assert np.all(getattr(mode, attr) == 0.0), attr
    assert mode.reference is None


def test_modes_share_the_arms_controller():
    arm = Arm(Model.default(), ArmConfig(control="residual"))
    assert arm.mode.controller is arm.controller and arm.controller.saturate is False


def test_task_box_is_the_regions_with_the_margin():
    lo = np.minimum(RANDOM_REGION[0], GOAL_REGION[0]) - TASK_BOX_MARGIN_M
    hi = np.maximum(RANDOM_REGION[1], GOAL_REGION[1]) + TASK_BOX_MARGIN_M
    np.testing.assert_allclose(TASK_BOX[0], lo, atol=1e-12)
    np.testing.assert_allclose(TASK_BOX[1], hi, atol=1e-12)
    np.testing.assert_array_equal(TASK_BOX[0], [0.17, -0.57, 0.13])  # the decimal bounds
    np.testing.assert_array_equal(TASK_BOX[1], [0.50, -0.15, 0.43])


def test_task_mode_command_stays_in_box_and_pitch(parts):
    model, ctrl = parts
    mode = TaskMode(model, ctrl, ArmConfig(control="task"))
    task = TrackTask(model)
    q0 = task.reset(np.random.default_rng(0))
    mode.reset(q0, task.reference)
    mode.begin(np.array([1.0, 1.0, 1.0, 0.0, 1.0, 0.0]))  # full speed out of the box, pitching up
    for k in range(2000):
        mode._advance(mode.v_prev + (k % 10 + 0.5) * mode.dv)
    assert np.all(mode.eta_c[:3] <= TASK_BOX[1]) and np.all(mode.eta_c[:3] >= TASK_BOX[0])
    assert mode.eta_c[4] <= PITCH_LIMIT_RAD


def test_residual_and_torque_expert_actions(parts):
    model, ctrl = parts
    task = TrackTask(model)
    q0 = task.reset(np.random.default_rng(0))
    residual, torque = ResidualMode(model, ctrl, ArmConfig()), TorqueMode(model, ctrl, ArmConfig())
    for mode in (residual, torque):
        mode.reset(q0, task.reference)
    np.testing.assert_array_equal(residual.expert_action(q0, np.zeros(7), 0, 10.0), np.zeros(7, np.float32))
    # On the reference, the feedback terms vanish: the action is the inverse dynamics / tau_max.
    from cobot7_env.model import dynamics as dyn

    ref = task.reference
    a = torque.expert_action(ref.q[5], ref.qd[5], 5, 10.0)
    u = dyn.rnea(model, ref.q[5], ref.qd[5], ref.qdd[5])
    np.testing.assert_allclose(a, np.clip(u / model.tau_max, -1, 1), atol=1e-6)
    assert a.dtype == np.float32


def test_a_mode_pickled_before_its_state_vector_loads(parts):
    """A TaskMode pickled when q_r, eta_c and the commands were arrays of their own (before
    ``state``): its __setstate__ puts them in the state vector and packs the C configuration."""
    from cobot7_env.envs.modes import _STATE_NAMES

    model, ctrl = parts
    mode = TaskMode(model, ctrl, ArmConfig(control="task"))
    task = TrackTask(model)
    mode.reset(task.reset(np.random.default_rng(0)), task.reference)
    mode.begin(np.array([0.3, -0.2, 0.1, 0.0, 0.2, -0.1]))
    for k in range(3):
        mode.torque(k, k, mode.q_r.copy(), np.zeros(7))
    old = {k: v for k, v in mode.__dict__.items() if k not in ("state", "_rows", "_cfg")}
    old.update({name: getattr(mode, name).copy() for name in _STATE_NAMES})
    twin = TaskMode.__new__(TaskMode)
    twin.__setstate__(old)
    assert twin.state.tobytes() == mode.state.tobytes() and twin.state.any()
    assert twin.cfg.tobytes() == mode.cfg.tobytes()
