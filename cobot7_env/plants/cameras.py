"""The envs' cameras: where each one looks from (a fixed scene camera, a wrist camera on frame 7),
and how a renderer's picture becomes an observation (SB3's image convention).

A renderer (a plant's ``renderer``, or the render-only scene of a plant without one) offers::

    renderer.camera_image(view, width, height, depth) -> (rgb (H, W, 3) uint8, depth (H, W) float32 m | None)
    renderer.renders_depth        # whether ``depth=True`` gives a depth image

where ``view`` is a :class:`View` (eye, target, up in the base frame, m; vertical field of view,
deg; near and far clip planes, m). :func:`observe` turns the pictures of the named cameras into
the ``{camera: image}`` of an observation: uint8, channel-last (H, W, 3) for RGB, (H, W, 4) with
depth as a fourth uint8 channel (why uint8: docs/cameras.md).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence

import numpy as np

from ..errors import Cobot7TypeError, Cobot7ValueError, short_repr
from ..model.kinematics import fk_fast
from ..model.params import Model
from .base import check_image_size

__all__ = [
    "OBS_MODES",
    "DEFAULT_OBS_MODE",
    "DEFAULT_CAMERAS",
    "DEFAULT_IMAGE_SIZE",
    "Camera",
    "View",
    "CAMERAS",
    "check_obs_mode",
    "check_cameras",
    "check_image_shape",
    "orbit_view",
    "depth_to_uint8",
    "observe",
]

#: ``obs_mode``: the joint-state observation (v0's), camera images, images with depth, or both.
OBS_MODES = ("state", "rgb", "rgbd", "state+rgb")
DEFAULT_OBS_MODE = "state"
DEFAULT_CAMERAS = ("scene",)
#: 84 x 84: the Atari/DQN size SB3's NatureCNN was designed for (its smallest workable input is 36).
DEFAULT_IMAGE_SIZE = 84


@dataclasses.dataclass(frozen=True)
class View:
    """One picture's camera: ``eye``, ``target``, ``up`` (3,) in the base frame, m; ``fovy`` the
    vertical field of view, deg; ``near``, ``far`` the clip planes, m (also depth's range);
    ``fixed``: the camera stays where it is from picture to picture (a renderer may then keep what
    it draws of the unmoving floor: TinyRenderer's does, docs/cameras.md#speed)."""

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fovy: float
    near: float
    far: float
    fixed: bool = False


@dataclasses.dataclass(frozen=True)
class Camera:
    """A named camera, fixed in the base frame (``link`` None) or carried by frame 7 (``link`` 7).

    Attributes:
        name: its key in ``cameras=`` and in the observation.
        eye, target, up: (x, y, z) in the base frame (``link`` None) or in frame 7, m.
        fovy: vertical field of view, deg.  near, far: clip planes, m; depth's uint8 range.
    """

    name: str
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float]
    fovy: float
    near: float
    far: float
    link: int | None = None

    def view(self, model: Model, q) -> View:
        """The camera's :class:`View` with the arm at ``q`` (7,), rad."""
        eye, target, up = (np.array(v, dtype=np.float64) for v in (self.eye, self.target, self.up))
        if self.link is not None:
            T = fk_fast(model, np.asarray(q, dtype=np.float64))
            eye, target, up = T[:3, :3] @ eye + T[:3, 3], T[:3, :3] @ target + T[:3, 3], T[:3, :3] @ up
        return View(eye, target, up, self.fovy, self.near, self.far, fixed=self.link is None)


#: The cameras by name. ``scene``: a fixed three-quarter view of the arm's base and the workspace
#: of the paper's paths and Reach's goal box (x 0.25-0.45, y -0.5 to -0.2, z 0.2-0.4 m), chosen by
#: eye so that the forearm hides neither. ``wrist``: on the flange (frame 7), 7 cm off the tool axis,
#: looking along it (z7, the tool's direction) 0.4 m ahead: what lies before the tool.
CAMERAS: dict[str, Camera] = {
    "scene": Camera(
        "scene", eye=(1.2, 0.3, 1.0), target=(0.15, -0.25, 0.3), up=(0, 0, 1), fovy=45.0, near=0.1, far=3.0
    ),
    "wrist": Camera(
        "wrist", eye=(0.07, 0.0, 0.0), target=(0.0, 0.0, 0.4), up=(1, 0, 0), fovy=70.0, near=0.02, far=1.5, link=7
    ),
}


#: The floor every renderer draws (visual only: no engine collides with it): a slab with its top
#: at z = 0, the base's plane, under the base and the workspace (x -0.2 to 0.7, y -0.75 to 0.25 m);
#: its centre and half sizes (x, y, z), m, and its colour. Without it the wrist camera, looking
#: down, sees nothing but the goal; no larger, as TinyRenderer's time grows with the pixels it fills.
FLOOR_CENTRE = (0.25, -0.25, -0.005)
FLOOR_HALF_EXTENTS = (0.45, 0.5, 0.005)
FLOOR_RGBA = (0.55, 0.6, 0.65, 1.0)


def check_obs_mode(value) -> str:
    """``obs_mode``: one of :data:`OBS_MODES`."""
    if value not in OBS_MODES or not isinstance(value, str):
        raise Cobot7ValueError(f"obs_mode: expected one of {list(OBS_MODES)}, got {short_repr(value)}")
    return value


def check_cameras(value) -> tuple[str, ...]:
    """``cameras``: a camera name or a non-empty list of distinct names of :data:`CAMERAS`."""
    names = (value,) if isinstance(value, str) else value
    if not isinstance(names, Sequence) or not names or not all(isinstance(n, str) for n in names):
        raise Cobot7TypeError(
            f"cameras: expected a non-empty list of camera names of {list(CAMERAS)}, got "
            f"{short_repr(value)} ({type(value).__name__})"
        )
    for name in names:
        if name not in CAMERAS:
            raise Cobot7ValueError(f"cameras: unknown camera {name!r}; expected names of {list(CAMERAS)}")
    if len(set(names)) != len(names):
        raise Cobot7ValueError(f"cameras: expected each camera once, got {list(names)}")
    return tuple(names)


def check_image_shape(value) -> tuple[int, int]:
    """``image_size``: an int (a square image) or (height, width), each side in pixels in the one
    frame-size range (:func:`~cobot7_env.plants.base.check_image_size`). Returns (height, width)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_)):
        side = check_image_size("image_size", value)
        return side, side
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 2:
        return check_image_size("image_size[0] (height)", value[0]), check_image_size("image_size[1] (width)", value[1])
    raise Cobot7TypeError(
        f"image_size: expected an int number of pixels or a (height, width) pair, got "
        f"{short_repr(value)} ({type(value).__name__})"
    )


def orbit_view(target, distance: float, yaw: float, pitch: float, fovy: float = 45.0) -> View:
    """The :class:`View` of PyBullet's ``computeViewMatrixFromYawPitchRoll(target, distance, yaw,
    pitch, 0, upAxisIndex=2)`` (yaw, pitch in deg; the envs' rgb_array camera), near 0.05, far 10 m."""
    y, p = math.radians(yaw), math.radians(pitch)
    target = np.array(target, dtype=np.float64)
    # PyBullet's camera sits at -distance along its forward axis, which yaw turns about z and pitch tilts
    forward = np.array([-math.sin(y) * math.cos(p), math.cos(y) * math.cos(p), math.sin(p)])
    return View(target - distance * forward, target, np.array([0.0, 0.0, 1.0]), fovy, 0.05, 10.0)


def depth_to_uint8(depth: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric depth (H, W), m, as uint8 (H, W): 0 at ``near``, 255 at ``far`` and beyond, linear."""
    scaled = (np.asarray(depth, dtype=np.float32) - near) * (255.0 / (far - near))
    return np.rint(np.clip(scaled, 0.0, 255.0)).astype(np.uint8)


def observe(renderer, model: Model, q, names: Sequence[str], shape: tuple[int, int], depth: bool) -> dict:
    """``{camera: image}`` of the cameras ``names`` with the arm at ``q``: (H, W, 3) uint8, or
    (H, W, 4) with depth's uint8 channel last (``depth``); a non-finite ``q`` gives black images
    (an ended episode's: the observation stays in its space)."""
    height, width = shape
    finite = bool(np.isfinite(q).all())
    out = {}
    for name in names:
        if not finite:
            out[name] = np.zeros((height, width, 4 if depth else 3), np.uint8)
            continue
        camera = CAMERAS[name]
        rgb, d = renderer.camera_image(camera.view(model, q), width, height, depth)
        out[name] = (
            np.concatenate([rgb, depth_to_uint8(d, camera.near, camera.far)[..., None]], axis=2) if depth else rgb
        )
    return out
