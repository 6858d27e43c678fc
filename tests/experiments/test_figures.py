"""experiments/figures.py: what a reader of `cobot7 reproduce`'s figures sees.

Checked through the matplotlib figure objects and the files' metadata, not pixels: legends outside
the data, labelled units, equal scale in the 3-D views, the PyBullet frames' times.
"""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from cobot7_env.experiments import figures as figs
from cobot7_env.experiments.reproduce import run_kinematic
from cobot7_env.motion import clik as ik


@pytest.fixture(scope="module")
def line(model):
    return run_kinematic(model, "line")


@pytest.fixture(scope="module")
def dynamic(line):
    """A stand-in for a dynamic run (the figure only reads its arrays): tracking without error."""
    return dict(line, q_d=line["q"])


@pytest.fixture(scope="module")
def obs(model, line):
    """obstacle_experiment()'s shape (center, radius, paths, clearance along time), cheaply: the
    same path with and without, a sphere 10 cm from the elbow at mid-path."""
    from cobot7_env.model import kinematics as kin

    q = line["q"]
    center = kin.origins(model, q[len(q) // 2])[4] + [0.0, 0.0, 0.1]
    sphere = ik.ObstacleDistance(center[None, :], [0.05])
    index = np.arange(0, len(q), 100)
    d = np.array([sphere.min_distance(model, q[k]) for k in index])
    return {"center_m": center.tolist(), "radius_m": 0.05, "min_clearance_without_m": float(d.min()),
            "min_clearance_with_m": float(d.min()), "max_position_error_m_with": 0.0,
            "q_with": q, "q_without": q, "series_index": index, "series_t_s": line["t"][index],
            "series_clearance_without_m": d, "series_clearance_with_m": d + 0.01}


@pytest.fixture(scope="module")
def written(model, line, dynamic, obs, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    paths = figs.case_figures(model, "line", line, dynamic, out)
    paths += figs.arm_pictures(model, "line", line, out, frames=8)
    paths.append(figs.obstacle_figure(model, obs, out))
    return out, paths


# (width, height) in pixels: figsize x 110 dpi, the strip 4 frames of 400 x 300.
SIZES = {"fig4_line_kinematic.png": (1650, 825), "fig5_line_dynamic.png": (2200, 825),
         "arm_line_3d.png": (1045, 715), "arm_line_pybullet.png": (1600, 300), "obstacle_line.png": (1430, 605)}


@pytest.mark.slow  # writes every figure (a few seconds): out of the fast lane
def test_every_figure_is_a_png_of_its_size(written):
    out, paths = written
    assert sorted(p.name for p in paths) == sorted(list(SIZES) + ["arm_line.gif"])
    for name, size in SIZES.items():
        with Image.open(out / name) as im:
            assert im.format == "PNG" and im.size == size, name
    with Image.open(out / "arm_line.gif") as im:
        assert im.format == "GIF" and im.n_frames == 8


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("which", ["kinematic", "dynamic"])
def test_legends_sit_outside_the_data(model, line, dynamic, which):
    """No legend covers a curve (e.g. q4 in Fig. 4 b, Fig. 5 c, d): each lies beside its axes."""
    plt = figs._plt()
    fig = figs.kinematic_figure(model, "line", line) if which == "kinematic" else figs.dynamic_figure("line", dynamic)
    try:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            legend = ax.get_legend()
            assert legend is not None, ax.get_title()
            assert not _overlaps(legend.get_window_extent(renderer), ax.get_window_extent(renderer)), ax.get_title()
            assert ax.get_xlabel() == "t (s)" and ax.get_ylabel()
    finally:
        plt.close(fig)


def test_limit_margin_panel_says_its_unit(model, line):
    plt = figs._plt()
    fig = figs.kinematic_figure(model, "line", line)
    try:
        (margin,) = [ax for ax in fig.axes if "joint-limit margin" in ax.get_title()]
        assert margin.get_ylabel() == "fraction of the joint range"
    finally:
        plt.close(fig)


def _equal_scale(ax) -> bool:
    ranges = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    aspect = np.asarray(ax.get_box_aspect())
    return np.allclose(aspect / aspect[0], ranges / ranges[0], rtol=1e-6)


def _screen(ax, p: np.ndarray) -> np.ndarray:
    """Points (n, 3) in data coordinates -> display pixels (n, 2) of a drawn 3-D axes."""
    from mpl_toolkits.mplot3d import proj3d

    x, y, _ = proj3d.proj_transform(p[:, 0], p[:, 1], p[:, 2], ax.get_proj())
    return ax.transData.transform(np.column_stack([x, y]))


def test_obstacle_figure_has_clearance_over_time_and_an_equal_3d_view(model, obs):
    plt = figs._plt()
    fig = figs.obstacle_fig(model, obs)
    try:
        assert len(fig.axes) == 2
        ax, ax3 = fig.axes
        assert ax.name == "rectilinear" and ax3.name == "3d"
        assert ax.get_xlabel() == "t (s)" and "clearance" in ax.get_ylabel() and "(cm)" in ax.get_ylabel()
        labels = [line.get_label() for line in ax.get_lines()]
        assert any(lab.startswith("with ") for lab in labels) and any(lab.startswith("without ") for lab in labels)
        # The curves are the clearance series, in cm.
        (with_line,) = [line for line in ax.get_lines() if line.get_label().startswith("with ")]
        assert np.allclose(with_line.get_ydata(), 100 * obs["series_clearance_with_m"])
        assert np.allclose(with_line.get_xdata(), obs["series_t_s"])
        assert [ax3.get_xlabel(), ax3.get_ylabel(), ax3.get_zlabel()] == ["x (m)", "y (m)", "z (m)"]
        assert _equal_scale(ax3)
    finally:
        plt.close(fig)


def test_arm_3d_view_shows_poses_apart_and_the_path(model, line):
    """The line case moves little: the view and the limits must keep the poses and the path legible."""
    from cobot7_env.model import kinematics as kin

    plt = figs._plt()
    fig = figs.arm_3d_figure(model, "line", line)
    try:
        (ax,) = fig.axes
        assert _equal_scale(ax)
        (path,) = [ln for ln in ax.get_lines() if ln.get_label() == "path of E"]
        assert path.get_color() == "red" and path.get_linewidth() >= 2.5
        fig.canvas.draw()
        p = _screen(ax, line["eta_d"][[0, -1], :3])
        # The path reads as a line, not a dot: over 6 % of the figure's width (about 57 pixels).
        assert np.linalg.norm(p[1] - p[0]) > 0.06 * fig.bbox.width
        q = line["q"]
        wrists = _screen(ax, np.array([kin.origins(model, q[0])[5], kin.origins(model, q[-1])[5]]))
        assert np.linalg.norm(wrists[1] - wrists[0]) > 0.06 * fig.bbox.width  # first and last pose apart
        poses = [ln for ln in ax.get_lines() if ln.get_label().startswith("arm at t = ")]
        assert len(poses) == 4
    finally:
        plt.close(fig)


@pytest.mark.slow  # writes every figure (a few seconds): out of the fast lane
def test_pybullet_strip_frames_carry_their_time(written, line):
    out, _ = written
    with Image.open(out / "arm_line_pybullet.png") as im:
        times = [float(x) for x in im.text["frame_times_s"].split()]
        labels = im.text["frame_labels"].split(" | ")
    assert len(times) == 4 and times[0] == 0.0 and times[-1] == pytest.approx(line["t"][-1])
    assert np.all(np.diff(times) > 0)
    assert labels == [figs.frame_label(t) for t in times] and labels[0] == "t = 0.00 s"


def test_label_frame_writes_its_text_top_left():
    blank = Image.new("RGB", (400, 300), (200, 200, 200))
    image = figs.label_frame(blank.copy(), "t = 1.25 s")
    a, b = np.asarray(blank), np.asarray(image)
    assert (a[:40, :150] != b[:40, :150]).any()  # the label's corner changed
    assert (a[60:, :] == b[60:, :]).all()  # nothing else did
