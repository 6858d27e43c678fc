"""`cobot7/Reach-v0`: bring the end effector of the 7-DOF cobot to a random goal (goal-conditioned)."""
from __future__ import annotations

from ..tasks.reach import GOAL_MARGIN, GOAL_MIN_DISTANCE_M, GOAL_REGION, OBS_SIZE, ReachTask
from . import _doc
from .core import Cobot7Env, check_display, default_model
from .mismatch import PlantMismatch
from .arm import ArmRobot

MAX_EPISODE_STEPS = 200
ARGUMENTS = _doc.COMMON_ARGUMENTS[:3] + [
    ("reward_type", "dense", '"dense" or "sparse"'),
    ("distance_threshold", 0.01, "success radius around the goal, m"),
    ("duration", 1.5, "duration of the expert's straight-line reference to the goal, s"),
    ("reward_position_weight", 1.0, "dense: w of the goal-distance term, 1/m"),
    ("reward_orientation_weight", 0.1, "dense: w of the orientation term, 1/rad"),
    ("reward_effort_weight", 0.01, "dense: w of the effort term"),
    ("reward_limit_weight", 0.1, "dense: w of the joint-limit closeness term"),
    ("reward_termination_weight", 200.0, "penalty once on a joint-limit violation (both reward types)"),
] + _doc.COMMON_ARGUMENTS[3:]


class ReachEnv(Cobot7Env):
    __doc__ = f"""
    ## Description
    ``cobot7/Reach-v0``: the redundant 7-DOF cobot of the paper (shared/SPEC.md) brings its end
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
    | 0-6 | joint positions, 2 (q - q_mid) / (q_max - q_min) | [-1, 1] inside the limits | - |
    | 7-13 | joint velocities qd / qd_max (qd_max = 2 rad/s) | unbounded | - |
    | 14-16 | end-effector position p, base frame | workspace | m |
    | 17-19 | orientation error to tool down, wrap(eta2_d - eta2), Z-Y-X | [-pi, pi] | rad |
    | 20-26 | joint-limit margins min(q - q_min, q_max - q) / (q_max - q_min) | [0, 0.5] inside | - |
    | 27 | phase t / duration, capped at 1 | [0, 1] | - |
    | 28-30 | end-effector linear velocity J_T(q) qd, base frame | unbounded | m/s |

    ## Rewards
    ``reward_type="dense"`` (default): ``reward_position = -reward_position_weight * |goal - p|``,
    ``reward_orientation = -reward_orientation_weight * angle(tool down, R)``,
    ``reward_effort = -reward_effort_weight * mean((tau / tau_max)^2)``,
    ``reward_limit = -reward_limit_weight * sum_j max(0, 1 - margin_j / 0.1)^2``.
    ``reward_type="sparse"``: ``reward_success = -1`` while ``|goal - p| >= distance_threshold``, else 0.
    Both add ``reward_termination = -reward_termination_weight`` on the step that violates a joint
    limit, so that ending an episode early never pays. The reward is the sum of the terms (each in
    ``info``), and ``compute_reward(achieved_goal, desired_goal, info)`` returns it exactly, also for
    batches (the goal-independent terms are read from ``info``).

    ## Starting State
    At rest at the paper's line-case start configuration (tool down at (0.3534, -0.4814, 0.2818) m).

    ## Episode End
    ### Termination
    A joint beyond its limit, or a non-finite state (``info["termination_reason"]``). Reaching the
    goal does not end the episode.
    ### Truncation
    The registered ``max_episode_steps`` = {MAX_EPISODE_STEPS} (2 s at 100 Hz).
    {_doc.INFO} ``info["is_success"]`` is ``|goal - p| < distance_threshold``.

    ## Arguments
    {_doc.argument_table(ARGUMENTS)}

    ## Version History
    * v0: initial version.
    """

    def __init__(self, control: str = "torque", action_rate_hz: float = 100.0,
                 render_mode: str | None = None, reward_type: str = "dense",
                 distance_threshold: float = 0.01, duration: float = 1.5,
                 reward_position_weight: float = 1.0, reward_orientation_weight: float = 0.1,
                 reward_effort_weight: float = 0.01, reward_limit_weight: float = 0.1,
                 reward_termination_weight: float = 200.0, residual_fraction: float = 0.1,
                 max_linear_speed: float = 0.5, max_angular_speed: float = 1.0,
                 payload_mass: float = 0.0, payload_offset: tuple = (0.0, 0.0, 0.0),
                 joint_friction: float | tuple = 0.0, torque_noise_std: float = 0.0,
                 obs_noise_std: float = 0.0, randomize: dict | None = None,
                 width: int = 480, height: int = 360, model=None):
        model = default_model(model)
        gui = check_display(render_mode)
        mismatch = PlantMismatch(payload_mass, payload_offset, joint_friction, torque_noise_std,
                                 obs_noise_std, randomize)
        robot = ArmRobot(model, control, action_rate_hz, residual_fraction, max_linear_speed,
                         max_angular_speed, mismatch, gui=gui)
        task = ReachTask(model, robot.dt, reward_type, distance_threshold, duration,
                         reward_position_weight, reward_orientation_weight, reward_effort_weight,
                         reward_limit_weight, reward_termination_weight)
        super().__init__(robot, task, render_mode, width, height)

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The reward of (batches of) goals: float for one, array (n,) for n (HER relabelling)."""
        return self.task.compute_reward(achieved_goal, desired_goal, info)
