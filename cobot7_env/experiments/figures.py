"""The paper's figures (Fig. 4 b-f, Fig. 5 b-h), pictures of the arm, and the report text."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..model import kinematics as kin
from ..model.params import Model
from ..plants.pybullet import PyBulletSim

JOINT_LABELS = [f"$q_{i}$" for i in range(1, 8)]
XYZ = ["x", "y", "z"]
RPY = [r"$\psi$", r"$\theta$", r"$\phi$"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


LEGEND_OUTSIDE = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7)


def _panel(ax, t, y, labels, title, ylabel, log=False):
    for k in range(y.shape[1]):
        (ax.semilogy if log else ax.plot)(t, np.abs(y[:, k]) if log else y[:, k], label=labels[k], lw=1.2)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(**LEGEND_OUTSIDE)  # outside the axes: it never covers a curve


def _save(fig, path: Path) -> None:
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    with atomic_path(path) as tmp:  # never over a FIFO or through a symlink's name (issue 23)
        fig.savefig(tmp, dpi=110, format=Path(path).suffix[1:])
    _plt().close(fig)


def kinematic_figure(model: Model, case: str, kinematic: dict):
    """Fig. 4 (b)-(f) and the joint-limit margin, as a matplotlib figure."""
    plt = _plt()
    t = kinematic["t"]
    eta_d, eta = kinematic["eta_d"], kinematic["eta"]
    pos_err = eta_d[:, :3] - eta[:, :3]
    ori_err = kin.wrap_angle(eta_d[:, 3:] - eta[:, 3:])
    fig, axes = plt.subplots(2, 3, figsize=(15, 7.5), layout="constrained")
    _panel(axes[0, 0], t, np.degrees(kinematic["q"]), JOINT_LABELS, "(b) joint variables", "deg")
    _panel(axes[0, 1], t, eta_d[:, :3], XYZ, "(c) desired position of E", "m")
    _panel(axes[0, 2], t, pos_err, XYZ, "(d) position error of E", "m")
    _panel(axes[1, 0], t, eta_d[:, 3:], RPY, "(e) desired orientation angles", "rad")
    _panel(axes[1, 1], t, ori_err, RPY, "(f) orientation angle error", "rad")
    margin = kin.limit_margin(model, kinematic["q"])
    _panel(
        axes[1, 2],
        t,
        margin,
        JOINT_LABELS,
        "joint-limit margin (0 at a limit, 0.5 at mid-range)",
        "fraction of the joint range",
    )
    fig.suptitle(f"Fig. 4 ({case}): inverse kinematics (CLIK, eq. 19) with joint-limit avoidance")
    return fig


def dynamic_figure(case: str, dynamic: dict, plant: str = "PyBullet"):
    """Fig. 5 (b)-(h) and the computed torque, as a matplotlib figure."""
    plt = _plt()
    t = dynamic["t"]
    eta_d, eta = dynamic["eta_d"], dynamic["eta"]
    fig, axes = plt.subplots(2, 4, figsize=(20, 7.5), layout="constrained")
    _panel(axes[0, 0], t, dynamic["q_d"] - dynamic["q"], JOINT_LABELS, "(b) joint errors $q_d - q$", "rad")
    _panel(axes[0, 1], t, np.degrees(dynamic["q"]), JOINT_LABELS, "(c) calculated joint variables", "deg")
    _panel(axes[0, 2], t, np.degrees(dynamic["q_d"]), JOINT_LABELS, "(d) desired joint variables", "deg")
    _panel(axes[0, 3], t, eta_d[:, :3], XYZ, "(e) desired position of E", "m")
    _panel(axes[1, 0], t, eta_d[:, :3] - eta[:, :3], XYZ, "(f) position error of E", "m")
    _panel(axes[1, 1], t, eta_d[:, 3:], RPY, "(g) desired orientation angles", "rad")
    _panel(axes[1, 2], t, kin.wrap_angle(eta_d[:, 3:] - eta[:, 3:]), RPY, "(h) orientation angle error", "rad")
    _panel(axes[1, 3], t, dynamic["tau"], JOINT_LABELS, "computed torque u (eq. 25)", "N m")
    fig.suptitle(f"Fig. 5 ({case}): computed-torque tracking (eq. 25) on the {plant} plant")
    return fig


def case_figures(model: Model, case: str, kinematic: dict, dynamic: dict, out: Path, prefix: str = "") -> list[Path]:
    """Fig. 4 (b)-(f) from the kinematic stage and Fig. 5 (b)-(h) from the dynamic stage."""
    written = []
    path = out / f"{prefix}fig4_{case}_kinematic.png"
    _save(kinematic_figure(model, case, kinematic), path)
    written.append(path)
    path = out / f"{prefix}fig5_{case}_dynamic.png"
    _save(dynamic_figure(case, dynamic, prefix.rstrip("_") or "PyBullet"), path)
    written.append(path)
    return written


def _draw_arm(ax, model: Model, q, color, alpha=1.0, lw=3.0, label=None):
    o = kin.origins(model, q)
    ax.plot(o[:, 0], o[:, 1], o[:, 2], "-o", color=color, alpha=alpha, lw=lw, ms=3, label=label)
    return o


def _equal_limits(ax, points: np.ndarray, pad: float = 0.03) -> None:
    """Axis limits around ``points`` (n, 3) with one scale on x, y and z (no distorted arm)."""
    lo, hi = points.min(axis=0) - pad, points.max(axis=0) + pad
    ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo))
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))


def _side_azimuth(points: np.ndarray) -> float:
    """The azimuth (deg) that looks at the vertical plane through the base and ``points``
    (the plane the arm mostly moves in) from the side, so its poses do not fall onto one line."""
    d = points[:, :2].mean(axis=0)
    return float(np.degrees(np.arctan2(d[1], d[0]))) - 90.0


def arm_3d_figure(model: Model, case: str, kinematic: dict, poses: int = 4):
    """Fig. 4a/5a: ``poses`` poses along the path (coloured by time) and the path, equal scale."""
    plt = _plt()
    t, q, eta_d = kinematic["t"], kinematic["q"], kinematic["eta_d"]
    fig = plt.figure(figsize=(9.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    idx = np.linspace(0, len(q) - 1, poses).astype(int)
    pts = [eta_d[:, :3]]
    for n, k in enumerate(idx):
        pts.append(
            _draw_arm(
                ax,
                model,
                q[k],
                plt.cm.viridis(0.85 * n / (poses - 1)),
                alpha=0.8,
                lw=2.0,
                label=f"arm at t = {t[k]:.1f} s",
            )
        )
    p = eta_d[:, :3]
    ax.plot(*p.T, "-", color="red", lw=3.0, label="path of E", zorder=10)
    ax.scatter(*p[[0, -1]].T, color="red", s=30, depthshade=False, zorder=11)
    ax.text(*p[0] + [0, 0, 0.02], "start", color="red", fontsize=9)
    ax.text(*p[-1] + [0, 0, -0.04], "end", color="red", fontsize=9)
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    _equal_limits(ax, np.vstack(pts))
    ax.view_init(elev=18, azim=_side_azimuth(p))
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8)
    ax.set_title(
        f"({'Fig. 4a' if case == 'circle' else 'Fig. 5a'}) motion of the cobot, {case}: "
        f"{poses} poses and the end-effector path (equal scale)",
        fontsize=10,
    )
    return fig


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one bitmap size
        return ImageFont.load_default()


def label_frame(image, text: str):
    """``image`` (PIL) with ``text`` in its top-left corner, on a white box."""
    from PIL import ImageDraw

    draw = ImageDraw.Draw(image)
    font = _font(18)
    box = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(255, 255, 255))
    draw.text((8, 6), text, fill=(0, 0, 0), font=font)
    return image


def frame_label(t: float) -> str:
    return f"t = {t:.2f} s"


def arm_pictures(model: Model, case: str, kinematic: dict, out: Path, frames: int = 24) -> list[Path]:
    """Fig. 4a/5a: the arm along the path as a 3-D plot and PyBullet renders, plus an animated GIF.

    The strip's and the GIF's frames carry their time (``t = ... s``); the strip PNG also records
    them in its text chunk ``frame_times_s``.
    """
    path3d = out / f"arm_{case}_3d.png"
    _save(arm_3d_figure(model, case, kinematic), path3d)

    from PIL import Image, PngImagePlugin

    t, q, eta_d = kinematic["t"], kinematic["q"], kinematic["eta_d"]
    sim = PyBulletSim(model)
    try:
        for p in eta_d[::100, :3]:  # TinyRenderer draws no debug lines: mark the path with dots
            sim.add_marker(p, 0.006, (1.0, 0.5, 0.0, 1.0))
        images, times = [], []
        for k in np.linspace(0, len(q) - 1, frames).astype(int):
            sim.reset(q[k])
            images.append(label_frame(Image.fromarray(sim.render(400, 300)), frame_label(t[k])))
            times.append(float(t[k]))
    finally:
        sim.close()
    strip = Image.new("RGB", (400 * 4, 300))
    chosen = np.linspace(0, frames - 1, 4).astype(int)
    for n, k in enumerate(chosen):
        strip.paste(images[k], (400 * n, 0))
    info = PngImagePlugin.PngInfo()
    info.add_text("frame_times_s", " ".join(f"{times[k]:.3f}" for k in chosen))
    info.add_text("frame_labels", " | ".join(frame_label(times[k]) for k in chosen))
    strip_path = out / f"arm_{case}_pybullet.png"
    with atomic_path(strip_path) as tmp:
        strip.save(tmp, format="PNG", pnginfo=info)
    gif_path = out / f"arm_{case}.gif"
    with atomic_path(gif_path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=120, loop=0)
    return [path3d, strip_path, gif_path]


def obstacle_fig(model: Model, obs: dict):
    """Clearance against time with and without the obstacle objective, and a 3-D view (equal scale)
    of the arm at its closest approach, the sphere and the end-effector path."""
    plt = _plt()
    fig = plt.figure(figsize=(13, 5.5), layout="constrained")
    ax = fig.add_subplot(1, 2, 1)
    t = np.asarray(obs["series_t_s"])
    styles = (
        ("without", "tab:gray", "without the obstacle objective (midrange only)"),
        ("with", "tab:blue", "with the obstacle objective (eq. 17)"),
    )
    k_min = {}
    for key, color, label in styles:
        d = 100.0 * np.asarray(obs[f"series_clearance_{key}_m"])
        k_min[key] = int(np.argmin(d))
        ax.plot(t, d, color=color, lw=1.8, label=label)
        ax.plot(t[k_min[key]], d[k_min[key]], "o", color=color)
        ax.annotate(
            f"min {d[k_min[key]]:.1f} cm",
            (t[k_min[key]], d[k_min[key]]),
            textcoords="offset points",
            xytext=(6, -12 if key == "without" else 6),
            color=color,
            fontsize=8,
        )
    ax.axhline(0.0, color="tab:red", lw=1.0, ls="--", label="surface of the sphere")
    ax.set_ylim(bottom=min(-0.5, ax.get_ylim()[0]))
    ax.set_xlabel("t (s)")
    ax.set_ylabel("clearance: closest link point to sphere surface (cm)")
    ax.set_title("clearance along the line path (Case 2)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, -0.13), ncol=2, borderaxespad=0.0)

    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    index = np.asarray(obs["series_index"])
    pts = []
    for key, color, _label in styles:
        Q = obs[f"q_{key}"]
        pts.append(_draw_arm(ax3, model, Q[index[k_min[key]]], color, lw=2.5, label=f"{key}: closest pose"))
        for k in (0, len(Q) - 1):
            pts.append(_draw_arm(ax3, model, Q[k], color, alpha=0.25, lw=1.2))
    ee = kin.origins(model, obs["q_with"][-1])[-1]
    c, r = np.array(obs["center_m"]), obs["radius_m"]
    u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
    ax3.plot_surface(
        c[0] + r * np.cos(u) * np.sin(v),
        c[1] + r * np.sin(u) * np.sin(v),
        c[2] + r * np.cos(v),
        color="tab:red",
        alpha=0.35,
    )
    pts.append(np.vstack([c - r, c + r, ee]))
    ax3.set_xlabel("x (m)"), ax3.set_ylabel("y (m)"), ax3.set_zlabel("z (m)")
    _equal_limits(ax3, np.vstack(pts))
    # Half-way between looking at the arm's plane (the poses apart) and across the elbow -> sphere
    # offset, which is perpendicular to that plane (the gap visible).
    elbow = kin.origins(model, obs["q_without"][index[k_min["without"]]])[4]
    gap = c - elbow
    ax3.view_init(elev=25, azim=float(np.degrees(np.arctan2(gap[1], gap[0]))) + 45.0)
    ax3.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 1.0))
    ax3.set_title(f"sphere r = {r * 100:.0f} cm; faint: start and end poses (equal scale)", fontsize=10)
    fig.suptitle(
        f"Obstacle objective (eq. 17): minimum clearance {obs['min_clearance_without_m'] * 100:.1f} cm "
        f"without -> {obs['min_clearance_with_m'] * 100:.1f} cm with it"
    )
    return fig


def obstacle_figure(model: Model, obs: dict, out: Path) -> Path:
    path = out / "obstacle_line.png"
    _save(obstacle_fig(model, obs), path)
    return path


def report_markdown(summary: dict, figures: bool = True) -> str:
    lines = [
        "# cobot7: the paper reproduced",
        "",
        "Generated by `cobot7 reproduce`. Paths, gains, start poses: docs/model.md#gains, #cases.",
        "",
        (
            "| case | stage | max position error (m) | paper | max orientation error (rad) | "
            "min limit margin | max joint speed (rad/s) | without null space: pos. err. / margin |"
        ),
        "|---|---|---|---|---|---|---|---|",
    ]
    for case in ("circle", "line"):
        for stage, claim in (("kinematic", "1e-10"), ("dynamic", "1e-4"), ("dynamic_ideal", "1e-4")):
            s = summary[case][stage]
            lines.append(
                f"| {case} | {stage} | {s['max_position_error_m']:.2e} | {claim} | "
                f"{s['max_orientation_error_rad']:.2e} | {s['min_limit_margin']:.3f} | "
                f"{s['max_joint_speed_rad_s']:.3f} | {s['max_position_error_m_without_null_space']:.2e} / "
                f"{s['min_limit_margin_without_null_space']:.3f} |"
            )
    ns = summary["null_space_experiment"]
    ob = summary["obstacle_experiment"]
    lines += [
        "",
        "`dynamic` is the PyBullet plant, `dynamic_ideal` the model's own dynamics by RK4.",
        "",
        "## Null space (eq. 15-16) from a poorly centred start",
        "",
        (
            f"Case 2 from q0 = {ns['start_q_deg']} deg (the case's start moved along its self-motion to "
            f"q3 = -155 deg; start margin {ns['start_limit_margin']:.3f}): minimum joint-limit margin "
            f"**{ns['min_limit_margin_without']:.3f} without** and **{ns['min_limit_margin_with']:.3f} with** "
            f"the null-space term (x{ns['ratio']:.1f}); position error with it "
            f"{ns['max_position_error_m_with']:.1e} m."
        ),
        "",
        "## Obstacle objective (eq. 17)",
        "",
        (
            f"A sphere of radius {ob['radius_m']} m at {ob['center_m']} m beside the elbow's path: the "
            f"closest link point stays {ob['min_clearance_without_m']:.3f} m from its surface without the "
            f"objective and {ob['min_clearance_with_m']:.3f} m with it; position error "
            f"{ob['max_position_error_m_with']:.1e} m."
        ),
        "",
    ]
    if figures:
        lines += ["## Figures", ""]
        for case in ("circle", "line"):
            lines += [
                f"### {case}",
                "",
                f"![arm](arm_{case}_pybullet.png)",
                "",
                f"![3d](arm_{case}_3d.png) ![gif](arm_{case}.gif)",
                "",
                f"![fig4](fig4_{case}_kinematic.png)",
                "",
                f"![fig5](fig5_{case}_dynamic.png)",
                "",
            ]
        lines += ["![obstacle](obstacle_line.png)", ""]
    lines += [f"Wall time: {summary['meta']['wall_time_s']} s.", ""]
    return "\n".join(lines)
