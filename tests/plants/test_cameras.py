"""The cameras (cobot7_env.plants.cameras) and the renderers behind them: PyBullet's TinyRenderer
and MuJoCo's renderer, checked against a pinhole camera computed here and against each other."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cobot7_env.errors import Cobot7TypeError, Cobot7ValueError
from cobot7_env.model.kinematics import fk
from cobot7_env.model.params import Model
from cobot7_env.plants.base import MAX_IMAGE_SIZE
from cobot7_env.plants.cameras import (
    CAMERAS,
    View,
    check_cameras,
    check_image_shape,
    check_obs_mode,
    depth_to_uint8,
    orbit_view,
)

Q = np.array([0.3, -0.4, 0.2, -1.6, 0.1, 1.2, 0.4])


def _renderer(kind: str, model: Model):
    """(renderer, closer) of the PyBullet render-only scene or a MuJoCo plant at Q."""
    if kind == "pybullet":
        from cobot7_env.plants.pybullet import render_scene

        scene = render_scene(model)
        scene.reset(Q)
        return scene, scene.close
    pytest.importorskip("mujoco")
    from cobot7_env.plants.mujoco import MujocoPlant

    plant = MujocoPlant(model)
    plant.reset(Q)
    return plant.renderer, plant.close


def _pixel(view: View, point, width: int, height: int) -> tuple[float, float]:
    """(column, row) of ``point`` in a pinhole camera of ``view``: the oracle of both renderers."""
    f = view.target - view.eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, view.up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    d = np.asarray(point) - view.eye
    x, y, z = d @ s, d @ u, d @ f
    half = math.tan(math.radians(view.fovy) / 2)
    return (0.5 + 0.5 * x / (z * half * width / height)) * width, (0.5 - 0.5 * y / (z * half)) * height


@pytest.mark.parametrize("yaw, pitch", [(-30.0, -20.0), (120.0, -35.0), (200.0, -60.0), (15.0, 10.0)])
def test_orbit_view_is_pybullets_yaw_pitch_camera(yaw, pitch):
    import pybullet

    target, distance = [0.1, -0.2, 0.3], 1.3
    view = orbit_view(target, distance, yaw, pitch)
    want = pybullet.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0.0, 2)
    got = pybullet.computeViewMatrix(view.eye.tolist(), view.target.tolist(), view.up.tolist())
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_wrist_camera_rides_on_frame_7():
    model = Model.default()
    camera = CAMERAS["wrist"]
    view = camera.view(model, Q)
    T = fk(model, Q)  # the numpy FK (the camera uses the C core's)
    np.testing.assert_allclose(view.eye, T[:3, :3] @ camera.eye + T[:3, 3], atol=1e-12)
    # it looks along the tool axis z7, 0.4 m ahead, from 7 cm off it
    ahead = view.target - view.eye
    assert np.dot(ahead / np.linalg.norm(ahead), T[:3, 2]) > 0.98
    assert CAMERAS["scene"].view(model, Q).eye.tolist() == list(CAMERAS["scene"].eye)  # fixed


@pytest.mark.parametrize("kind", ["pybullet", "mujoco"])
def test_a_marker_is_drawn_where_a_pinhole_camera_puts_it(kind):
    model = Model.default()
    renderer, close = _renderer(kind, model)
    try:
        point = np.array([0.35, -0.35, 0.25])
        renderer.add_marker(point, 0.02, (0.0, 1.0, 0.0, 1.0))
        view = CAMERAS["scene"].view(model, Q)
        width, height = 160, 120
        rgb, depth = renderer.camera_image(view, width, height, False)
        assert rgb.shape == (height, width, 3) and rgb.dtype == np.uint8 and depth is None
        green = (rgb[..., 1].astype(int) > 120) & (rgb[..., 0] < 80) & (rgb[..., 2] < 80)
        rows, cols = np.nonzero(green)
        assert rows.size > 4, "the marker is not in the picture"
        col, row = _pixel(view, point, width, height)
        assert abs(cols.mean() + 0.5 - col) < 1.5 and abs(rows.mean() + 0.5 - row) < 1.5
    finally:
        close()


@pytest.mark.parametrize("kind", ["pybullet", "mujoco"])
def test_depth_is_the_metric_distance_to_the_floor(kind):
    model = Model.default()
    renderer, close = _renderer(kind, model)
    try:
        # straight down at the floor (top at z = 0) from 0.9 m, inside its edges, the arm (at Q,
        # behind the base) out of sight
        view = View(np.array([0.45, -0.45, 0.9]), np.array([0.45, -0.45, 0.0]), np.array([1.0, 0.0, 0.0]),
                    20.0, 0.05, 3.0)  # fmt: skip
        rgb, depth = renderer.camera_image(view, 64, 48, True)
        assert depth.shape == (48, 64) and depth.dtype == np.float32
        # a plane at distance h along the view axis: depth (not the ray's length) is h everywhere
        np.testing.assert_allclose(depth, 0.9, atol=0.01)
    finally:
        close()


def test_pybullet_and_mujoco_draw_the_arm_alike():
    pytest.importorskip("mujoco")
    model = Model.default()
    silhouettes = []
    for kind in ("pybullet", "mujoco"):
        renderer, close = _renderer(kind, model)
        try:
            _, depth = renderer.camera_image(CAMERAS["scene"].view(model, Q), 96, 96, True)
        finally:
            close()
        silhouettes.append(depth < 1.6)  # the arm, nearer than the floor behind it
    a, b = silhouettes
    assert a.sum() > 200 and (a ^ b).sum() / (a | b).sum() < 0.1  # the same arm to the pixel edges


def test_depth_to_uint8():
    d = np.array([[0.0, 0.1, 1.05, 2.0, 9.0]])
    np.testing.assert_array_equal(depth_to_uint8(d, 0.1, 2.0), [[0, 0, 127, 255, 255]])


def test_bad_camera_arguments_name_the_value_and_what_was_expected():
    with pytest.raises(Cobot7ValueError, match=r"cameras: unknown camera 'top'; expected names of \['scene', 'wrist'\]"):
        check_cameras(("scene", "top"))
    with pytest.raises(Cobot7ValueError, match="cameras: expected each camera once"):
        check_cameras(["wrist", "wrist"])
    with pytest.raises(Cobot7TypeError, match="cameras: expected a non-empty list"):
        check_cameras(())
    with pytest.raises(Cobot7ValueError, match=rf"image_size: expected a number of pixels in \[1, {MAX_IMAGE_SIZE}\], got 0"):
        check_image_shape(0)
    with pytest.raises(Cobot7ValueError, match=r"image_size\[1\] \(width\): expected a number of pixels"):
        check_image_shape((64, MAX_IMAGE_SIZE + 1))
    with pytest.raises(Cobot7TypeError, match="image_size: expected an int number of pixels or a"):
        check_image_shape(84.0)
    with pytest.raises(Cobot7ValueError, match=r"obs_mode: expected one of \['state', 'rgb', 'rgbd', 'state\+rgb'\], got 'depth'"):
        check_obs_mode("depth")
    assert check_image_shape(84) == (84, 84) and check_image_shape([48, 64]) == (48, 64)
    assert check_cameras("wrist") == ("wrist",)
