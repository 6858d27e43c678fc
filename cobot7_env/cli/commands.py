"""The package's own subcommands: ``urdf``, ``info``, ``reproduce``, ``fmu build|generate`` and
``cosim``. Each imports what it runs only when it runs.

A command that writes takes ``--out`` and otherwise writes under the current directory (never
into the installation): ``cobot7.urdf``, ``Cobot7Dynamics.fmu``, ``results/``,
``results/cosim_<case>/``. The one exception is an FMU built because none was named
(``cosim`` without ``--fmu``): it goes to the user's cache (:func:`cobot7_env.export.fmu.ensure_fmu`).
None of them needs an extra (fmpy and matplotlib are core dependencies)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import Cobot7ValueError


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

    reproduce(args.out, figures=not args.no_figures, plant=args.plant)
    return 0


#: The builder of ``--model policy`` FMUs, ``(run, out, fmi_version, platforms) -> Path``: set by
#: the agents package when it registers its commands (cobot7_agents.cli), None without it (this
#: package never imports it).
POLICY_FMU_BUILDER: Callable[..., Path] | None = None


#: ``cobot7 cosim --mismatch``'s plant, ``() -> {payload_mass, joint_friction}``: the agents
#: package's ``cobot7_agents.config.MISMATCH`` (the mismatch its runs train and are benchmarked
#: under), set when it registers its commands; None without it (the numbers live there once).
MISMATCH: Callable[[], dict] | None = None


def _policy_builder(flag: str) -> Callable[..., Path]:
    if POLICY_FMU_BUILDER is None:
        raise Cobot7ValueError(
            f"{flag}: needs the agents package (cobot7_agents, the rl extra): pip install 'cobot7-env[rl]'"
        )
    return POLICY_FMU_BUILDER


def _cmd_fmu_build(args: argparse.Namespace) -> int:
    from ..export.fmu import build_fmu, spec_of

    if (args.model == "policy") != (args.run is not None):
        raise Cobot7ValueError(
            "--run: goes with --model policy (the trained run whose policy the FMU is), and only there"
        )
    if args.model == "policy":
        built = _policy_builder("--model policy")(args.run, args.out, args.fmi, args.platforms)
        print(f"wrote {built}")
        return 0
    out = args.out or spec_of(args.model).file_name
    print(f"wrote {build_fmu(out, platforms=args.platforms, fmi_version=args.fmi, spec=args.model)}")
    return 0


def _cmd_fmu_generate(args: argparse.Namespace) -> int:
    from ..export.fmu import write_generated

    for path in write_generated(args.out, fmi_version=args.fmi, spec=args.model):
        print(f"wrote {path}")
    return 0


def _cmd_fmu_ssp(args: argparse.Namespace) -> int:
    from ..export.ssp import POLICY_SSP_NAME, SSP_NAME, Controller, build_ssp

    arm = None
    if args.mismatch:
        from ..experiments.cosim_fmus import arm_parameters
        from ..model.params import Model

        arm = arm_parameters(_mismatch_of("--mismatch"), Model.default())
    if args.policy is None:
        print(f"wrote {build_ssp(args.out or SSP_NAME, args.case, arm=arm)}")
        return 0
    import tempfile

    from ..export.fmu_policy import POLICY_CASES

    build = _policy_builder("--policy")
    with tempfile.TemporaryDirectory(prefix="cobot7_policy_fmu_") as tmp:
        fmu = build(args.policy, Path(tmp) / "Cobot7Policy.fmu", 2, "native")
        policy = Controller(
            fmu,
            {"case": POLICY_CASES.index(args.case)},
            f"The policy of run {Path(args.policy).name} closed around the arm",
        )
        print(f"wrote {build_ssp(args.out or POLICY_SSP_NAME, args.case, controller=policy, arm=arm)}")
    return 0


def _cmd_fmu_crosscheck(args: argparse.Namespace) -> int:
    from ..export.crosscheck import crosscheck

    problems = crosscheck(args.out, platforms=args.platforms)
    for folder, problem in problems.items():
        print(f"{'passed' if problem is None else 'FAILED: ' + problem}  {folder}")
    return 0 if all(p is None for p in problems.values()) else 1


def _mismatch_of(flag: str) -> dict:
    if MISMATCH is None:
        raise Cobot7ValueError(
            f"{flag}: needs the agents package (cobot7_agents.config.MISMATCH, the rl extra): "
            "pip install 'cobot7-env[rl]'"
        )
    return MISMATCH()


def _cosim_mismatch(args: argparse.Namespace) -> dict | None:
    if not args.mismatch:
        return None
    if not args.fmus:
        raise Cobot7ValueError("--mismatch: needs --fmus (the payload and friction are the dynamics FMU's parameters)")
    return _mismatch_of("--mismatch")


def _cmd_cosim(args: argparse.Namespace) -> int:
    if args.compare and args.policy is None:
        raise Cobot7ValueError(
            "--compare: needs --fmus and --policy RUN (the policy to set beside the paper's controller)"
        )
    mismatch = _cosim_mismatch(args)
    if args.policy is not None:
        if not args.fmus or (args.controller_fmu and not args.compare):
            raise Cobot7ValueError(
                "--policy: needs --fmus and no --controller-fmu (the policy FMU is the controller) unless --compare"
            )
        import tempfile

        build = _policy_builder("--policy")
        with tempfile.TemporaryDirectory(prefix="cobot7_policy_fmu_") as tmp:
            fmu = build(args.policy, Path(tmp) / "Cobot7Policy.fmu", 2, "native")
            if args.compare:
                from ..experiments.cosim_compare import run_cosim_compare

                rows = run_cosim_compare(
                    args.case, fmu, args.out, args.controller_fmu, args.fmu, mismatch, str(args.policy)
                )
                summary = {"out": rows["out"]}
            else:
                from ..experiments.cosim_policy import run_cosim_policy

                summary = run_cosim_policy(
                    args.case, fmu, args.out, fmu_path=args.fmu, run=str(args.policy), mismatch=mismatch
                )
    elif args.fmus:
        from ..experiments.cosim_fmus import run_cosim_fmus

        summary = run_cosim_fmus(
            args.case, args.out, controller_fmu=args.controller_fmu, fmu_path=args.fmu, mismatch=mismatch
        )
    else:
        if args.controller_fmu:
            raise Cobot7ValueError("--controller-fmu: needs --fmus (without it the controller is Python)")
        from ..experiments.cosim import run_cosim

        summary = run_cosim(args.case, args.out, fmu_path=args.fmu)
    for key, value in summary.items():
        print(f"{key}: {value}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    from ..export.fmu import FMI_VERSIONS, PLATFORMS, SPECS
    from ..export.ssp import POLICY_SSP_NAME, SSP_NAME
    from ..export.urdf import DEFAULT_OUT as URDF_OUT
    from ..motion.cases import CASES

    p = sub.add_parser(
        "urdf",
        help="write the URDF of the model (in a checkout, `cobot7 urdf "
        "--out urdf/cobot7.urdf` regenerates the committed one)",
    )
    p.add_argument("--out", default=str(URDF_OUT), help="output path")
    p.set_defaults(func=_cmd_urdf)
    p = sub.add_parser("info", help="print the model and the forward kinematics of the cases' seeds")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("reproduce", help="reproduce the paper's figures and errors (the main job)")
    p.add_argument("--out", default="results", help="output directory")
    p.add_argument("--no-figures", action="store_true", help="only summary.json and report.md")
    from ..plants.base import listing, plant_names  # names only: no engine is imported

    p.add_argument(
        "--plant",
        default="pybullet",
        choices=plant_names(),
        help=f"the plant of the dynamic stage: {listing()}; the dynamic_ideal stage always runs on the ideal plant",
    )
    p.set_defaults(func=_cmd_reproduce)
    p = sub.add_parser(
        "fmu",
        help="build the FMUs: the dynamics (FMI 2.0 or 3.0, CS + ME), the "
        "controller (FMI 2.0 or 3.0 CS), the SSP of the loop",
    )
    fsub = p.add_subparsers(dest="fmu_command", required=True)
    b = fsub.add_parser("build", help="generate, compile and zip Cobot7Dynamics.fmu (or Cobot7Controller.fmu)")
    b.add_argument(
        "--out", help="output path (default: ./Cobot7Dynamics.fmu, ./Cobot7Controller.fmu with --model controller)"
    )
    b.add_argument(
        "--platforms",
        nargs="+",
        default="native",
        metavar="PLATFORM",
        help="binaries to build: 'native' (this machine's, with its C compiler), "
        "'all', or some of " + ", ".join(PLATFORMS) + " (all but native are built "
        "with zig: pip install 'cobot7-env[cross]')",
    )
    b.set_defaults(func=_cmd_fmu_build)
    g = fsub.add_parser("generate", help="write the generated config.h and modelDescription.xml")
    g.add_argument("--out", required=True, help="output directory")
    g.set_defaults(func=_cmd_fmu_generate)
    for parser in (b, g):
        parser.add_argument(
            "--fmi",
            type=int,
            choices=FMI_VERSIONS,
            default=2,
            help="FMI version: 2 (FMI 2.0) or 3 (FMI 3.0: arrays, exact "
            "directional and adjoint derivatives; the dynamics only)",
        )
        parser.add_argument(
            "--model",
            choices=(*SPECS, "policy") if parser is b else tuple(SPECS),
            default="dynamics",
            help="which FMU: the arm's dynamics, the paper's controller"
            + (" or a trained policy (--run)" if parser is b else ""),
        )
    b.add_argument(
        "--run",
        metavar="RUN",
        help="with --model policy: the run directory (cobot7 train) whose policy becomes Cobot7Policy.fmu "
        "(default --out: ./Cobot7Policy.fmu)",
    )
    s_ = fsub.add_parser(
        "ssp", help="write Cobot7Loop.ssp: both FMUs wired as a closed loop, with a paper case's parameters"
    )
    s_.add_argument("--out", help=f"output path (default: ./{SSP_NAME}, ./{POLICY_SSP_NAME} with --policy)")
    s_.add_argument("--case", choices=CASES, default="line", help="the paper case")
    s_.add_argument(
        "--policy",
        metavar="RUN",
        help="a trained run's policy FMU (Cobot7Policy.fmu, built from the run) as the loop's controller "
        "(default: the paper's controller, Cobot7Controller.fmu)",
    )
    s_.add_argument(
        "--mismatch",
        action="store_true",
        help="the arm's parameters in the SSV with the agents' mismatch (cobot7_agents.config.MISMATCH)",
    )
    s_.set_defaults(func=_cmd_fmu_ssp)
    x = fsub.add_parser(
        "crosscheck",
        help="write the dynamics and controller FMUs (FMI 2.0 and 3.0, CS and ME where provided) in "
        "the FMI cross-check layout with their numpy references and FMPy's results of this platform",
    )
    x.add_argument("--out", required=True, help="output directory (the cross-check repository's root)")
    x.add_argument(
        "--platforms",
        nargs="+",
        default="native",
        metavar="PLATFORM",
        help="binaries to build and file, as for `cobot7 fmu build` (default: native); FMPy simulates "
        "this machine's platform only",
    )
    x.set_defaults(func=_cmd_fmu_crosscheck)
    c = sub.add_parser("cosim", help="the paper's controller closed around the FMU (FMPy, 1 kHz)")
    c.add_argument("--case", choices=CASES, required=True)
    c.add_argument(
        "--out", help="output directory (default: results/cosim_<case>, results/cosim_fmus_<case> with --fmus)"
    )
    c.add_argument(
        "--fmu",
        help="FMU of the dynamics to use (default: the model's FMU in the "
        "user's cache, $XDG_CACHE_HOME/cobot7 or ~/.cache/cobot7, built there when "
        "missing)",
    )
    c.add_argument(
        "--fmus",
        action="store_true",
        help="the controller as an FMU too (Cobot7Controller): the whole loop in C, FMPy only as the master",
    )
    c.add_argument(
        "--controller-fmu", help="with --fmus: the controller FMU to use (default: the model's, in the user's cache)"
    )
    c.add_argument(
        "--policy",
        metavar="RUN",
        help="with --fmus: a trained run's policy as the controller (its Cobot7Policy.fmu, built from the run; "
        "summary in results/cosim_policy_<case> by default)",
    )
    c.add_argument(
        "--compare",
        action="store_true",
        help="with --fmus --policy RUN: the paper's controller FMU and the policy FMU each around the same "
        "dynamics FMU; one table (comparison.md, comparison.json) and figure (comparison.png) in "
        "results/cosim_compare_<case> by default",
    )
    c.add_argument(
        "--mismatch",
        action="store_true",
        help="with --fmus: the dynamics FMU with the agents' mismatch (cobot7_agents.config.MISMATCH: "
        "a payload and joint friction the controllers do not know) as its parameters",
    )
    c.set_defaults(func=_cmd_cosim)
