"""Docstring pieces the environments share (tests/test_envs.py checks them against the code)."""
from __future__ import annotations

#: (name, default, meaning) of the arguments every cobot7 environment takes, in signature order.
COMMON_ARGUMENTS = [
    ("control", "torque", 'action interface: "torque", "residual" or "task" (see Action Space)'),
    ("action_rate_hz", 100.0, "env steps per second; 1000 / action_rate_hz physics ticks per step must be whole"),
    ("render_mode", None, 'None, "rgb_array" (TinyRenderer, headless) or "human" (PyBullet GUI, needs a display)'),
    ("residual_fraction", 0.1, "residual mode: action 1 adds this fraction of tau_max"),
    ("max_linear_speed", 0.5, "task mode: action 1 commands this end-effector speed per axis, m/s"),
    ("max_angular_speed", 1.0, "task mode: action 1 commands this Z-Y-X angle rate, rad/s"),
    ("payload_mass", 0.0, "unknown point mass at the end effector, kg (the controller keeps the nominal model)"),
    ("payload_offset", (0.0, 0.0, 0.0), "its position (x, y, z) in frame 7, m"),
    ("joint_friction", 0.0, "viscous joint friction b, scalar or 7 values, N m s/rad (unknown to the controller)"),
    ("torque_noise_std", 0.0, "Gaussian motor-torque noise per tick, std as a fraction of tau_max"),
    ("obs_noise_std", 0.0, "Gaussian noise on the observed joint positions (rad) and velocities (rad/s)"),
    ("randomize", None, "{key: (low, high)} drawn uniformly per reset for any of payload_mass, payload_offset, "
                        "joint_friction, torque_noise_std, obs_noise_std"),
    ("width", 480, "rgb_array frame width, pixels"),
    ("height", 360, "rgb_array frame height, pixels"),
    ("model", None, "nominal cobot7_env.Model (None: the SPEC robot)"),
]


def fmt(value) -> str:
    return f"`{value!r}`"


def argument_table(rows) -> str:
    lines = ["| Parameter | Default | Description |", "|---|---|---|"]
    lines += [f"| `{name}` | {fmt(default)} | {meaning} |" for name, default, meaning in rows]
    return "\n    ".join(lines)


ACTION_SPACE = """## Action Space
    ``Box(-1.0, 1.0, (7,), float32)`` (``(6,)`` in task mode); values outside [-1, 1] are clipped, a
    NaN, an inf or another shape raises ``ValueError`` before anything reaches PyBullet. One action
    is held for ``1000 / action_rate_hz`` physics ticks at 1 kHz (10 by default).

    | control | action means | scale |
    |---|---|---|
    | `"torque"` | joint torque tau_i = a_i tau_max,i (zero-order hold) | tau_max = (120, 120, 60, 60, 30, 30, 10) N m |
    | `"residual"` | added to the computed torque (eq. 25, nominal model) that tracks the CLIK joint reference, recomputed at every tick | `residual_fraction` * tau_max |
    | `"task"` | indices 0-2: end-effector velocity (x, y, z)', m/s; 3-5: Z-Y-X angle rates (psi, theta, phi)', rad/s (shape (6,)). The command ramps linearly from the previous one over the step; CLIK (eq. 19 with its null-space joint-midrange term, K = 100, alpha = 20) integrates the joint reference at every tick (explicit Euler, 1 ms) and computed torque tracks it | `max_linear_speed`, `max_angular_speed` |

    In every mode the motor torque is saturated at tau_max (``info["torque_saturated"]``)."""

MISMATCH = """The plant may differ from the nominal model the controllers and the expert use: ``payload_mass``
    at ``payload_offset``, ``joint_friction``, ``torque_noise_std`` and ``obs_noise_std``, each fixed
    or drawn per reset from ``randomize`` ranges (with ``np_random``, so a seed fixes them)."""

INFO = """``info`` always has ``position_error_m`` (m), ``orientation_error_rad`` (geodesic, rad),
    ``joint_limit_margin`` (smallest joint margin, fraction of the range), ``torque_saturated``,
    ``effort``, ``limit_closeness``, ``violation``, ``termination_reason`` ("", "joint_limit" or
    "non_finite_state"), ``time_s``, and after a step every ``reward_<term>``."""
