"""The floor as a fixed camera sees it, drawn once and laid into each of its pictures: how the
scene camera's TinyRenderer pictures skip the floor's fill (docs/cameras.md#speed).

TinyRenderer, PyBullet's CPU rasteriser, keeps at each pixel the nearest of the fragments it draws
(a z-buffer), and shades each fragment from its own surface alone (no shadows, no transparency).
The floor never moves, so from a camera that does not move either its fragments, colour and
depth, are those of every picture. A fixed camera's picture is then the picture of everything
but the floor with the floor's pixel laid in wherever the floor is nearer: the same bytes as
drawing all at once, without shading the floor's ~2,600 pixels of an 84x84 picture each time.

Exactness. Where the nearest two fragments of a pixel lie at different depths, the z-buffer keeps
the nearer in whatever order they come; only an exact tie depends on the order. PyBullet returns
TinyRenderer's depth converted to OpenGL's z in [0, 1] (nearer: smaller), a strictly increasing
function of it evaluated in float32 with a few roundings, ~4 ulps at most (the numerator's two
roundings, the denominator's two float32 products, relatively (far + near) / (far - near) ~ 1
ulp, the result's); two converted depths :data:`TIE_ULPS` ulps apart are therefore in the order
of TinyRenderer's. Where the floor and another surface come closer than that at a pixel (a
surface on or through the floor there, or an exact tie), :meth:`FloorLayer.composite` gives None
and the picture is drawn anew with the floor in it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["TIE_ULPS", "FloorLayer"]

#: How close, in float32 ulps of the floor's depth, a surface and the floor may come at a pixel
#: before the layer cannot tell which is nearer: 4x the conversion's worst rounding, as both
#: depths carry it.
TIE_ULPS = 16


class FloorLayer:
    """The floor alone in one camera's picture (TinyRenderer's ``getCameraImage`` of a client
    holding only the floor): ``rgba`` (H, W, 4) uint8, ``depth`` (H, W) OpenGL z, and
    ``segmentation`` (H, W), >= 0 where the floor is drawn."""

    def __init__(self, rgba: np.ndarray, depth: np.ndarray, segmentation: np.ndarray):
        covered = np.asarray(segmentation) >= 0
        depth = np.asarray(depth, dtype=np.float32)
        # a pixel's RGBA as one uint32: one np.where lays the floor in, not one per channel
        self.rgba = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8)).view(np.uint32)[..., 0]
        # +inf where the floor is not drawn: every surface there is nearer, and none a tie
        self.depth = np.where(covered, depth, np.float32(np.inf))
        self.tolerance = np.where(covered, TIE_ULPS * np.spacing(depth), np.float32(0.0)).astype(np.float32)
        for array in (self.rgba, self.depth, self.tolerance):
            array.setflags(write=False)  # every picture of its camera reads it

    def composite(self, rgba: np.ndarray, depth: np.ndarray, with_depth: bool = True):
        """(rgb (H, W, 3) uint8, depth (H, W) float32 OpenGL z, or None without ``with_depth``) of
        the picture ``rgba`` (H, W, 4) uint8, ``depth`` drawn without the floor, the floor laid in
        where it is nearer; None where at a pixel the floor and a surface are too close to tell
        which is (the module's docstring)."""
        gap = depth - self.depth
        floor = gap > 0  # the floor is nearer (or nothing else is drawn there)
        np.abs(gap, out=gap)
        if (gap <= self.tolerance).any():
            return None
        pixels = np.where(floor, self.rgba, np.ascontiguousarray(rgba).view(np.uint32)[..., 0])
        rgb = pixels.view(np.uint8).reshape(*pixels.shape, 4)[..., :3]
        return rgb, np.where(floor, self.depth, depth) if with_depth else None
