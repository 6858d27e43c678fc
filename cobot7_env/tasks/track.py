"""`TrackTask`: follow a reference end-effector trajectory (the paper's two cases, or random ones).

The task owns the reference (Cartesian and the CLIK joint reference), the observation built from
it, and the dense reward. Randomness comes only from the ``rng`` passed to :meth:`TrackTask.reset`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from gymnasium import spaces

from ..errors import SamplingError, require_one_of
from ..model import kinematics as kin
from ..model.params import Model
from ..motion import ik
from ..motion.cases import SPEC_START_Q_DEG, paper_case, start_configuration
from ..motion.trajectory import TOOL_DOWN, Arc, Line, Trajectory
from .base import (
    DEFAULT_JOINT_LIMITS,
    Reference,
    RewardWeights,
    check_joint_limits,
    make_reference,
    model_key,
)
from .features import Features, limit_closeness
from .interface import Task

PATHS = ("circle", "line", "random")
DEFAULT_PATH = "line"
#: Box (low, high) every point of a random path lies in, m, base frame: around the paper's paths,
#: reachable with the tool down by the elbow-up branch of the cases' start configurations.
RANDOM_REGION = (np.array([0.22, -0.52, 0.18]), np.array([0.45, -0.20, 0.38]))
RANDOM_DURATION_S = 4.0  # every random path takes this long (the registered time limit)
RANDOM_LINE_LENGTH_M = (0.10, 0.25)
RANDOM_ARC_RADIUS_M = (0.05, 0.12)
RANDOM_YAW_CHANGE_RAD = 0.5  # |psi change| over a random path, at most
START_MARGIN = 0.10  # smallest joint-limit margin (fraction of range) of a start pose
PATH_MARGIN = 0.05  # ... and along a random path's joint reference
OBS_SIZE = 34
MAX_ATTEMPTS = 1000  # rejection-sampling bound (a few draws suffice in practice)

_CACHE: dict = {}


@dataclasses.dataclass(frozen=True)
class TrackRewardWeights(RewardWeights):
    """Weights of the Track reward terms (the defaults of the Track environments' arguments)."""

    position: float = 10.0  # -w |p_d - p|, 1/m
    orientation: float = 1.0  # -w angle(R_d, R), 1/rad
    effort: float = 0.1  # -w mean((tau / tau_max)^2)
    limit: float = 1.0  # -w limit_closeness(margin)
    alive: float = 1.0  # +w per step while not terminated
    limit_contact: float = 1.0  # joint_limits="enforce": -w per joint on a limit stop, per step


def paper_reference(model: Model, case: str, dt: float) -> tuple[np.ndarray, Reference]:
    """(q0, reference) of a paper case, computed once per process and model (~0.1 s)."""
    key = (model_key(model), case, dt)
    if key not in _CACHE:
        q0 = start_configuration(model, case)
        ref = make_reference(model, paper_case(case), q0, dt).pickle_as(_paper_reference, model, case, dt)
        _CACHE[key] = (q0, ref)
    return _CACHE[key]


def _paper_reference(model: Model, case: str, dt: float) -> Reference:
    # How a paper case's reference pickles: a few bytes, rebuilt (or found) in the cache.
    return paper_reference(model, case, dt)[1]


def _inside(points: np.ndarray) -> bool:
    return bool(np.all(points >= RANDOM_REGION[0]) and np.all(points <= RANDOM_REGION[1]))


def random_trajectory(rng: np.random.Generator) -> Trajectory:
    """A random line or arc inside RANDOM_REGION, tool down, with a random yaw change."""
    lo, hi = RANDOM_REGION
    for _ in range(MAX_ATTEMPTS):
        if rng.random() < 0.5:
            a = rng.uniform(lo, hi)
            d = rng.normal(size=3)
            b = a + rng.uniform(*RANDOM_LINE_LENGTH_M) * d / np.linalg.norm(d)
            path: Line | Arc = Line(a, b)
        else:
            tilt, azimuth = rng.uniform(0, np.radians(30)), rng.uniform(-np.pi, np.pi)
            normal = np.array([np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), np.cos(tilt)])
            path = Arc.from_plane(
                rng.uniform(lo, hi),
                rng.uniform(*RANDOM_ARC_RADIUS_M),
                normal * rng.choice([-1.0, 1.0]),
                rng.uniform(-np.pi, np.pi),
                rng.uniform(np.pi / 2, 1.5 * np.pi),
            )
        if _inside(path.point(np.linspace(*path.s_range, 41))[0]):
            yaw = rng.uniform(-RANDOM_YAW_CHANGE_RAD, RANDOM_YAW_CHANGE_RAD)
            return Trajectory(path, RANDOM_DURATION_S, TOOL_DOWN.copy(), TOOL_DOWN + [yaw, 0.0, 0.0], "random")
    raise SamplingError(f"no random path inside RANDOM_REGION after {MAX_ATTEMPTS} draws")


def random_reference(model: Model, rng: np.random.Generator, dt: float) -> tuple[np.ndarray, Reference]:
    """A random trajectory from a valid start pose (IK at its start, tool down, elbow up, margin >=
    START_MARGIN) whose CLIK joint reference keeps PATH_MARGIN and half the velocity limits."""
    seed = np.radians(SPEC_START_Q_DEG["line"])
    for _ in range(MAX_ATTEMPTS):
        traj = random_trajectory(rng)
        eta0 = traj.sample(0.0)[0]
        try:
            q0 = ik.solve_ik(model, eta0[:3], eta0[3:], seed)
            if np.min(kin.limit_margin(model, q0)) < START_MARGIN:
                continue
            ref = make_reference(model, traj, q0, dt)
        except ik.IKError:
            continue
        if kin.limit_margin(model, ref.q).min() >= PATH_MARGIN and np.all(np.abs(ref.qd) <= 0.5 * model.qd_max):
            return q0, ref
    raise SamplingError(f"no valid random path (start pose, joint margins) after {MAX_ATTEMPTS} draws")


class TrackTask(Task):
    """Track the reference of ``path`` ("circle", "line": the paper's cases; "random": new each reset).

    Reward terms (weights ``weights``, a :class:`TrackRewardWeights`; the reward is their sum):
    position -w |p_d - p| (m), orientation -w angle(R_d, R) (rad), effort -w mean((tau/tau_max)^2),
    limit -w limit_closeness(margin), alive +w per step while not terminated; with
    ``joint_limits="enforce"`` also limit_contact -w per joint on a limit stop (the step's
    ``info["limit_contacts"]``, which the env adds in that mode).
    """

    observation_space = spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)

    def __init__(
        self,
        model: Model,
        path: str = DEFAULT_PATH,
        dt: float = 1e-3,
        weights: TrackRewardWeights | None = None,
        joint_limits: str = DEFAULT_JOINT_LIMITS,
    ):
        require_one_of("path", path, PATHS, wording=" must be")
        self.joint_limits = check_joint_limits(joint_limits)
        self.model, self.path, self.dt = model, path, dt
        self.weights = TrackRewardWeights() if weights is None else weights
        self.reference: Reference | None = None

    @property
    def reward_terms(self) -> tuple[str, ...]:
        """The reward's terms, in ``info`` as ``reward_<term>`` (in this order)."""
        return ("position", "orientation", "effort", "limit", "alive") + (
            ("limit_contact",) if self.joint_limits == "enforce" else ()
        )

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        """Choose this episode's reference; returns the start configuration q0 (7,), rad."""
        if self.path == "random":
            q0, self.reference = random_reference(self.model, rng, self.dt)
        else:
            q0, self.reference = paper_reference(self.model, self.path, self.dt)
        return q0.copy()

    def get_obs(self, f: Features, f_true: Features) -> np.ndarray:
        """The observation from the measured features (``f_true``: the true ones, unused here)."""
        return np.concatenate(
            [f.q_norm, f.qd_norm, f.position_error, f.orientation_error, f.eta_d_dot, f.margin, [f.phase]]
        ).astype(np.float32)

    def _get_rew(self, f: Features, effort: float, terminated: bool, obs, info: dict) -> tuple[float, dict]:
        w = self.weights
        reward_info = {
            "reward_position": -w.position * math.sqrt(float(np.dot(f.position_error, f.position_error))),
            "reward_orientation": -w.orientation * f.angle,
            "reward_effort": -w.effort * effort,
            "reward_limit": -w.limit
            * (info["limit_closeness"] if "limit_closeness" in info else limit_closeness(f.margin)),
            "reward_alive": 0.0 if terminated else w.alive,
        }
        if self.joint_limits == "enforce":
            reward_info["reward_limit_contact"] = -w.limit_contact * info["limit_contacts"]
        return float(sum(reward_info.values())), reward_info

    def extra_info(self, f: Features) -> dict:
        return {}
