"""The scene camera's floor drawn once (cobot7_env.plants.floor_layer): every picture the same
bytes as the unoptimised call, TinyRenderer's one getCameraImage with the floor in, made here.

TinyRenderer renormalises its meshes' normals in place at each picture, so a picture's last bit
can depend on how many pictures of the arm its client took before (seen here: one pixel in ~1,500
pictures alternating by one level between two identical calls). Where the layer redraws a picture
whole (a surface too close to the floor to lay it in), the arm is drawn twice; the references of
those tests take as many pictures first (``_Reference``), so that both clients' histories agree.
"""

from __future__ import annotations

import numpy as np
import pytest

from cobot7_env.model.params import Model
from cobot7_env.plants import floor_layer as floor_layer_module
from cobot7_env.plants import pybullet as pb_module
from cobot7_env.plants.cameras import CAMERAS, View
from cobot7_env.plants.floor_layer import TIE_ULPS, FloorLayer

from ..envs._util import make


def unoptimised(sim, view: View, width: int, height: int, depth: bool = False, before: int = 0):
    """``PyBulletSim.camera_image`` as it was: one getCameraImage with the floor in (``before``
    pictures taken first, not returned)."""
    c = sim.client
    if sim._floor is None:
        sim._floor = pb_module._add_floor(c)
    matrix = c.computeViewMatrix([float(x) for x in view.eye], [float(x) for x in view.target],
                                 [float(x) for x in view.up])  # fmt: skip
    proj = c.computeProjectionMatrixFOV(float(view.fovy), width / height, float(view.near), float(view.far))
    for _ in range(before + 1):
        _, _, rgba, zbuf, _ = c.getCameraImage(width, height, matrix, proj, renderer=sim._pb.ER_TINY_RENDERER)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]
    if not depth:
        return rgb, None
    z = np.asarray(zbuf, dtype=np.float32).reshape(height, width)
    near, far = float(view.near), float(view.far)
    return rgb, (far * near / (far - (far - near) * z)).astype(np.float32)


def unoptimised_render(sim, width=480, height=360, target=(0.1, -0.15, 0.32), distance=1.2, yaw=-30.0, pitch=-20.0):
    """``PyBulletSim.render`` (the rgb_array frame) as it was."""
    c = sim.client
    if sim._floor is None:
        sim._floor = pb_module._add_floor(c)
    view = c.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0.0, 2)
    proj = c.computeProjectionMatrixFOV(45.0, width / height, 0.05, 10.0)
    _, _, rgba, _, _ = c.getCameraImage(width, height, view, proj, renderer=sim._pb.ER_TINY_RENDERER)
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]


class _Counted:
    """Counts a client's getCameraImage calls (the pictures its arm was drawn in)."""

    def __init__(self, client):
        self.n, self._call = 0, client.getCameraImage
        client.getCameraImage = self

    def __call__(self, *args, **kwargs):
        self.n += 1
        return self._call(*args, **kwargs)


class _Reference:
    """The unoptimised pictures of a second scene, its client's history kept as ``sim``'s."""

    def __init__(self, sim, ref):
        self.sim, self.ref = sim, ref
        self.done, self.counts = 0, _Counted(sim.client)

    def __call__(self, view: View, width: int, height: int, depth: bool):
        got = self.sim.camera_image(view, width, height, depth)
        want = unoptimised(self.ref, view, width, height, depth, before=self.counts.n - self.done - 1)
        self.done = self.counts.n
        return got, want


@pytest.fixture()
def fallbacks(monkeypatch):
    """[pictures laid, pictures redrawn whole] of every FloorLayer.composite call."""
    counts = [0, 0]
    composite = FloorLayer.composite

    def counted(self, *args, **kwargs):
        out = composite(self, *args, **kwargs)
        counts[0 if out is not None else 1] += 1
        return out

    monkeypatch.setattr(floor_layer_module.FloorLayer, "composite", counted)
    return counts


def _scenes(model: Model):
    """(optimised scene, reference scene), each with the same goal marker."""
    out = []
    for _ in range(2):
        sim = pb_module.render_scene(model)
        sim.add_marker((0.35, -0.35, 0.25), 0.015, (0.1, 0.8, 0.2, 1.0))
        out.append(sim)
    return out


def _assert_same(got, want):
    np.testing.assert_array_equal(got[0], want[0])
    if want[1] is None:
        assert got[1] is None
    else:
        np.testing.assert_array_equal(got[1], want[1])


def test_a_seeded_episodes_frames_are_the_unoptimised_calls_bytes(monkeypatch, fallbacks):
    # the envs as a user has them (the scene camera laid, the wrist one drawn whole, rgb_array
    # frames between), then the same episode with the unoptimised call
    def run() -> list:
        env = make("cobot7/Reach-v0", control="task", obs_mode="rgbd", cameras=("scene", "wrist"),
                   image_size=(48, 64), render_mode="rgb_array")  # fmt: skip
        env.action_space.seed(4)
        frames = [env.reset(seed=4)[0]]
        for _ in range(25):
            frames.append(env.step(env.action_space.sample())[0])
            frames.append({"rgb_array": env.render()})
        env.close()
        return frames

    optimised = run()
    assert fallbacks == [26, 0]  # every scene picture laid, none redrawn: no history to match
    monkeypatch.setattr(pb_module.PyBulletSim, "camera_image", unoptimised)
    monkeypatch.setattr(pb_module.PyBulletSim, "render", unoptimised_render)
    for got, want in zip(optimised, run(), strict=True):
        assert got.keys() == want.keys()
        for key in got:
            np.testing.assert_array_equal(got[key], want[key])


@pytest.mark.parametrize("shape", [(84, 84), (128, 128), (48, 64)])
def test_random_poses_through_the_floor_are_the_unoptimised_calls_bytes(shape, fallbacks):
    # the arm anywhere in its joint range: links above, on, through and under the floor
    model = Model.default()
    sim, ref = _scenes(model)
    pictures = _Reference(sim, ref)
    rng = np.random.default_rng(sum(shape))
    height, width = shape
    for _ in range(120):
        q = rng.uniform(model.q_min, model.q_max)
        sim.reset(q)
        ref.reset(q)
        for name, depth in (("scene", True), ("wrist", True), ("scene", False)):
            _assert_same(*pictures(CAMERAS[name].view(model, q), width, height, depth))
    assert fallbacks[0] >= 200  # the scene pictures were laid (the rest redrawn whole)
    sim.close()
    ref.close()


def test_a_surface_on_the_floor_redraws_the_picture_whole(fallbacks):
    # a slab whose top lies 2 um above the floor's: nearer at every pixel, by less than the layer
    # can tell from PyBullet's depth, so it redraws the picture whole
    model = Model.default()
    sim, ref = _scenes(model)
    q = np.array([0.3, -0.4, 0.2, -1.6, 0.1, 1.2, 0.4])
    for s in (sim, ref):
        s.reset(q)
        s.camera_image(CAMERAS["wrist"].view(model, q), 8, 8)  # the floor in, before the slab
        shape = s.client.createVisualShape(
            s._pb.GEOM_BOX, halfExtents=[0.15, 0.15, 0.002], rgbaColor=[0.9, 0.1, 0.1, 1]
        )
        s.client.createMultiBody(baseMass=0.0, baseVisualShapeIndex=shape, basePosition=[0.3, -0.4, -0.002 + 2e-6])
    pictures = _Reference(sim, ref)
    got, want = pictures(CAMERAS["scene"].view(model, q), 84, 84, True)
    assert fallbacks == [0, 1]
    _assert_same(got, want)
    red = (got[0][..., 0] > 150) & (got[0][..., 1] < 60)
    assert red.sum() > 100  # the slab is drawn, over the floor
    sim.close()
    ref.close()


def test_composite_lays_the_floor_where_it_is_nearer():
    # 1 x 4 pixels: floor nearer, object nearer, no floor, object within TIE_ULPS of the floor
    floor_rgba = np.array([[[10, 20, 30, 255]] * 4], np.uint8)
    floor_z = np.array([[0.5, 0.5, 0.7, 0.5]], np.float32)
    layer = FloorLayer(floor_rgba, floor_z, np.array([[2, 2, -1, 2]]))
    rgba = np.array([[[200, 0, 0, 255], [0, 200, 0, 255], [0, 0, 200, 255], [9, 9, 9, 255]]], np.uint8)
    z = np.array([[0.6, 0.4, 0.9, 0.3]], np.float32)  # the fourth pixel: no tie yet
    rgb, depth = layer.composite(rgba, z)
    np.testing.assert_array_equal(rgb, [[[10, 20, 30], [0, 200, 0], [0, 0, 200], [9, 9, 9]]])
    np.testing.assert_array_equal(depth, np.array([[0.5, 0.4, 0.9, 0.3]], np.float32))
    assert layer.composite(rgba, z, with_depth=False)[1] is None
    for ulps in (0, 1, TIE_ULPS):  # too close to call, either side: None
        for sign in (1, -1):
            close = z.copy()
            close[0, 3] = np.float32(0.5) + sign * ulps * np.spacing(np.float32(0.5))
            assert layer.composite(rgba, close) is None
    close[0, 3] = np.float32(0.5) - (TIE_ULPS + 1) * np.spacing(np.float32(0.5))
    assert layer.composite(rgba, close)[0][0, 3].tolist() == [9, 9, 9]


def test_only_a_fixed_camera_is_fixed():
    model = Model.default()
    q = np.zeros(7)
    assert CAMERAS["scene"].view(model, q).fixed and not CAMERAS["wrist"].view(model, q).fixed


def test_each_scene_draws_and_keeps_its_own_floor_layer():
    # no state outside a sim's own client: two scenes' layers are their own, and a closed scene's
    # leave the other's pictures as they were
    model = Model.default()
    sim, other = _scenes(model)
    q = np.array([0.3, -0.4, 0.2, -1.6, 0.1, 1.2, 0.4])
    view = CAMERAS["scene"].view(model, q)
    for s in (sim, other):
        s.reset(q)
        s.camera_image(view, 32, 24)
    (mine,), (theirs,) = sim.floor_layers.values(), other.floor_layers.values()
    assert mine is not theirs
    np.testing.assert_array_equal(mine.rgba, theirs.rgba)
    sim.close()
    ref = pb_module.render_scene(model)
    ref.add_marker((0.35, -0.35, 0.25), 0.015, (0.1, 0.8, 0.2, 1.0))
    ref.reset(q)
    pictures = _Reference(other, ref)
    _assert_same(*pictures(view, 32, 24, True))
    other.close()
    ref.close()


def test_a_new_payload_rebuilds_the_plant_but_not_its_floor_layer(monkeypatch):
    # a randomised payload makes a new PyBullet plant at every reset; the floor it sees is the same
    drawn = []
    real = pb_module.floor_layer

    def counted(*key):
        drawn.append(key)
        return real(*key)

    monkeypatch.setattr(pb_module, "floor_layer", counted)
    env = make("cobot7/Reach-v0", obs_mode="rgb", image_size=32, randomize={"payload_mass": (0.0, 3.0)})
    sims = []  # kept alive: their ids stay distinct
    for seed in range(4):
        env.reset(seed=seed)
        sims.append(env.unwrapped.robot.plant.sim)
        env.step(env.action_space.sample())
    env.close()
    assert len({id(s) for s in sims}) == 4 and len(drawn) == 1  # four plants, one floor layer
