"""`ReachTask`: bring the end effector to a random goal position with the tool down (goal-conditioned).

The goal is drawn per reset inside GOAL_REGION and accepted only where an in-limit, tool-down IK
solution with a joint-limit margin >= GOAL_MARGIN exists from the start pose's branch, so every goal
is reachable. The expert's reference is a straight line from the start to the goal, timed by eq. (26)
over ``duration`` seconds (hidden from the agent). ``compute_reward`` is batched for HER.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from gymnasium import spaces

from ..errors import Cobot7TypeError, Cobot7ValueError, SamplingError, require_one_of
from ..model import kinematics as kin
from ..model.params import Model
from ..motion import checks as motion_checks
from ..motion import ik
from ..motion.cases import CASE_POINTS, start_configuration
from ..motion.trajectory import TOOL_DOWN, Line, Trajectory
from .base import (
    DEFAULT_JOINT_LIMITS,
    Reference,
    RewardWeights,
    check_joint_limits,
    check_real,
    check_reference_ticks,
    make_reference,
    model_key,
)
from .features import Features
from .interface import Task
from .track import MAX_ATTEMPTS

#: Box (low, high) goals are drawn from, m, base frame (around the paper's workspace).
GOAL_REGION = (np.array([0.25, -0.50, 0.18]), np.array([0.45, -0.25, 0.38]))
GOAL_MIN_DISTANCE_M = 0.05  # a goal is at least this far from the start
#: Where every Reach episode starts, m, base frame: the paper's line case's start point A.
START_POINT = CASE_POINTS["line"][0]
GOAL_MARGIN = 0.10  # joint-limit margin (fraction of range) of the goal's IK solution
REWARD_TYPES = ("dense", "sparse")
DEFAULT_REWARD_TYPE = "dense"
DISTANCE_THRESHOLD_M = 0.01  # success radius around the goal
REFERENCE_DURATION_S = 1.5  # the expert's straight-line reference to the goal takes this long
OBS_SIZE = 31
_START: dict = {}


@dataclasses.dataclass(frozen=True)
class ReachRewardWeights(RewardWeights):
    """Weights of the Reach reward terms (the defaults of ``cobot7/Reach-v0``'s arguments)."""

    position: float = 1.0  # dense: -w |goal - p|, 1/m
    orientation: float = 0.1  # dense: -w angle(tool down, R), 1/rad
    effort: float = 0.01  # dense: -w mean((tau / tau_max)^2)
    limit: float = 0.1  # dense: -w limit_closeness(margin)
    termination: float = 200.0  # both types: -w once on a joint-limit violation
    limit_contact: float = 1.0  # both types, joint_limits="enforce": -w per joint on a stop, per step


class ReachTask(Task):
    """Reach a goal position; success within ``distance_threshold`` (m).

    Dense reward terms: position -w |goal - p| (m), orientation -w angle(tool down, R) (rad), effort
    -w mean((tau/tau_max)^2), limit -w limit_closeness(margin), termination -w once on a
    violation. Sparse: success -1 per step while |goal - p| > distance_threshold (0 at the goal), and
    the same termination term. With ``joint_limits="enforce"`` both add limit_contact -w per joint
    on a limit stop (``info["limit_contacts"]``, which the env adds in that mode).
    ``compute_reward(achieved, desired, info)`` returns exactly the step reward; the
    goal-independent terms come from ``info``.
    """

    has_success = True

    def __init__(
        self,
        model: Model,
        dt: float = 1e-3,
        reward_type: str = DEFAULT_REWARD_TYPE,
        distance_threshold: float = DISTANCE_THRESHOLD_M,
        duration: float = REFERENCE_DURATION_S,
        weights: ReachRewardWeights | None = None,
        joint_limits: str = DEFAULT_JOINT_LIMITS,
    ):
        require_one_of("reward_type", reward_type, REWARD_TYPES, wording=" must be")
        self.joint_limits = check_joint_limits(joint_limits)
        self._contact = self.joint_limits == "enforce"
        self.distance_threshold = check_real("distance_threshold (m)", distance_threshold, positive=True)
        self.duration = check_real("duration (s)", duration, positive=True)
        motion_checks.duration("duration (s)", self.duration)  # the Trajectory's own bound, here at make
        check_reference_ticks("duration", self.duration, dt)
        self.model, self.dt, self.reward_type = model, dt, reward_type
        self.weights = ReachRewardWeights() if weights is None else weights
        box = spaces.Box(-np.inf, np.inf, (3,), np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32),
                "achieved_goal": box,
                "desired_goal": box,
            }
        )
        self.reference: Reference | None = None
        self.goal: np.ndarray = np.zeros(3)

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Draw a reachable goal; returns the start configuration (the paper's line start) (7,), rad."""
        key = model_key(self.model)
        if key not in _START:
            _START[key] = start_configuration(self.model, "line")
        q0, start = _START[key], START_POINT
        for _ in range(MAX_ATTEMPTS):
            goal = rng.uniform(*GOAL_REGION)
            if np.linalg.norm(goal - start) < GOAL_MIN_DISTANCE_M:
                continue
            try:
                qg = ik.solve_ik(self.model, goal, TOOL_DOWN, q0)
                if np.min(kin.limit_margin(self.model, qg)) < GOAL_MARGIN:
                    continue
                traj = Trajectory(Line(start, goal), self.duration, TOOL_DOWN.copy(), TOOL_DOWN.copy(), "reach")
                self.reference = make_reference(self.model, traj, q0, self.dt, lazy=True)
            except ik.IKError:
                continue
            self.goal = goal
            return q0.copy()
        raise SamplingError(f"no reachable goal in GOAL_REGION after {MAX_ATTEMPTS} draws")

    @property
    def reward_terms(self) -> tuple[str, ...]:
        """The reward's terms, in ``info`` as ``reward_<term>`` (in this order)."""
        contact = ("limit_contact",) if self._contact else ()
        if self.reward_type == "sparse":
            return ("success", "termination") + contact
        return ("position", "orientation", "effort", "limit", "termination") + contact

    def get_obs(self, f: Features, f_true: Features) -> dict:
        """Observation from the measured features; achieved_goal is the true position (the
        reward's), desired_goal the goal, m."""
        obs = np.concatenate([f.q_norm, f.qd_norm, f.p, f.orientation_error, f.margin, [f.phase], f.v])
        return {
            "observation": obs.astype(np.float32),
            "achieved_goal": f_true.p.astype(np.float32),
            "desired_goal": self.goal.astype(np.float32),
        }

    def is_success(self, achieved_goal, desired_goal) -> np.ndarray:
        return _distance(achieved_goal, desired_goal) < self.distance_threshold

    def success(self, obs: dict) -> bool:
        """The step's ``info["is_success"]``: the observation's achieved goal within the threshold."""
        return bool(self.is_success(obs["achieved_goal"], obs["desired_goal"]))

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The reward for (batches of) goals; ``info`` is one dict or a sequence of dicts, one per
        goal. The sparse reward also takes ``info=None``, read as no violation and no limit
        contact (the goal term alone, which is all the reward of gymnasium-robotics' Fetch envs);
        the dense one needs the step's info terms. Goals must be finite real (..., 3) arrays of
        one shape; a bad goal or info raises Cobot7ValueError (Cobot7TypeError for a non-number)
        naming the argument."""
        batch = _check_goals(achieved_goal, desired_goal)
        if (
            batch
            and info is not None
            and not isinstance(info, dict)
            and hasattr(info, "__len__")
            and (len(info),) != batch
        ):
            raise Cobot7ValueError(
                f"compute_reward: info has {len(info)} dicts for goals of batch shape {batch} "
                f"(one dict per goal, or one dict for all)"
            )
        return self._reward(achieved_goal, desired_goal, info)

    def _reward(self, achieved_goal, desired_goal, info):
        # compute_reward without the goal checks: the step's goals are the env's own.
        d = _distance(achieved_goal, desired_goal)
        w = self.weights
        contact = ("limit_contacts",) if self._contact else ()
        if self.reward_type == "sparse":
            extra = {} if info is None else _info_terms(info, ("violation",) + contact)
            violation = extra.get("violation", 0.0)
            r = -w.termination * violation - (d > self.distance_threshold).astype(np.float64)
        else:
            keys = ("orientation_error_rad", "effort", "limit_closeness", "violation") + contact
            extra = _info_terms(info, keys)
            r = -w.termination * extra["violation"]
            r = r - (
                w.position * d
                + w.orientation * extra["orientation_error_rad"]
                + w.effort * extra["effort"]
                + w.limit * extra["limit_closeness"]
            )
        if self._contact:
            r = r - w.limit_contact * extra.get("limit_contacts", 0.0)
        return float(r) if np.ndim(r) == 0 else r

    def _get_rew(self, f: Features, effort: float, terminated: bool, obs: dict, info: dict) -> tuple[float, dict]:
        d = float(_distance(obs["achieved_goal"], obs["desired_goal"]))
        w = self.weights
        term = -w.termination * float(terminated)
        if self.reward_type == "sparse":
            reward_info = {"reward_success": -float(d > self.distance_threshold), "reward_termination": term}
        else:
            reward_info = {
                "reward_position": -w.position * d,
                "reward_orientation": -w.orientation * f.angle,
                "reward_effort": -w.effort * effort,
                "reward_limit": -w.limit * info["limit_closeness"],
                "reward_termination": term,
            }
        if self._contact:
            reward_info["reward_limit_contact"] = -w.limit_contact * info["limit_contacts"]
        return self._step_reward(d, info), reward_info

    def _step_reward(self, d: float, info: dict) -> float:
        """``_reward`` of the step's own goals (their distance ``d``) and info, in float
        arithmetic: the same operations in the same order, so the same bits."""
        w = self.weights
        if self.reward_type == "sparse":
            r = -w.termination * float(info["violation"]) - float(d > self.distance_threshold)
        else:
            r = -w.termination * float(info["violation"])
            r = r - (
                w.position * d
                + w.orientation * float(info["orientation_error_rad"])
                + w.effort * float(info["effort"])
                + w.limit * float(info["limit_closeness"])
            )
        if self._contact:
            r = r - w.limit_contact * float(info["limit_contacts"])
        return r

    def extra_info(self, f: Features) -> dict:
        """Reach reports the distance to the goal (not to the hidden reference) as the position error."""
        x = self.goal - f.p  # np.linalg.norm's own operations for a vector, without its wrapper
        return {"position_error_m": math.sqrt(float(x.dot(x)))}


def _distance(a, b) -> np.ndarray:
    diff = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return np.sqrt(np.add.reduce(diff * diff, axis=-1))  # np.sum without its wrapper


def _check_goals(achieved_goal, desired_goal) -> tuple:
    """The goals' batch shape (their shape less the last axis, 3); a clear error on bad goals."""
    shapes = []
    for name, goal in (("achieved_goal", achieved_goal), ("desired_goal", desired_goal)):
        try:
            a = np.asarray(goal)
        except (TypeError, ValueError):  # ragged nesting
            raise Cobot7ValueError(f"compute_reward: {name} must be a (..., 3) array of positions, m") from None
        if a.dtype.kind not in "iuf":
            raise Cobot7TypeError(f"compute_reward: {name} must hold real numbers (positions, m), got dtype {a.dtype}")
        if a.ndim == 0 or a.shape[-1] != 3:
            raise Cobot7ValueError(
                f"compute_reward: {name} must be a (..., 3) array of positions, m, got shape {a.shape}"
            )
        if not np.isfinite(a).all():
            raise Cobot7ValueError(f"compute_reward: {name} has NaN or inf entries")
        shapes.append(a.shape)
    if shapes[0] != shapes[1]:
        raise Cobot7ValueError(
            f"compute_reward: achieved_goal and desired_goal must have one shape, got {shapes[0]} and {shapes[1]}"
        )
    return shapes[0][:-1]


def _info_terms(info, keys) -> dict:
    hint = "; with SB3's HerReplayBuffer pass replay_buffer_kwargs={'copy_info_dict': True}"
    if info is None:
        raise Cobot7ValueError(
            f"compute_reward: the dense reward needs the step's info terms {list(keys)}, got info=None{hint}"
        )
    if not isinstance(info, dict) and (isinstance(info, (str, bytes)) or not hasattr(info, "__iter__")):
        raise Cobot7TypeError(
            f"compute_reward: info must be a dict or a sequence of dicts (one per goal), got {type(info).__name__}"
        )
    infos = [info] if isinstance(info, dict) else list(info)
    for i in infos:
        missing = [k for k in keys if not isinstance(i, dict) or k not in i]
        if missing:
            raise Cobot7ValueError(f"compute_reward needs the step's info terms {missing}{hint}")
    try:
        if isinstance(info, dict):
            return {k: np.float64(info[k]) for k in keys}
        return {k: np.array([i[k] for i in infos], dtype=np.float64) for k in keys}
    except (TypeError, ValueError) as exc:
        raise Cobot7ValueError(f"compute_reward: info terms {list(keys)} must be numbers: {exc}") from None
