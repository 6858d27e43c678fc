"""The `cobot7` command."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np


def _cmd_urdf(args: argparse.Namespace) -> int:
    from .model import Model
    from .urdf import REPO_URDF, write_urdf

    out = Path(args.out) if args.out else REPO_URDF
    path = write_urdf(Model.default(), out)
    print(f"wrote {path}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from .robot import Robot
    from .trajectory import SPEC_START_Q_DEG

    robot = Robot.default()
    print(robot)
    m = robot.model
    print("DH (d, a, alpha_deg):")
    for i in range(7):
        print(f"  {i + 1}: {m.d[i]:.4f} {m.a[i]:.4f} {np.degrees(m.alpha[i]):6.1f}")
    for case, q_deg in SPEC_START_Q_DEG.items():
        eta = robot.pose(np.radians(q_deg))
        print(f"{case} seed pose: p = {np.round(eta[:3], 4)} m, eta_2 = {np.round(eta[3:], 4)} rad")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="cobot7", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("urdf", help="write urdf/cobot7.urdf from the model")
    p.add_argument("--out", help="output path (default: the repository's urdf/cobot7.urdf)")
    p.set_defaults(func=_cmd_urdf)
    p = sub.add_parser("info", help="print the model and the forward kinematics of the SPEC seeds")
    p.set_defaults(func=_cmd_info)
    from . import commands  # noqa: F401  (later commands register themselves here)

    commands.add_commands(sub)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError, FileNotFoundError, FileExistsError) as exc:
        # bad input (a config key, a path, an occupied run directory): one line, as argparse does;
        # COBOT7_TRACEBACK=1 shows where it was raised
        if os.environ.get("COBOT7_TRACEBACK"):
            raise
        print(f"cobot7 {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
