"""Camera observations (``obs_mode``): the envs' observation space and observation from the task's
and the cameras' images (:mod:`cobot7_env.plants.cameras`), in SB3's image convention.

* ``"state"``: the task's observation, unchanged (v0's).
* ``"rgb"``, ``"rgbd"``: a Dict with one key per camera, ``Box(0, 255, (H, W, 3 or 4), uint8)``
  (channel-last; depth the fourth channel). A goal-conditioned task (Reach) keeps its
  ``achieved_goal`` and ``desired_goal`` beside them (HER and ``compute_reward`` need them; the
  goal is also drawn in the scene), its ``observation`` (the joint state) left out.
* ``"state+rgb"``: the cameras beside the task's keys (a Box task observation as ``"state"``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from ..errors import Cobot7ValueError
from ..plants.base import plant_factory
from ..plants.cameras import check_cameras, check_image_shape, check_obs_mode, observe
from .arm import Arm

__all__ = ["Drawing", "PixelObservation", "STATE_KEY", "GOAL_KEYS"]

#: The key of a Box task observation beside the cameras ("state+rgb").
STATE_KEY = "state"
#: The keys of a goal-conditioned task's observation kept in "rgb" and "rgbd".
GOAL_KEYS = ("achieved_goal", "desired_goal")


class PixelObservation:
    """The observation of one ``obs_mode`` (checked, with ``cameras`` and ``image_size``, here).

    Attributes:
        mode: the obs_mode.  cameras: the camera names.  shape: (height, width), pixels.
        depth: whether images carry depth.  space: the env's observation space.
    """

    def __init__(self, state_space: spaces.Space, mode, cameras: Sequence[str] | str, image_size):
        self.mode = check_obs_mode(mode)
        self.cameras = check_cameras(cameras)
        self.shape = check_image_shape(image_size)
        self.depth = self.mode == "rgbd"
        self.pixels = self.mode != "state"
        if not self.pixels:
            self.space = state_space
            return
        channels = 4 if self.depth else 3
        images = {name: spaces.Box(0, 255, (*self.shape, channels), np.uint8) for name in self.cameras}
        if isinstance(state_space, spaces.Dict):
            if clash := sorted(set(state_space.spaces) & set(images)):
                raise Cobot7ValueError(f"cameras: {clash} are keys of the task's observation; expected other names")
            keep = (
                state_space.spaces
                if self.mode == "state+rgb"
                else {k: state_space[k] for k in GOAL_KEYS if k in state_space.spaces}
            )
        else:
            keep = {STATE_KEY: state_space} if self.mode == "state+rgb" else {}
        self._dict = isinstance(state_space, spaces.Dict)
        self._keep = tuple(keep)
        self.space = spaces.Dict({**keep, **images})

    def observation(self, state_obs, images: dict):
        """The env's observation from the task's ``state_obs`` and ``{camera: image}``."""
        if not self.pixels:
            return state_obs
        kept = {k: state_obs[k] for k in self._keep} if self._dict else {STATE_KEY: state_obs} if self._keep else {}
        return {**kept, **images}


class Drawing:
    """What draws an :class:`~cobot7_env.envs.arm.Arm`: its plant's renderer (PyBullet's,
    MuJoCo's), or for a plant without one (the ideal plant, the FMU) a render-only PyBullet scene
    kept here, posed at the arm's state for each picture."""

    def __init__(self, arm: Arm):
        self.arm = arm
        self.scene = None  # the render-only scene, built on first use

    @property
    def renderer(self):
        """The renderer (markers, cameras), None before the arm's first reset."""
        plant = self.arm.plant
        if plant is None:
            return None
        renderer = getattr(plant, "renderer", None)
        if renderer is None:
            if self.scene is None:
                from ..plants.pybullet import render_scene  # PyBullet only once something is drawn

                self.scene = render_scene(self.arm.model)
            renderer = self.scene
        return renderer

    @staticmethod
    def renders_depth(plant: str) -> bool:
        """Whether the pictures of plant ``plant`` can have depth (known before any plant is
        built): its class's ``renders_depth``, or the render-only scene's (TinyRenderer's: True)."""
        factory = plant_factory(plant)
        return bool(getattr(factory, "renders_depth", False)) if hasattr(factory, "renderer") else True

    def _posed(self):
        renderer, q = self.renderer, self.arm.q
        if renderer is not None and renderer is self.scene and np.isfinite(q).all():
            renderer.reset(q)  # the render-only scene drawn at the plant's state
        return renderer

    def render(self, width: int, height: int, **camera) -> np.ndarray:
        """The rgb_array frame (height, width, 3) uint8 of ``camera`` (``render``'s yaw and pitch)."""
        return self._posed().render(width, height, **camera)

    def images(self, names, shape: tuple[int, int], depth: bool) -> dict:
        """``{camera: image}`` of the arm as it is (:func:`cobot7_env.plants.cameras.observe`)."""
        return observe(self._posed(), self.arm.model, self.arm.q, names, shape, depth)

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()
            self.scene = None
