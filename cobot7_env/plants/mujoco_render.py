"""``MujocoScene``: MuJoCo's own renderer (``mujoco.Renderer``) drawing a :class:`MujocoPlant`'s arm,
the plant's ``renderer`` (markers, cameras; see :mod:`cobot7_env.plants.cameras`).

Headless: ``mujoco.Renderer`` opens its OpenGL context through ``MUJOCO_GL`` (read when ``mujoco``
is first imported): ``egl`` (Debian's libegl1 and libegl-mesa0, Mesa's software driver
libgl1-mesa-dri where there is no GPU) or ``osmesa`` (libosmesa6). On Linux without a display and
without ``MUJOCO_GL`` set, :func:`cobot7_env.export.mujoco.import_mujoco` chooses egl, else osmesa,
whichever library is installed, before the import.

The picture is of the plant's state, drawn from a data of its own (``mj_kinematics`` on a copy of
the plant's qpos: the plant's ``MjData``, whose positions ``mj_step`` leaves a tick behind, is
never touched). The camera: MuJoCo's free camera for the frustum (``vis.global_.fovy``), then its
OpenGL camera's position, forward and up set to the view's (MuJoCo's free camera has no roll).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import EngineConnectionError
from .base import check_image_size
from .cameras import FLOOR_CENTRE, FLOOR_HALF_EXTENTS, FLOOR_RGBA, View, orbit_view

#: MuJoCo's scene: room for the arm's geoms and the markers.
MAX_GEOMS = 1000


class MujocoScene:
    """MuJoCo's renderer over a :class:`~cobot7_env.plants.mujoco.MujocoPlant` (its ``renderer``)."""

    #: mujoco.Renderer's depth rendering (metres).
    renders_depth = True

    def __init__(self, plant):
        self._plant = plant
        self._mj = plant._mj
        self._m = plant.mj_model
        self._d = self._mj.MjData(self._m)
        self._renderers: dict[tuple[int, int], Any] = {}
        self._markers: list[list] = []  # [position (3,), radius, rgba (4,)]
        # A brighter headlight than MuJoCo's default (the model file's arm has no lights of its
        # own): the model's visual settings only, which no physics reads.
        light = self._m.vis.headlight
        light.ambient[:], light.diffuse[:] = (0.45, 0.45, 0.45), (0.6, 0.6, 0.6)

    def add_marker(self, position, radius: float = 0.01, rgba=(1.0, 0.2, 0.2, 0.8)) -> int:
        """A sphere drawn in every picture (PyBulletSim's ``add_marker``); returns its id."""
        self._markers.append([np.array(position, dtype=np.float64), float(radius), np.array(rgba, np.float32)])
        return len(self._markers) - 1

    def move_body(self, body: int, position) -> None:
        self._markers[body][0] = np.array(position, dtype=np.float64)

    def set_camera(self, **camera) -> None:  # the GUI's: MuJoCo's plant has none
        pass

    def _renderer(self, width: int, height: int):
        key = (height, width)
        renderer = self._renderers.get(key)
        if renderer is None:
            g = self._m.vis.global_
            g.offwidth, g.offheight = max(g.offwidth, width), max(g.offheight, height)
            # No multisampling (MuJoCo's default is 4 samples a pixel), as TinyRenderer has none:
            # a third of the time of an 84 x 84 picture in Mesa's software rasteriser
            self._m.vis.quality.offsamples = 0
            try:
                renderer = self._mj.Renderer(self._m, height, width, max_geom=MAX_GEOMS)
            except Exception as exc:  # no OpenGL context: the machine lacks the GL libraries
                first = (str(exc).splitlines() or [""])[0]
                raise EngineConnectionError(
                    f"MuJoCo's renderer cannot open an OpenGL context ({type(exc).__name__}: {first}); "
                    f"headless it needs MUJOCO_GL=egl (Debian: libegl1 libegl-mesa0) or MUJOCO_GL=osmesa "
                    f"(libosmesa6), set before mujoco is imported"
                ) from exc
            flags = renderer.scene.flags
            flags[self._mj.mjtRndFlag.mjRND_SHADOW] = flags[self._mj.mjtRndFlag.mjRND_REFLECTION] = 0  # nor shadows
            self._renderers[key] = renderer
        return renderer

    def camera_image(self, view: View, width: int, height: int, depth: bool = False):
        """(rgb (height, width, 3) uint8, depth (height, width) float32 m or None) of ``view``."""
        mj, m, d = self._mj, self._m, self._d
        d.qpos[:] = self._plant.mj_data.qpos
        mj.mj_kinematics(m, d)
        renderer = self._renderer(width, height)
        m.vis.global_.fovy = float(view.fovy)  # the free camera's frustum; drawing only
        renderer.update_scene(d, camera=-1)
        scene = renderer.scene
        forward = np.asarray(view.target, np.float64) - view.eye
        forward /= np.linalg.norm(forward)
        up = np.asarray(view.up, np.float64) - forward * float(np.dot(view.up, forward))
        up /= np.linalg.norm(up)
        for cam in scene.camera:  # both eyes of MuJoCo's stereo pair: one mono picture
            cam.pos[:], cam.forward[:], cam.up[:] = view.eye, forward, up
        half = np.array(FLOOR_HALF_EXTENTS)
        geoms = [(mj.mjtGeom.mjGEOM_BOX, half, np.array(FLOOR_CENTRE), np.array(FLOOR_RGBA, np.float32))]
        geoms += [(mj.mjtGeom.mjGEOM_SPHERE, np.array([r, 0.0, 0.0]), p, rgba) for p, r, rgba in self._markers]
        for kind, size, position, rgba in geoms:
            if scene.ngeom < scene.maxgeom:
                geom = scene.geoms[scene.ngeom]
                mj.mjv_initGeom(geom, kind, size, position, np.eye(3).ravel(), rgba)
                # mjv_initGeom leaves segid as the buffer had it; the depth pass (segmented
                # rendering) reads it: a stale one dropped the floor from depth in some frames
                geom.segid = scene.ngeom
                scene.ngeom += 1
        rgb = renderer.render().copy()
        if not depth:
            return rgb, None
        renderer.enable_depth_rendering()
        try:
            z = renderer.render().astype(np.float32)
        finally:
            renderer.disable_depth_rendering()
        return rgb, z

    def render(self, width: int = 480, height: int = 360, target=(0.1, -0.15, 0.32), distance: float = 1.2,
               yaw: float = -30.0, pitch: float = -20.0) -> np.ndarray:  # fmt: skip
        """PyBulletSim's ``render``: the rgb_array frame of the orbit camera (yaw, pitch, deg)."""
        width, height = check_image_size("width", width), check_image_size("height", height)
        return self.camera_image(orbit_view(target, distance, yaw, pitch), width, height)[0]

    def close(self) -> None:
        renderers, self._renderers = self._renderers, {}
        for renderer in renderers.values():
            renderer.close()

    def __del__(self):
        try:  # noqa: SIM105  (not contextlib.suppress: at interpreter exit it may be gone already)
            self.close()
        except Exception:  # noqa: BLE001  (the GL context's own teardown, at exit)
            pass
