"""`Cobot7Env`: joins an :class:`~cobot7_env.envs.arm.Arm` and a task (track or reach), MujocoEnv-style.

``reset()`` seeds, has the task choose its reference (or goal) and start pose from ``np_random``,
resets the robot's plant there, then returns ``reset_model()``'s observation and
``_get_reset_info()``. ``step()`` runs the robot's control mode for one action period, then builds the
observation, reward (``_get_rew`` -> (reward, reward_info)), termination and info.

Every input is checked before anything changes (:mod:`._checks`); a bad one raises from
:mod:`cobot7_env.errors`, naming the argument. ``step()`` after ``terminated``, before the first
``reset()`` or after ``close()`` raises :class:`ResetNeeded` (Gymnasium's ``ResetNeeded`` too, as its
OrderEnforcing wrapper raises before the first reset). Truncation is the ``TimeLimit`` wrapper's, which
``gym.make`` adds: as in Gymnasium, it does not stop a step after ``truncated`` (SB3's ``Monitor`` does;
vector envs and SB3's VecEnvs reset first, so no caller steps a finished episode).
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np

from ..errors import Cobot7Error, Cobot7TypeError, Cobot7ValueError
from ..plants.cameras import DEFAULT_CAMERAS, DEFAULT_IMAGE_SIZE, DEFAULT_OBS_MODE
from ..tasks.base import Reference
from ..tasks.features import Features, features, limit_closeness, limit_contacts
from ..tasks.interface import Task
from . import _checks
from .arm import Arm
from .pixels import Drawing, PixelObservation

__all__ = ["Cobot7Env", "ResetNeeded", "DisplayError", "check_display"]

N_PATH_MARKERS = 30
DEFAULT_WIDTH, DEFAULT_HEIGHT = 480, 360  # rgb_array frame, pixels


class ResetNeeded(Cobot7Error, gym.error.ResetNeeded):
    """``step()`` or ``render()`` on an env whose episode has ended (or not begun): call ``reset()``."""


class DisplayError(Cobot7Error, RuntimeError):
    """``render_mode="human"`` without a display to open the PyBullet GUI on."""


class Cobot7Env(gym.Env):
    """The base of the cobot7 environments (see the per-ID classes for the full documentation).

    Args:
        robot: the arm (plant, control mode, action space).
        task: a :class:`~cobot7_env.tasks.interface.Task` (TrackTask, ReachTask, ...) on the same
            nominal model and with the same ``joint_limits``.
        render_mode: None, "rgb_array" (TinyRenderer, works headless) or "human" (PyBullet GUI).
        width, height: rgb_array frame size, pixels (ints in [1, ``MAX_FRAME_SIZE``]).
        obs_mode, cameras, image_size: the observation: the task's ("state"), or camera images
            (:mod:`cobot7_env.envs.pixels`).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 100}  # noqa: RUF012  (gymnasium.Env declares it a plain dict)

    def __init__(
        self,
        robot: Arm,
        task: Task,
        render_mode: str | None = None,
        width: int = DEFAULT_WIDTH,
        height: int = DEFAULT_HEIGHT,
        obs_mode: str = DEFAULT_OBS_MODE,
        cameras=DEFAULT_CAMERAS,
        image_size=DEFAULT_IMAGE_SIZE,
    ):
        if not isinstance(task, Task):
            raise Cobot7TypeError(
                f"task: expected a cobot7_env.tasks.interface.Task (TrackTask, ReachTask or "
                f"another subclass), got {_checks.short_repr(task)} ({type(task).__name__})"
            )
        if robot.model is not task.model:
            raise Cobot7ValueError("robot and task must share one nominal model (robot.model is not task.model)")
        if robot.joint_limits != task.joint_limits:
            raise Cobot7ValueError(
                f"robot and task must handle joint limits alike, got robot.joint_limits = "
                f"{robot.joint_limits!r} and task.joint_limits = {task.joint_limits!r}"
            )
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise Cobot7ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        self.robot, self.task, self.model = robot, task, robot.model
        self._enforce = robot.joint_limits == "enforce"  # limits held by the plant: no termination
        self._has_success = task.has_success
        width, height = _checks.frame_size("width", width), _checks.frame_size("height", height)
        self._pixels = PixelObservation(task.observation_space, obs_mode, cameras, image_size)
        if self._pixels.depth and not Drawing.renders_depth(robot.plant_name):
            raise Cobot7ValueError(
                f"obs_mode='rgbd' needs a renderer with depth, but plant {robot.plant_name!r}'s has none; "
                f"expected obs_mode 'rgb' or 'state+rgb'"
            )
        self.render_mode, self.width, self.height = render_mode, width, height
        self.obs_mode, self.cameras, self.image_size = obs_mode, self._pixels.cameras, self._pixels.shape
        self._draws = render_mode is not None or self._pixels.pixels  # markers in the scene
        self._drawing = Drawing(robot)
        self.action_space = robot.action_space
        self.observation_space = self._pixels.space
        # An instance copy: the class-level metadata, shared by every instance, stays untouched.
        self.metadata = {**type(self).metadata, "render_fps": int(round(1.0 / (robot.dt * robot.n_ticks)))}
        self._markers: list[int] = []  # the marker bodies drawn in _marker_sim
        self._marker_sim: Any = None
        self._camera: dict[str, Any] = {}
        self._ended: str | None = "before the first reset()"  # why step() needs a reset first; None while running

    # --- reset -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """``seed``: None or an int >= 0; ``options``: None or ``{}`` (these envs take no options)."""
        seed = _checks.seed(seed)
        _checks.reset_options(options)
        super().reset(seed=seed)
        obs = self.reset_model()
        self._ended = None
        return obs, self._get_reset_info()

    def reset_model(self):
        q0 = self.task.reset(self.np_random)
        self.robot.reset(q0, self.task.reference, self.np_random)
        if self._draws:
            self._place_markers()
        obs, self._info = self._observe(False, "")
        del self._info["_features"]
        return self._with_images(obs)

    def _get_reset_info(self) -> dict:
        # The keys of a step's info: the reward terms are 0.0 (no reward is paid at reset).
        return {**self._info, **{f"reward_{term}": 0.0 for term in self.task.reward_terms}}

    @property
    def dt(self) -> float:
        """The action period, s (0.01 at the default 100 Hz), as Gymnasium's MuJoCo envs have it."""
        return self.robot.dt * self.robot.n_ticks

    # --- step --------------------------------------------------------------------------------
    def step(self, action):
        if self._ended is not None:
            raise ResetNeeded(f"step() {self._ended}: call reset() first")
        self.robot.set_action(action)  # raises on a bad action (Arm._checked), before any physics
        q, qd = self.robot.q, self.robot.qd
        reason = ""
        # a Python sum is a cheaper finiteness test; it can only raise a false alarm (a finite
        # sum overflowing), which the exact test clears
        if not math.isfinite(sum(q.tolist()) + sum(qd.tolist())) and not (
            np.isfinite(q).all() and np.isfinite(qd).all()
        ):
            reason = "non_finite_state"
        elif not self._enforce and (np.any(q < self.model.q_min) or np.any(q > self.model.q_max)):
            reason = "joint_limit"
        terminated = bool(reason)
        if terminated:
            self._ended = f"after the episode terminated ({reason})"
        obs, info = self._observe(terminated, reason)
        reward, reward_info = self._get_rew(info["_features"], obs, info, terminated)
        del info["_features"]
        info.update(reward_info)
        self._info = info
        if self.render_mode == "human":
            self.render()
        return self._with_images(obs), reward, terminated, False, info

    def _get_rew(self, f: Features, obs, info: dict, terminated: bool) -> tuple[float, dict]:
        """(reward, reward_info): the task's reward and each of its terms (their sum is the reward)."""
        return self.task._get_rew(f, self.robot.effort, terminated, obs, info)

    def _observe(self, terminated: bool, reason: str):
        robot = self.robot
        q, qd = robot.q, robot.qd
        if reason == "non_finite_state":  # keep obs and info finite; the episode has ended
            q = np.nan_to_num(q, nan=0.0, posinf=0.0, neginf=0.0)
            qd = np.nan_to_num(qd, nan=0.0, posinf=0.0, neginf=0.0)
        ref = self._reference()
        f_true = features(self.model, q, qd, ref, robot.tick)
        qm, qdm = robot.get_obs()
        f = f_true if (qm is robot.q or reason) else features(self.model, qm, qdm, ref, robot.tick)
        obs = self.task.get_obs(f, f_true)  # the task's; the env's (with images) is returned
        info = {
            "position_error_m": math.sqrt(float(np.dot(f_true.position_error, f_true.position_error))),
            "orientation_error_rad": f_true.angle,
            "joint_limit_margin": float(np.minimum.reduce(f_true.margin)),  # margin.min(), unwrapped
            "torque_saturated": robot.saturated,
            "effort": robot.effort,
            "limit_closeness": limit_closeness(f_true.margin),
            "violation": terminated,
            "termination_reason": reason,
            "time_s": robot.tick * robot.dt,
        }
        if self._enforce:  # the joints on a limit stop (the reward's limit_contact term)
            info["limit_contacts"] = limit_contacts(self.model, q)
        info.update(self.task.extra_info(f_true))
        if self._has_success:
            info["is_success"] = bool(self.task.success(obs))
        info["_features"] = f_true
        return obs, info

    @property
    def state_observation(self):
        """The task's state observation (obs_mode "state"'s) of the last reset or step, also under
        camera observations, which may leave it out: what the expert acts on."""
        return self._state_obs

    _state_obs = None  # before the first reset

    def _with_images(self, obs):
        """The env's observation from the task's: the cameras' images added (obs_mode)."""
        self._state_obs = obs
        pix = self._pixels
        if not pix.pixels:
            return obs
        return pix.observation(obs, self._drawing.images(pix.cameras, pix.shape, pix.depth))

    def _reference(self) -> Reference:
        """This episode's reference, which the task's reset() sets."""
        ref = self.task.reference
        if ref is None:
            raise Cobot7ValueError(
                f"task: {type(self.task).__name__}.reset() set no reference (Task.reference), "
                f"which the control modes and the features need"
            )
        return ref

    # --- rendering ---------------------------------------------------------------------------
    def _place_markers(self) -> None:
        """Spheres along the reference path (and at the goal), which TinyRenderer draws; the
        camera looks at the middle of the arm's base and the path."""
        sim = self._drawing.renderer  # the plant's, or the render-only scene of one that has none
        ref = self._reference()
        pts = ref.eta[np.linspace(0, ref.n, N_PATH_MARKERS).round().astype(int), :3]
        goal = self.task.goal
        # A goal task's path is the expert's hidden reference (Reach): not in a camera observation,
        # whose agent sees only the goal, as the state observation does
        drawn = pts if goal is None or not self._pixels.pixels else pts[:0]
        if self._marker_sim is not sim:
            self._markers = [sim.add_marker(p, 0.006, (1.0, 0.5, 0.0, 1.0)) for p in drawn]
            if goal is not None:
                self._markers.append(sim.add_marker(goal, 0.015, (0.1, 0.8, 0.2, 1.0)))
            self._marker_sim = sim
        else:  # move the existing ones (the sim has no remove; bodies would pile up)
            for body, p in zip(self._markers, list(drawn) + ([goal] if goal is not None else [])):
                sim.move_body(body, p)
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        target = (0.5 * centre[0], 0.5 * centre[1], 0.35)
        # A three-quarter view from the path's side (chosen by eye on the paper's paths and Reach):
        # the arm's links spread out and the path is not hidden behind the forearm.
        yaw = float(np.degrees(np.arctan2(centre[1], centre[0]))) + 150.0
        self._camera = {"target": target, "distance": 1.3, "yaw": yaw, "pitch": -35.0}
        if self.render_mode == "human":  # the GUI's camera: the rgb_array view
            sim.set_camera(**self._camera)

    def render(self):
        if self.render_mode == "rgb_array":
            if self.robot.plant is None:
                raise ResetNeeded("render() before the first reset() or after close(): call reset() first")
            return self._drawing.render(self.width, self.height, **self._camera)
        return None  # "human": the GUI draws itself; None: nothing to render

    def close(self) -> None:
        self.robot.close()
        self._drawing.close()
        self._marker_sim = None
        self._ended = "after close()"

    # --- copies ------------------------------------------------------------------------------
    # pickle, copy.deepcopy and cloudpickle copy the whole state (np_random, the task's reference
    # and goal, the arm's tick, mismatch draw and mode state); the plant rebuilds its engine from
    # its constructor's arguments at the same joint state (PyBulletPlant: a new client). The
    # markers are the engine's bodies: the copy places its own.
    def __getstate__(self) -> dict:
        return {**self.__dict__, "_markers": [], "_marker_sim": None}

    def __setstate__(self, state: dict) -> None:
        state.setdefault("_ended", None if state["robot"].plant is not None else "before the first reset()")
        state.setdefault("_has_success", state["task"].has_success)  # pickled before it was kept
        if "_pixels" not in state:  # pickled before obs_mode: the state observation
            state["_pixels"] = PixelObservation(state["task"].observation_space, "state", DEFAULT_CAMERAS, 84)
            state.update(obs_mode="state", cameras=DEFAULT_CAMERAS, image_size=(84, 84))
            state["_draws"] = state["render_mode"] is not None
            state["_drawing"] = Drawing(state["robot"])
        self.__dict__.update(state)
        if self._draws and self.robot.plant is not None and self.task.reference is not None:
            self._place_markers()


def check_display(render_mode: str | None) -> bool:
    """True if the PyBullet GUI is wanted; a clear error if it cannot open."""
    if render_mode != "human":
        return False
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise DisplayError(
            "render_mode='human' opens the PyBullet GUI, which needs a display, but "
            "DISPLAY is not set; use render_mode='rgb_array' (TinyRenderer, headless)"
        )
    return True
