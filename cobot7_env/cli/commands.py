"""The package's own subcommands: ``urdf``, ``info``, ``reproduce``, ``fmu build|generate`` and
``cosim``. Each imports what it runs only when it runs.

A command that writes takes ``--out`` and otherwise writes under the current directory (never
into the installation): ``cobot7.urdf``, ``Cobot7Dynamics.fmu``, ``results/``,
``results/cosim_<case>/``. The one exception is an FMU built because none was named
(``cosim`` without ``--fmu``): it goes to the user's cache (:func:`cobot7_env.export.fmu.ensure_fmu`).
None of them needs an extra (fmpy and matplotlib are core dependencies)."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def _cmd_urdf(args: argparse.Namespace) -> int:
    from ..export.urdf import write_urdf
    from ..model.params import Model

    print(f"wrote {write_urdf(Model.default(), Path(args.out))}")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from ..model.robot import Robot
    from ..motion.cases import SPEC_START_Q_DEG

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


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..experiments.reproduce import reproduce

    reproduce(args.out, figures=not args.no_figures)
    return 0


def _cmd_fmu_build(args: argparse.Namespace) -> int:
    from ..export.fmu import build_fmu

    print(f"wrote {build_fmu(args.out, platforms=args.platforms, fmi_version=args.fmi)}")
    return 0


def _cmd_fmu_generate(args: argparse.Namespace) -> int:
    from ..export.fmu import write_generated

    for path in write_generated(args.out, fmi_version=args.fmi):
        print(f"wrote {path}")
    return 0


def _cmd_cosim(args: argparse.Namespace) -> int:
    from ..experiments.cosim import run_cosim

    summary = run_cosim(args.case, args.out, fmu_path=args.fmu)
    for key, value in summary.items():
        print(f"{key}: {value}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    from ..export.fmu import FMI_VERSIONS, FMU_NAME, PLATFORMS
    from ..export.urdf import DEFAULT_OUT as URDF_OUT
    from ..motion.cases import CASES

    p = sub.add_parser("urdf", help="write the URDF of the model (in a checkout, `cobot7 urdf "
                       "--out urdf/cobot7.urdf` regenerates the committed one)")
    p.add_argument("--out", default=str(URDF_OUT), help="output path")
    p.set_defaults(func=_cmd_urdf)
    p = sub.add_parser("info", help="print the model and the forward kinematics of the SPEC seeds")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("reproduce", help="reproduce the paper's figures and errors (the main job)")
    p.add_argument("--out", default="results", help="output directory")
    p.add_argument("--no-figures", action="store_true", help="only summary.json and report.md")
    p.set_defaults(func=_cmd_reproduce)
    p = sub.add_parser("fmu", help="build the FMU of the dynamics (FMI 2.0 or 3.0, CS + ME)")
    fsub = p.add_subparsers(dest="fmu_command", required=True)
    b = fsub.add_parser("build", help="generate, compile and zip Cobot7Dynamics.fmu")
    b.add_argument("--out", default=FMU_NAME, help="output path")
    b.add_argument("--platforms", nargs="+", default="native", metavar="PLATFORM",
                   help="binaries to build: 'native' (this machine's, with its C compiler), "
                   "'all', or some of " + ", ".join(PLATFORMS) + " (all but native are built "
                   "with zig: pip install 'cobot7-env[cross]')")
    b.set_defaults(func=_cmd_fmu_build)
    g = fsub.add_parser("generate", help="write the generated config.h and modelDescription.xml")
    g.add_argument("--out", required=True, help="output directory")
    g.set_defaults(func=_cmd_fmu_generate)
    for parser in (b, g):
        parser.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2,
                            help="FMI version: 2 (FMI 2.0) or 3 (FMI 3.0: arrays, exact "
                            "directional and adjoint derivatives)")
    c = sub.add_parser("cosim", help="the paper's controller closed around the FMU (FMPy, 1 kHz)")
    c.add_argument("--case", choices=CASES, required=True)
    c.add_argument("--out", help="output directory (default: results/cosim_<case>)")
    c.add_argument("--fmu", help="FMU to use (default: the model's FMU in the user's cache, "
                   "$XDG_CACHE_HOME/cobot7 or ~/.cache/cobot7, built there when missing)")
    c.set_defaults(func=_cmd_cosim)
