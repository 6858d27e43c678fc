"""`cobot7/Reach-v0`: bring the end effector of the 7-DOF cobot to a random goal (goal-conditioned)."""

from __future__ import annotations

from ..tasks.reach import (
    DEFAULT_REWARD_TYPE,
    DISTANCE_THRESHOLD_M,
    GOAL_MARGIN,
    GOAL_MIN_DISTANCE_M,
    GOAL_REGION,
    OBS_SIZE,
    REFERENCE_DURATION_S,
    ReachRewardWeights,
    ReachTask,
)
from . import _doc, arguments
from .arguments import Argument
from .core import Cobot7Env

MAX_EPISODE_STEPS = _doc.steps("cobot7/Reach-v0")
_WEIGHTS = arguments.reward_weights(
    ReachRewardWeights,
    {
        "position": "dense: w of the goal-distance term, 1/m",
        "orientation": "dense: w of the orientation term, 1/rad",
        "effort": "dense: w of the effort term",
        "limit": "dense: w of the joint-limit closeness term",
        "termination": "penalty once on a joint-limit violation (both reward types)",
        "limit_contact": 'w of the limit-contact term (joint_limits="enforce", both reward types), per joint on a stop',
    },
)
#: The signature: the shared head, the task's own, the shared tail, then the weight that came later
#: (v0, later: joint_limits), last so that positional calls of the first version still work.
ARGUMENTS = arguments.Arguments(
    arguments.HEAD,
    [
        Argument("reward_type", DEFAULT_REWARD_TYPE, '"dense" or "sparse"', "str"),
        Argument("distance_threshold", DISTANCE_THRESHOLD_M, "success radius around the goal, m", "float"),
        Argument(
            "duration", REFERENCE_DURATION_S, "duration of the expert's straight-line reference to the goal, s", "float"
        ),
    ]
    + [_WEIGHTS[t] for t in ("position", "orientation", "effort", "limit", "termination")],
    arguments.TAIL,
    [_WEIGHTS["limit_contact"]],
)


@_doc.with_arguments(ARGUMENTS)
class ReachEnv(Cobot7Env):
    __doc__ = f"""
    ## Description
    ``cobot7/Reach-v0``: the redundant 7-DOF cobot of the paper (docs/model.md) brings its end
    effector to a goal position, keeping the tool pointing down. Goals are drawn uniformly per reset
    in the box x {GOAL_REGION[0][0]:g}-{GOAL_REGION[1][0]:g}, y {GOAL_REGION[0][1]:g} to {GOAL_REGION[1][1]:g}, z {GOAL_REGION[0][2]:g}-{GOAL_REGION[1][2]:g} m,
    at least {GOAL_MIN_DISTANCE_M:g} m from the start, and kept only where a tool-down in-limit IK
    solution with a joint margin >= {GOAL_MARGIN:g} of the range exists: every goal is reachable. The
    goal-conditioned interface (Dict observation, batched ``compute_reward``, ``info["is_success"]``)
    is the one stable-baselines3's HER uses. The expert (``cobot7_env.Expert``) tracks a hidden
    straight-line reference from the start to the goal, timed by eq. (26) over ``duration``.
    {_doc.MISMATCH}

    {_doc.ACTION_SPACE}

    ## Observation Space
    ``Dict('achieved_goal': Box(-inf, inf, (3,), float32), 'desired_goal': Box(-inf, inf, (3,), float32), 'observation': Box(-inf, inf, ({OBS_SIZE},), float32))``.
    ``achieved_goal`` is the true end-effector position and ``desired_goal`` the goal (m, base
    frame); ``observation`` comes from the measured (possibly noisy) joint state:

    | index | observation | range | unit |
    |---|---|---|---|
    {_doc.JOINT_ROWS}
    | 14-16 | end-effector position p, base frame | workspace | m |
    | 17-19 | orientation error to tool down, wrap(eta2_d - eta2), Z-Y-X | [-pi, pi] | rad |
    | 20-26 | joint-limit margins min(q - q_min, q_max - q) / (q_max - q_min) | [0, 0.5] inside | - |
    | 27 | phase t / duration, capped at 1 | [0, 1] | - |
    | 28-30 | end-effector linear velocity J_T(q) qd, base frame | unbounded | m/s |

    {_doc.CAMERAS}

    ## Rewards
    ``reward_type="dense"`` (default): ``reward_position = -reward_position_weight * |goal - p|``,
    ``reward_orientation = -reward_orientation_weight * angle(tool down, R)``,
    ``reward_effort = -reward_effort_weight * mean((tau / tau_max)^2)``,
    ``reward_limit = -reward_limit_weight * sum_j max(0, 1 - margin_j / 0.1)^2``.
    ``reward_type="sparse"``: ``reward_success = -1`` while ``|goal - p| >= distance_threshold``, else 0.
    Both add ``reward_termination = -reward_termination_weight`` on the step that violates a joint
    limit (or turns non-finite), so that ending an episode early never pays, and with
    ``joint_limits="enforce"`` ``reward_limit_contact = -reward_limit_contact_weight *
    info["limit_contacts"]`` (each joint on a limit stop, every step). The reward is the sum of the
    terms (each in ``info``), and ``compute_reward(achieved_goal, desired_goal, info)`` returns it
    exactly, also for batches (the goal-independent terms are read from ``info``; the sparse reward
    also takes ``info=None``, read as no violation and no limit contact).

    ## Starting State
    At rest at the paper's line-case start configuration (tool down at {_doc.LINE_A} m).

    ## Episode End
    ### Termination
    A joint beyond its limit (with ``joint_limits="terminate"``, the default), or a non-finite
    state (``info["termination_reason"]``). Reaching the goal does not end the episode.
    {_doc.JOINT_LIMITS}
    ### Truncation
    The registered ``max_episode_steps`` = {MAX_EPISODE_STEPS} (2 s at 100 Hz).
    {_doc.INFO} ``info["is_success"]`` is ``|goal - p| < distance_threshold``.

    ## Arguments
    {{arguments}}

    ## Version History
    * v0: initial version.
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
    """  # noqa: E501  (Markdown rows and a Dict space cannot wrap)

    @arguments.takes(ARGUMENTS)
    def __init__(self, values: dict):
        model = arguments.model(values)
        robot = arguments.arm(model, values)
        weights = arguments.weights_of(ReachRewardWeights, values)
        task = ReachTask(
            model,
            dt=robot.dt,
            reward_type=values["reward_type"],
            distance_threshold=values["distance_threshold"],
            duration=values["duration"],
            weights=weights,
            joint_limits=values["joint_limits"],
        )
        super().__init__(robot, task, **arguments.render(values))

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The reward of (batches of) goals: float for one, array (n,) for n (HER relabelling)."""
        return self.task.compute_reward(achieved_goal, desired_goal, info)
