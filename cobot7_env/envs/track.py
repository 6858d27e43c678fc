"""`cobot7/TrackCircle-v0`, `cobot7/TrackLine-v0`, `cobot7/TrackRandom-v0`: follow a reference
end-effector trajectory with the redundant 7-DOF cobot."""

from __future__ import annotations

from ..tasks.track import (
    DEFAULT_PATH,
    OBS_SIZE,
    RANDOM_ARC_RADIUS_M,
    RANDOM_DURATION_S,
    RANDOM_LINE_LENGTH_M,
    RANDOM_REGION,
    TrackRewardWeights,
    TrackTask,
)
from . import _doc, arguments
from .arguments import Argument
from .core import Cobot7Env

_LO, _HI = RANDOM_REGION
_LINE, _CIRCLE, _RANDOM = "cobot7/TrackLine-v0", "cobot7/TrackCircle-v0", "cobot7/TrackRandom-v0"
_WEIGHTS = arguments.reward_weights(
    TrackRewardWeights,
    {
        "position": "w of the position term, 1/m",
        "orientation": "w of the orientation term, 1/rad",
        "effort": "w of the effort term",
        "limit": "w of the joint-limit closeness term",
        "alive": "reward per step while not terminated",
        "limit_contact": 'w of the limit-contact term (joint_limits="enforce"), per joint on a stop',
    },
)
#: The signature: path, the shared head, the weights, the shared tail, then the weight that came
#: later (v0, later: joint_limits), last so that positional calls of the first version still work.
ARGUMENTS = arguments.Arguments(
    [Argument("path", DEFAULT_PATH, '"circle", "line" (the paper\'s cases) or "random" (set by the ID)', "str")],
    arguments.HEAD,
    [_WEIGHTS[t] for t in ("position", "orientation", "effort", "limit", "alive")],
    arguments.TAIL,
    [_WEIGHTS["limit_contact"]],
)


@_doc.with_arguments(ARGUMENTS)
class TrackEnv(Cobot7Env):
    __doc__ = f"""
    ## Description
    The redundant 7-DOF cobot of the paper (docs/model.md) follows a reference end-effector
    trajectory: position and orientation timed by the paper's eq. (26), tool pointing down.

    | ID | path | reference | episode |
    |---|---|---|---|
    | `cobot7/TrackLine-v0` | `"line"` | the paper's Case 2: A = {_doc.LINE_A} to B = {_doc.LINE_B} m | {_doc.DURATION["line"]} s, {_doc.steps(_LINE)} steps |
    | `cobot7/TrackCircle-v0` | `"circle"` | the paper's Case 1: half circle A to B, R = {_doc.CIRCLE_RADIUS} m | {_doc.DURATION["circle"]} s, {_doc.steps(_CIRCLE)} steps |
    | `cobot7/TrackRandom-v0` | `"random"` | a random line ({RANDOM_LINE_LENGTH_M[0]:g}-{RANDOM_LINE_LENGTH_M[1]:g} m) or arc (R {RANDOM_ARC_RADIUS_M[0]:g}-{RANDOM_ARC_RADIUS_M[1]:g} m, 90-270 deg, plane tilted <= 30 deg) inside x {_LO[0]:g}-{_HI[0]:g}, y {_LO[1]:g} to {_HI[1]:g}, z {_LO[2]:g}-{_HI[2]:g} m, yaw change <= 0.5 rad, new every reset | {RANDOM_DURATION_S:g} s, {_doc.steps(_RANDOM)} steps |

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

    {_doc.CAMERAS}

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
    The registered ``max_episode_steps``: the end of the path at 100 Hz ({_doc.steps(_LINE)}, {_doc.steps(_CIRCLE)}, {_doc.steps(_RANDOM)} steps). With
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
    * v0, later: the ``torque_delay_ticks`` argument and ``randomize`` key (default 0: the behaviour of
      the initial version; n: the motor torque reaches the joints n physics ticks late), and the
      ``joint_speed_limit`` argument and key (default inf: no limit, as before).
    * v0, later: ``residual_fraction`` also takes one value per joint (a number, the default, as before).
    * v0, later: the ``nominal_drives`` argument (default True; no effect on a model without
      ``[drives]``, as every model before them).
    {_doc.CAMERAS_VERSION}
    {_doc.NOMINAL_PROBABILITY_VERSION}
    """  # noqa: E501  (Markdown table rows cannot wrap)

    @arguments.takes(ARGUMENTS)
    def __init__(self, values: dict):
        model = arguments.model(values)
        robot = arguments.arm(model, values)
        weights = arguments.weights_of(TrackRewardWeights, values)
        task = TrackTask(model, path=values["path"], dt=robot.dt, weights=weights, joint_limits=values["joint_limits"])
        super().__init__(robot, task, **arguments.render(values))
