"""`cobot7/TrackCircle-v0`, `cobot7/TrackLine-v0`, `cobot7/TrackRandom-v0`: follow a reference
end-effector trajectory with the redundant 7-DOF cobot."""
from __future__ import annotations

from ..tasks.track import OBS_SIZE, RANDOM_DURATION_S, TrackTask
from . import _doc
from .core import Cobot7Env, check_display, default_model
from .mismatch import PlantMismatch
from .arm import ArmRobot

ARGUMENTS = [("path", "line", '"circle", "line" (the paper\'s cases) or "random" (set by the ID)')] + \
    _doc.COMMON_ARGUMENTS[:3] + [
    ("reward_position_weight", 10.0, "w of the position term, 1/m"),
    ("reward_orientation_weight", 1.0, "w of the orientation term, 1/rad"),
    ("reward_effort_weight", 0.1, "w of the effort term"),
    ("reward_limit_weight", 1.0, "w of the joint-limit closeness term"),
    ("reward_alive_weight", 1.0, "reward per step while not terminated"),
] + _doc.COMMON_ARGUMENTS[3:]


class TrackEnv(Cobot7Env):
    __doc__ = f"""
    ## Description
    The redundant 7-DOF cobot of the paper (shared/SPEC.md) follows a reference end-effector
    trajectory: position and orientation timed by the paper's eq. (26), tool pointing down.

    | ID | path | reference | episode |
    |---|---|---|---|
    | `cobot7/TrackLine-v0` | `"line"` | the paper's Case 2: A = (0.3534, -0.4814, 0.2818) to B = (0.2586, -0.3318, 0.2256) m | 3 s, 300 steps |
    | `cobot7/TrackCircle-v0` | `"circle"` | the paper's Case 1: half circle A to B, R = 0.13304 m | 5 s, 500 steps |
    | `cobot7/TrackRandom-v0` | `"random"` | a random line (0.10-0.25 m) or arc (R 0.05-0.12 m, 90-270 deg, plane tilted <= 30 deg) inside x 0.22-0.45, y -0.52 to -0.20, z 0.18-0.38 m, yaw change <= 0.5 rad, new every reset | {RANDOM_DURATION_S:g} s, 400 steps |

    Each reference also carries the joint trajectory the paper's CLIK (eq. 19 with its null-space
    joint-limit term) makes of it; the ``residual`` mode's computed torque and ``cobot7_env.Expert``
    track it. {_doc.MISMATCH}

    {_doc.ACTION_SPACE}

    ## Observation Space
    ``Box(-inf, inf, ({OBS_SIZE},), float32)``, from the measured (possibly noisy) joint state; the
    reference is the one at the current time (held at its end point after the path).

    | index | observation | range | unit |
    |---|---|---|---|
    | 0-6 | joint positions, 2 (q - q_mid) / (q_max - q_min) | [-1, 1] inside the limits | - |
    | 7-13 | joint velocities qd / qd_max (qd_max = 2 rad/s) | unbounded | - |
    | 14-16 | position error p_d - p, base frame | unbounded | m |
    | 17-19 | orientation error wrap(eta2_d - eta2), Z-Y-X (psi, theta, phi) | [-pi, pi] | rad |
    | 20-25 | reference velocity eta_d' (x', y', z', psi', theta', phi') | path-dependent | m/s, rad/s |
    | 26-32 | joint-limit margins min(q - q_min, q_max - q) / (q_max - q_min) | [0, 0.5] inside | - |
    | 33 | path phase t / t_f | [0, 1] | - |

    ## Rewards
    Dense, the sum of the terms (each in ``info`` as ``reward_<term>``; weights are arguments):
    ``reward_position = -reward_position_weight * |p_d - p|``,
    ``reward_orientation = -reward_orientation_weight * angle(R_d, R)``,
    ``reward_effort = -reward_effort_weight * mean((tau / tau_max)^2)`` over the ticks and joints of
    the step, ``reward_limit = -reward_limit_weight * sum_j max(0, 1 - margin_j / 0.1)^2`` (from a tenth
    of the range, 35 deg, to the limit), ``reward_alive = reward_alive_weight`` while not terminated.

    ## Starting State
    At rest at the in-limit, tool-down IK solution at the path's start (SPEC section 4's start
    configurations for the paper's cases; for random paths the one nearest the line case's seed,
    joint margin >= 0.1 of the range). No start noise: the paper's IDs start identically every time.

    ## Episode End
    ### Termination
    A joint beyond its limit (checked after each step), or a non-finite state;
    ``info["termination_reason"]`` says which.
    ### Truncation
    The registered ``max_episode_steps``: the end of the path at 100 Hz (300, 500, 400 steps). With
    another ``action_rate_hz`` pass ``max_episode_steps=round(t_f * action_rate_hz)`` to ``gym.make``.
    {_doc.INFO}

    ## Arguments
    {_doc.argument_table(ARGUMENTS)}

    ## Version History
    * v0: initial version (1 kHz PyBullet plant, CLIK + computed-torque expert).
    """

    def __init__(self, path: str = "line", control: str = "torque", action_rate_hz: float = 100.0,
                 render_mode: str | None = None, reward_position_weight: float = 10.0,
                 reward_orientation_weight: float = 1.0, reward_effort_weight: float = 0.1,
                 reward_limit_weight: float = 1.0, reward_alive_weight: float = 1.0,
                 residual_fraction: float = 0.1, max_linear_speed: float = 0.5,
                 max_angular_speed: float = 1.0, payload_mass: float = 0.0,
                 payload_offset: tuple = (0.0, 0.0, 0.0), joint_friction: float | tuple = 0.0,
                 torque_noise_std: float = 0.0, obs_noise_std: float = 0.0, randomize: dict | None = None,
                 width: int = 480, height: int = 360, model=None):
        model = default_model(model)
        gui = check_display(render_mode)
        mismatch = PlantMismatch(payload_mass, payload_offset, joint_friction, torque_noise_std,
                                 obs_noise_std, randomize)
        robot = ArmRobot(model, control, action_rate_hz, residual_fraction, max_linear_speed,
                         max_angular_speed, mismatch, gui=gui)
        task = TrackTask(model, path, robot.dt, reward_position_weight, reward_orientation_weight,
                         reward_effort_weight, reward_limit_weight, reward_alive_weight)
        super().__init__(robot, task, render_mode, width, height)
