"""The paper's figures (Fig. 4 b-f, Fig. 5 b-h), pictures of the arm, and the report text."""
from __future__ import annotations

from pathlib import Path

import numpy as np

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


def _panel(ax, t, y, labels, title, ylabel, log=False):
    for k in range(y.shape[1]):
        (ax.semilogy if log else ax.plot)(t, np.abs(y[:, k]) if log else y[:, k], label=labels[k], lw=1.2)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)


def case_figures(model: Model, case: str, kinematic: dict, dynamic: dict, out: Path, prefix: str = "") -> list[Path]:
    """Fig. 4 (b)-(f) from the kinematic stage and Fig. 5 (b)-(h) from the dynamic stage."""
    plt = _plt()
    t = kinematic["t"]
    eta_d, eta = kinematic["eta_d"], kinematic["eta"]
    pos_err = eta_d[:, :3] - eta[:, :3]
    ori_err = kin.wrap_angle(eta_d[:, 3:] - eta[:, 3:])
    written = []
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    _panel(axes[0, 0], t, np.degrees(kinematic["q"]), JOINT_LABELS, "(b) joint variables", "deg")
    _panel(axes[0, 1], t, eta_d[:, :3], XYZ, "(c) desired position of E", "m")
    _panel(axes[0, 2], t, pos_err, XYZ, "(d) position error of E", "m")
    _panel(axes[1, 0], t, eta_d[:, 3:], RPY, "(e) desired orientation angles", "rad")
    _panel(axes[1, 1], t, ori_err, RPY, "(f) orientation angle error", "rad")
    margin = kin.limit_margin(model, kinematic["q"])
    _panel(axes[1, 2], t, margin, JOINT_LABELS, "joint-limit margin (0 at a limit)", "-")
    fig.suptitle(f"Fig. 4 ({case}): inverse kinematics (CLIK, eq. 19) with joint-limit avoidance")
    path = out / f"{prefix}fig4_{case}_kinematic.png"
    _save(fig, path)
    written.append(path)

    t = dynamic["t"]
    eta_d, eta = dynamic["eta_d"], dynamic["eta"]
    fig, axes = plt.subplots(2, 4, figsize=(18, 7.5))
    _panel(axes[0, 0], t, dynamic["q_d"] - dynamic["q"], JOINT_LABELS, "(b) joint errors $q_d - q$", "rad")
    _panel(axes[0, 1], t, np.degrees(dynamic["q"]), JOINT_LABELS, "(c) calculated joint variables", "deg")
    _panel(axes[0, 2], t, np.degrees(dynamic["q_d"]), JOINT_LABELS, "(d) desired joint variables", "deg")
    _panel(axes[0, 3], t, eta_d[:, :3], XYZ, "(e) desired position of E", "m")
    _panel(axes[1, 0], t, eta_d[:, :3] - eta[:, :3], XYZ, "(f) position error of E", "m")
    _panel(axes[1, 1], t, eta_d[:, 3:], RPY, "(g) desired orientation angles", "rad")
    _panel(axes[1, 2], t, kin.wrap_angle(eta_d[:, 3:] - eta[:, 3:]), RPY, "(h) orientation angle error", "rad")
    _panel(axes[1, 3], t, dynamic["tau"], JOINT_LABELS, "computed torque u (eq. 25)", "N m")
    fig.suptitle(f"Fig. 5 ({case}): computed-torque tracking (eq. 25) on the {prefix.rstrip('_') or 'PyBullet'} plant")
    path = out / f"{prefix}fig5_{case}_dynamic.png"
    _save(fig, path)
    written.append(path)
    return written


def _draw_arm(ax, model: Model, q, color, alpha=1.0, lw=3.0):
    o = kin.origins(model, q)
    ax.plot(o[:, 0], o[:, 1], o[:, 2], "-o", color=color, alpha=alpha, lw=lw, ms=3)


def arm_pictures(model: Model, case: str, kinematic: dict, out: Path, frames: int = 24) -> list[Path]:
    """Fig. 4a/5a: the arm along the path as a 3-D plot and PyBullet renders, plus an animated GIF."""
    plt = _plt()
    q, eta_d = kinematic["q"], kinematic["eta_d"]
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    idx = np.linspace(0, len(q) - 1, 7).astype(int)
    for n, k in enumerate(idx):
        _draw_arm(ax, model, q[k], plt.cm.viridis(n / (len(idx) - 1)), alpha=0.9)
    ax.plot(*eta_d[:, :3].T, "r--", lw=1.5, label="path")
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    ax.set_box_aspect((1, 1, 1))
    lim = 0.6
    ax.set_xlim(-0.2, lim), ax.set_ylim(-lim, 0.2), ax.set_zlim(0, 0.8)
    ax.legend()
    ax.set_title(f"({'Fig. 4a' if case == 'circle' else 'Fig. 5a'}) motion of the cobot, {case}")
    path3d = out / f"arm_{case}_3d.png"
    _save(fig, path3d)

    from PIL import Image

    sim = PyBulletSim(model)
    try:
        for p in eta_d[::100, :3]:  # TinyRenderer draws no debug lines: mark the path with dots
            sim.add_marker(p, 0.006, (1.0, 0.5, 0.0, 1.0))
        images = []
        for k in np.linspace(0, len(q) - 1, frames).astype(int):
            sim.reset(q[k])
            images.append(Image.fromarray(sim.render(400, 300)))
        strip = Image.new("RGB", (400 * 4, 300))
        for n, k in enumerate(np.linspace(0, frames - 1, 4).astype(int)):
            strip.paste(images[k], (400 * n, 0))
        strip_path = out / f"arm_{case}_pybullet.png"
        strip.save(strip_path)
        gif_path = out / f"arm_{case}.gif"
        images[0].save(gif_path, save_all=True, append_images=images[1:], duration=120, loop=0)
    finally:
        sim.close()
    return [path3d, strip_path, gif_path]


def obstacle_figure(model: Model, obs: dict, out: Path) -> Path:
    plt = _plt()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for label, color in (("q_without", "tab:gray"), ("q_with", "tab:blue")):
        for k in np.linspace(0, len(obs[label]) - 1, 5).astype(int):
            _draw_arm(ax, model, obs[label][k], color, alpha=0.8, lw=2)
    c, r = np.array(obs["center_m"]), obs["radius_m"]
    u, v = np.mgrid[0:2 * np.pi:20j, 0:np.pi:10j]
    ax.plot_surface(c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
                    c[2] + r * np.cos(v), color="tab:red", alpha=0.4)
    ax.set_box_aspect((1, 1, 1))
    ax.set_title(f"obstacle objective (eq. 17): clearance {obs['min_clearance_without_m']:.3f} m (gray, "
                 f"without) -> {obs['min_clearance_with_m']:.3f} m (blue)", fontsize=9)
    path = out / "obstacle_line.png"
    _save(fig, path)
    return path


def report_markdown(summary: dict, figures: bool = True) -> str:
    lines = ["# cobot7: the paper reproduced", "",
             "Generated by `cobot7 reproduce`. Paths, gains and start poses: SPEC sections 3-4.", "",
             "| case | stage | max position error (m) | paper | max orientation error (rad) | "
             "min limit margin | max joint speed (rad/s) | without null space: pos. err. / margin |",
             "|---|---|---|---|---|---|---|---|"]
    for case in ("circle", "line"):
        for stage, claim in (("kinematic", "1e-10"), ("dynamic", "1e-4"), ("dynamic_ideal", "1e-4")):
            s = summary[case][stage]
            lines.append(f"| {case} | {stage} | {s['max_position_error_m']:.2e} | {claim} | "
                         f"{s['max_orientation_error_rad']:.2e} | {s['min_limit_margin']:.3f} | "
                         f"{s['max_joint_speed_rad_s']:.3f} | {s['max_position_error_m_without_null_space']:.2e} / "
                         f"{s['min_limit_margin_without_null_space']:.3f} |")
    ns = summary["null_space_experiment"]
    ob = summary["obstacle_experiment"]
    lines += ["", "`dynamic` is the PyBullet plant, `dynamic_ideal` the model's own dynamics by RK4.", "",
              "## Null space (eq. 15-16) from a poorly centred start", "",
              f"Case 2 from q0 = {ns['start_q_deg']} deg (the SPEC start moved along its self-motion to "
              f"q3 = -155 deg; start margin {ns['start_limit_margin']:.3f}): minimum joint-limit margin "
              f"**{ns['min_limit_margin_without']:.3f} without** and **{ns['min_limit_margin_with']:.3f} with** "
              f"the null-space term (x{ns['ratio']:.1f}); position error with it "
              f"{ns['max_position_error_m_with']:.1e} m.", "",
              "## Obstacle objective (eq. 17)", "",
              f"A sphere of radius {ob['radius_m']} m at {ob['center_m']} m beside the elbow's path: the "
              f"closest link point stays {ob['min_clearance_without_m']:.3f} m from its surface without the "
              f"objective and {ob['min_clearance_with_m']:.3f} m with it; position error "
              f"{ob['max_position_error_m_with']:.1e} m.", ""]
    if figures:
        lines += ["## Figures", ""]
        for case in ("circle", "line"):
            lines += [f"### {case}", "", f"![arm](arm_{case}_pybullet.png)", "",
                      f"![3d](arm_{case}_3d.png) ![gif](arm_{case}.gif)", "",
                      f"![fig4](fig4_{case}_kinematic.png)", "", f"![fig5](fig5_{case}_dynamic.png)", ""]
        lines += ["![obstacle](obstacle_line.png)", ""]
    lines += [f"Wall time: {summary['meta']['wall_time_s']} s.", ""]
    return "\n".join(lines)
