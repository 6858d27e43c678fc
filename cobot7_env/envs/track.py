"""`cobot7/TrackCircle-v0`, `cobot7/TrackLine-v0`, `cobot7/TrackRandom-v0`: follow a reference
end-effector trajectory with the redundant 7-DOF cobot."""
from __future__ import annotations

from ..tasks.track import (DEFAULT_PATH, OBS_SIZE, RANDOM_ARC_RADIUS_M, RANDOM_DURATION_S,
                           RANDOM_LINE_LENGTH_M, RANDOM_REGION, TrackRewardWeights, TrackTask)
from . import _doc
from .arm import DEFAULT_PLANT, ArmConfig
from .core import (DEFAULT_HEIGHT, DEFAULT_WIDTH, Cobot7Env, arm_from_arguments, default_model,
                   reward_weights_from_arguments)
from .mismatch import PlantMismatch

# The defaults' homes: the signature below reads them, the Arguments table reads the signature.
_ARM, _MISMATCH, _WEIGHTS = ArmConfig(), PlantMismatch(), TrackRewardWeights()
_LO, _HI = RANDOM_REGION
MEANINGS = {
    "path": '"circle", "line" (the paper\'s cases) or "random" (set by the ID)',
    "reward_position_weight": "w of the position term, 1/m",
    "reward_orientation_weight": "w of the orientation term, 1/rad",
    "reward_effort_weight": "w of the effort term",
    "reward_limit_weight": "w of the joint-limit closeness term",
    "reward_alive_weight": "reward per step while not terminated",
    "reward_limit_contact_weight": 'w of the limit-contact term (joint_limits="enforce"), per joint on a stop',
}


@_doc.with_arguments(MEANINGS)
class TrackEnv(Cobot7Env):
    __doc__ = f"""
    ## Description
    The redundant 7-DOF cobot of the paper (docs/model.md) follows a reference end-effector
    trajectory: position and orientation timed by the paper's eq. (26), tool pointing down.

    | ID | path | reference | episode |
    |---|---|---|---|
    | `cobot7/TrackLine-v0` | `"line"` | the paper's Case 2: A = (0.3534, -0.4814, 0.2818) to B = (0.2586, -0.3318, 0.2256) m | 3 s, 300 steps |
    | `cobot7/TrackCircle-v0` | `"circle"` | the paper's Case 1: half circle A to B, R = 0.13304 m | 5 s, 500 steps |
    | `cobot7/TrackRandom-v0` | `"random"` | a random line ({RANDOM_LINE_LENGTH_M[0]:g}-{RANDOM_LINE_LENGTH_M[1]:g} m) or arc (R {RANDOM_ARC_RADIUS_M[0]:g}-{RANDOM_ARC_RADIUS_M[1]:g} m, 90-270 deg, plane tilted <= 30 deg) inside x {_LO[0]:g}-{_HI[0]:g}, y {_LO[1]:g} to {_HI[1]:g}, z {_LO[2]:g}-{_HI[2]:g} m, yaw change <= 0.5 rad, new every reset | {RANDOM_DURATION_S:g} s, 400 steps |

    Each reference also carries the joint trajectory the paper's CLIK (eq. 19 with its null-space
    joint-limit term) makes of it; the ``residual`` mode's computed torque and ``cobot7_env.Expert``
    track it. {_doc.MISMATCH}

    {_doc.ACTION_SPACE}

    ## Observation Space
    ``Box(-inf, inf, ({OBS_SIZE},), float32)``, from the measured (possibly noisy) joint state; the
    reference is the one at the current time (held at its end point after the path).

    | index | observation | range | unit |
    |---|---|---|---|
    {_doc.JOINT_ROWS}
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
    With ``joint_limits="enforce"`` also ``reward_limit_contact = -reward_limit_contact_weight *
    info["limit_contacts"]`` (each joint on a limit stop costs one step's alive reward by default).

    ## Starting State
    At rest at the in-limit, tool-down IK solution at the path's start (the start configurations
    of docs/model.md#cases for the paper's cases; for random paths the one nearest the line case's seed,
    joint margin >= 0.1 of the range). No start noise: the paper's IDs start identically every time.

    ## Episode End
    ### Termination
    A joint beyond its limit (checked after each step; with ``joint_limits="terminate"``, the
    default), or a non-finite state; ``info["termination_reason"]`` says which.
    {_doc.JOINT_LIMITS}
    ### Truncation
    The registered ``max_episode_steps``: the end of the path at 100 Hz (300, 500, 400 steps). With
    another ``action_rate_hz`` pass ``max_episode_steps=round(t_f * action_rate_hz)`` to ``gym.make``.
    {_doc.INFO}

    ## Arguments
    {{arguments}}

    ## Version History
    * v0: initial version (1 kHz PyBullet plant, CLIK + computed-torque expert).
    * v0, later: the ``plant`` argument (default ``"pybullet"``: the behaviour of the initial version;
      ``"mujoco"``, ``"ideal"``, ``"fmu"`` run the same model on another engine).
    * v0, later: the ``joint_limits`` argument (default ``"terminate"``: the behaviour of the initial
      version; ``"enforce"``: the plant's limit stops hold the joints, no termination at a limit,
      the ``reward_limit_contact`` term and its ``reward_limit_contact_weight``).
    """

    def __init__(self, path: str = DEFAULT_PATH, control: str = _ARM.control,
                 action_rate_hz: float = _ARM.action_rate_hz, render_mode: str | None = None,
                 reward_position_weight: float = _WEIGHTS.position,
                 reward_orientation_weight: float = _WEIGHTS.orientation,
                 reward_effort_weight: float = _WEIGHTS.effort, reward_limit_weight: float = _WEIGHTS.limit,
                 reward_alive_weight: float = _WEIGHTS.alive,
                 residual_fraction: float = _ARM.residual_fraction,
                 max_linear_speed: float = _ARM.max_linear_speed,
                 max_angular_speed: float = _ARM.max_angular_speed,
                 payload_mass: float = _MISMATCH.payload_mass, payload_offset: tuple = _MISMATCH.payload_offset,
                 joint_friction: float | tuple = _MISMATCH.joint_friction,
                 torque_noise_std: float = _MISMATCH.torque_noise_std,
                 obs_noise_std: float = _MISMATCH.obs_noise_std, randomize: dict | None = _MISMATCH.randomize,
                 width: int = DEFAULT_WIDTH, height: int = DEFAULT_HEIGHT, model=None,
                 plant: str = DEFAULT_PLANT, joint_limits: str = _ARM.joint_limits,
                 reward_limit_contact_weight: float = _WEIGHTS.limit_contact):
        model = default_model(model)
        robot = arm_from_arguments(model, locals())
        weights = reward_weights_from_arguments(TrackRewardWeights, locals())
        task = TrackTask(model, path=path, dt=robot.dt, weights=weights, joint_limits=joint_limits)
        super().__init__(robot, task, render_mode=render_mode, width=width, height=height)
