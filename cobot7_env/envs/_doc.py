"""Docstring pieces the environments share (tests/envs check them against the code).

The numbers come from the code (the model's limits, the CLIK gains, the arguments' defaults and
meanings of :mod:`cobot7_env.envs.arguments`): the docstrings cannot drift from it.
"""

from __future__ import annotations

from typing import cast

from ..model.params import Model
from ..motion.cases import CASE_DURATION_S, CASE_POINTS, paper_case
from ..motion.clik import ClikConfig
from ..motion.trajectory import Arc
from ..tasks.features import LIMIT_CONTACT_TOL_RAD
from . import _SPECS


def fmt(value) -> str:
    return f"`{value!r}`"


def numbers(values) -> str:
    """(120, 120, 60, ...) of an array; one number if all are equal."""
    values = [f"{float(x):g}" for x in values]
    return values[0] if len(set(values)) == 1 else f"({', '.join(values)})"


def argument_table(arguments) -> str:
    """The Markdown table of an env's :class:`~cobot7_env.envs.arguments.Arguments`, in signature
    order: each one's name, default and meaning."""
    lines = ["| Parameter | Default | Description |", "|---|---|---|"]
    lines += [f"| `{a.name}` | {fmt(a.default)} | {a.help} |" for a in arguments.arguments]
    return "\n    ".join(lines)


def with_arguments(arguments):
    """Class decorator: fills the ``{arguments}`` slot of the class docstring from its arguments."""

    def decorate(cls):
        cls.__doc__ = cls.__doc__.replace("{arguments}", argument_table(arguments))
        return cls

    return decorate


def point(p) -> str:
    """(x, y, z) of a point, each number as the model file has it."""
    return f"({', '.join(f'{float(x):g}' for x in p)})"


def steps(env_id: str) -> int:
    """The registered ``max_episode_steps`` of ``env_id`` (envs/__init__.py)."""
    return _SPECS[env_id][1]


#: The paper's cases as the model file gives them (data/cobot7.toml [cases.*]): the line's end
#: points, m; the circle's radius |AB| / 2, m, to 10 um; each case's duration, s.
LINE_A, LINE_B = (point(p) for p in CASE_POINTS["line"])
CIRCLE_RADIUS = f"{cast(Arc, paper_case('circle').path).radius:.5f}"
DURATION = {case: f"{t:g}" for case, t in CASE_DURATION_S.items()}

_MODEL, _CLIK = Model.default(), ClikConfig()
TAU_MAX = numbers(_MODEL.tau_max)
QD_MAX = numbers(_MODEL.qd_max)

ACTION_SPACE = f"""## Action Space
    ``Box(-1.0, 1.0, (7,), float32)`` (``(6,)`` in task mode); values outside [-1, 1] are clipped, a
    NaN, an inf or another shape raises ``ValueError`` before anything reaches PyBullet. One action
    is held for ``1000 / action_rate_hz`` physics ticks at 1 kHz (10 by default).

    | control | action means | scale |
    |---|---|---|
    | `"torque"` | joint torque tau_i = a_i tau_max,i (zero-order hold) | tau_max = {TAU_MAX} N m |
    | `"residual"` | added to the computed torque (eq. 25, nominal model) that tracks the CLIK joint reference, recomputed at every tick | `residual_fraction` * tau_max |
    | `"task"` | indices 0-2: end-effector velocity (x, y, z)', m/s; 3-5: Z-Y-X angle rates (psi, theta, phi)', rad/s (shape (6,)). The command ramps linearly from the previous one over the step; CLIK (eq. 19 with its null-space joint-midrange term, K = {numbers([_CLIK.K])}, alpha = {_CLIK.alpha:g}) integrates the joint reference at every tick (explicit Euler, 1 ms) and computed torque tracks it | `max_linear_speed`, `max_angular_speed` |

    In every mode the motor torque is saturated at tau_max (``info["torque_saturated"]``)."""  # noqa: E501  (Markdown table rows cannot wrap)

#: The rows of the joint state every task's observation starts with (tasks.features.JOINT_POSITIONS, ...).
JOINT_ROWS = f"""| 0-6 | joint positions, 2 (q - q_mid) / (q_max - q_min) | [-1, 1] inside the limits | - |
    | 7-13 | joint velocities qd / qd_max (qd_max = {QD_MAX} rad/s) | unbounded | - |"""

MISMATCH = """The plant may differ from the nominal model the controllers and the expert use: ``payload_mass``
    at ``payload_offset``, ``joint_friction``, ``torque_noise_std``, ``obs_noise_std`` and
    ``torque_delay_ticks`` (the torque reaches the joints that many physics ticks late) and
    ``joint_speed_limit`` (a hard speed limit of the plant, rad/s, as the model's ``qd_limit``), each fixed
    or drawn per reset from ``randomize`` ranges (with ``np_random``, so a seed fixes them);
    ``randomize["nominal_probability"]`` (in [0, 1]) makes an episode's plant the nominal one with
    that probability."""

INFO = """``info`` always has ``position_error_m`` (m), ``orientation_error_rad`` (geodesic, rad),
    ``joint_limit_margin`` (smallest joint margin, fraction of the range), ``torque_saturated``,
    ``effort``, ``limit_closeness``, ``violation``, ``termination_reason`` ("", "joint_limit" or
    "non_finite_state"), ``time_s``, and every ``reward_<term>`` (0.0 in the reset's info, which has
    the keys of a step's); with ``joint_limits="enforce"`` also ``limit_contacts`` (the number of
    joints on a limit stop). ``env.unwrapped.dt`` is the action period, s (0.01 at 100 Hz).
    ``pickle``, ``copy.deepcopy`` and cloudpickle copy an environment with its whole state (a new
    PyBullet client at the same joint state): the copy continues as the original would.
    After ``terminated``, ``step()`` raises ``cobot7_env.envs.core.ResetNeeded`` (a Gymnasium
    ``ResetNeeded`` too) until ``reset()``, as before the first ``reset()`` and after ``close()``.
    Truncation is the ``TimeLimit`` wrapper's (``gym.make`` adds it): as in Gymnasium, a step after
    ``truncated`` is not refused (SB3's ``Monitor`` refuses it; vector envs reset first).
    ``reset(seed=...)`` takes None or an int >= 0, ``reset(options=...)`` None or ``{}`` (no options
    exist: an unknown key raises). Every bad argument, action, size or goal raises an error of
    ``cobot7_env.errors`` (a ``ValueError`` or ``TypeError``) naming it, before anything changes."""

#: The Observation Space's closing paragraph and the Version History line of the camera arguments.
CAMERAS = """With ``obs_mode`` "rgb" or "rgbd" the observation is instead a Dict of the cameras'
    images (``cameras``: "scene", "wrist"; ``Box(0, 255, (H, W, 3 or 4), uint8)``, ``image_size``
    H x W, depth the fourth channel), with "state+rgb" the images beside the state (a Box state as
    key ``state``); a goal-conditioned env keeps ``achieved_goal`` and ``desired_goal`` in every mode
    (docs/cameras.md)."""

#: Every ID's Version History line for ``randomize``'s ``nominal_probability``.
NOMINAL_PROBABILITY_VERSION = """* v0, later: ``randomize``'s ``nominal_probability`` key (absent: every draw as
      before)."""

CAMERAS_VERSION = """* v0, later: the ``obs_mode``, ``cameras`` and ``image_size`` arguments (default ``"state"``:
      the observation of the initial version)."""

JOINT_LIMITS = f"""### Joint limits
    ``joint_limits="terminate"`` (default, the behaviour of the initial version): a joint beyond its
    limit after a step ends the episode (``termination_reason`` "joint_limit"). ``"enforce"``: the
    plant holds each joint at its limits as an arm's end stops do, each engine its own way (PyBullet
    its URDF limit constraint, MuJoCo its soft limit constraint, the ideal plant and the FMU rigid,
    inelastic stops after every tick, ``cobot7_env.plants.stops``); a joint within
    {LIMIT_CONTACT_TOL_RAD:g} rad of a limit or past it is on its stop (``info["limit_contacts"]``
    counts them), and only a non-finite state ends the episode. On the ideal plant and the FMU a
    joint never ends a tick outside its limits; the other engines' stops let a joint that hits them
    pass by about its speed times their reaction time: under random full torques, up to ~0.4 rad on
    PyBullet (one 1 ms tick at the ~400 rad/s the wrist joints reach) and ~0.3 rad on MuJoCo (its
    2 ms soft stop); with the model's joint-speed limit ``qd_limit``, by at most one tick of travel
    at that speed on every plant."""
