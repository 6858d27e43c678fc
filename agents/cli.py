"""The ``cobot7 train``, ``cobot7 bc``, ``cobot7 dataset`` (:mod:`.dataset_cli`), ``cobot7 bench``
(``--sweep``: :mod:`.sweep_bench`), ``cobot7 sweep`` and ``cobot7 export onnx`` (:mod:`.onnx_export`)
subcommands, registered through the ``cobot7.commands`` entry point (``cobot7_agents.cli:add_commands``); each
imports its module (and stable-baselines3) only when it runs. Bad input raises a :mod:`cobot7_env.errors` class (or an
OSError naming the path), which ``cobot7`` prints as one ``cobot7 <command>: error:`` line."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from . import ALGOS


def _cmd_train(args: argparse.Namespace) -> int:
    import sys

    from .config import parse_pairs
    from .rundir import TrainOptions
    from .train import TrainingInterrupted, run_training

    try:
        run_training(
            TrainOptions(
                args.algo,
                args.env,
                control=args.control,
                steps=args.steps,
                seed=args.seed,
                out=args.out,
                resume=args.resume,
                tensorboard=args.tensorboard,
                config=args.config,
                hyperparams=parse_pairs(args.hyperparams, "--hyperparams"),
                env_kwargs=parse_pairs(args.env_kwargs, "--env-kwargs"),
                mismatch=args.mismatch,
                randomize=args.randomize,
                progress_bar=not args.no_progress,
                checkpoint_freq=args.checkpoint_freq,
                init_actor=args.init_actor,
                engines=tuple(args.engines) if args.engines else None,
                vec=args.vec,
                vec_threads=args.vec_threads,
            )
        )
    except TrainingInterrupted as stop:  # Ctrl-C, SIGTERM: the checkpoint and the command that continues
        print(f"cobot7 train: {stop}", file=sys.stderr)
        return stop.exit_code  # 128 + the signal: 130, 143
    return 0


def _cmd_bc(args: argparse.Namespace) -> int:
    from .config import parse_pairs
    from .imitation import train_bc

    train_bc(
        args.env,
        control=args.control,
        seed=args.seed,
        out=args.out,
        data=args.data,
        dataset_id=args.dataset,
        episodes=args.episodes,
        epochs=args.epochs,
        noise_std=args.noise_std,
        config=args.config,
        hyperparams=parse_pairs(args.hyperparams, "--hyperparams"),
        env_kwargs=parse_pairs(args.env_kwargs, "--env-kwargs"),
        mismatch=args.mismatch,
    )
    return 0


def _cmd_dataset(args: argparse.Namespace) -> int:
    from .dataset_cli import run_dataset

    return run_dataset(args)


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.sweep is not None:
        return _bench_sweep(args)
    from .bench import run_bench

    run_bench(
        runs_dir=args.runs,
        out=args.out,
        episodes=args.episodes,
        seed=args.seed,
        plants=tuple(args.plants),
        expert_envs=args.expert_env or None,
        engines=tuple(args.engines),
    )
    return 0


def _bench_sweep(args: argparse.Namespace) -> int:
    import sys

    from cobot7_env.errors import Cobot7ValueError

    given = getattr(args, "given", ())
    if other := [o for o in given if o != "--out"]:
        raise Cobot7ValueError(
            f"--sweep {args.sweep}: {', '.join(other)}: not with --sweep (the expert runs with "
            "the cells' own evaluation settings, from their result.json); pass only --out"
        )
    from .sweep_bench import bench_sweep

    doc = bench_sweep(args.sweep, args.out if "--out" in given else None, log=lambda *a: print(*a, file=sys.stderr))
    for table in (doc["table"], doc.get("engines_table")):
        if table:
            print(table)
            print()
            print(Path(table).read_text(encoding="utf-8"), end="")
    return 0


class _Given(argparse.Action):
    """Store the value and note the option in ``namespace.given`` (so --sweep can refuse the options
    of a bench over run directories that were given, whatever their value)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        namespace.given = (*getattr(namespace, "given", ()), option_string)


def _cmd_sweep(args: argparse.Namespace) -> int:
    import sys

    from cobot7_env.errors import Cobot7ValueError

    if args.status:
        if args.grid or args.out:
            raise Cobot7ValueError(
                f"--status {args.status}: expected no GRID.yaml or --out with it (it only reads DIR)"
            )
        from .manifest import status_text

        print(status_text(args.status))
        return 0
    if not args.grid or not args.out:
        raise Cobot7ValueError("expected GRID.yaml and --out DIR (or --status DIR)")
    from .sweep import SweepInterrupted, run_sweep

    try:
        return run_sweep(args.grid, args.out, workers=args.workers, backend=args.backend, address=args.address)
    except KeyboardInterrupt as stop:  # Ctrl-C: the cells saved checkpoints; the command that continues
        why = stop if isinstance(stop, SweepInterrupted) else "interrupted before any cell started"
        print(f"cobot7 sweep: {why}", file=sys.stderr)
        return getattr(stop, "exit_code", 130)  # 128 + the signal: 130, 143


def _cmd_export_onnx(args: argparse.Namespace) -> int:
    from .onnx_export import TOLERANCE, check, export_run

    if args.check < 0:
        from cobot7_env.errors import Cobot7ValueError

        raise Cobot7ValueError(f"--check {args.check}: expected a number of observations >= 0 (0: no check)")
    path = export_run(args.run, args.out)
    print(path)
    if args.check:
        got = check(args.run, path, args.check, seed=args.seed)
        print(
            f"onnxruntime vs SB3 predict on {args.check} observations of the run's env: max |diff| "
            f"{got['max_diff']:.2g} (one batch; one at a time: {got['max_diff_single']:.2g}; SB3 one at a time "
            f"vs batched: {got['sb3_spread']:.2g})"
        )
        if not got["max_diff"] <= TOLERANCE:
            from cobot7_env.errors import Cobot7ValueError

            raise Cobot7ValueError(
                f"--run {args.run}: the ONNX actions differ from SB3's by {got['max_diff']:.3g} > {TOLERANCE} "
                f"(SB3's own float32 spread between batch sizes: {got['sb3_spread']:.3g}); {path} is written"
            )
    return 0


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """argparse's formatter that appends ``(default: X)``, except where the help text already says
    what the default is in words, or there is none (``None``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or action.default is None:
            return text
        return super()._get_help_string(action)


def _build_policy_fmu(run, out, fmi_version, platforms):
    from .policy_fmu import build_policy_fmu

    return build_policy_fmu(run, out, fmi_version, platforms)


def _mismatch() -> dict:
    from .config import MISMATCH  # when called: config needs yaml (the rl extra), --help does not

    return dict(MISMATCH)


def add_commands(sub: argparse._SubParsersAction) -> None:
    from cobot7_env.cli import commands

    from .engines import HELP as ENGINES_HELP  # from the plant registry: names only, no engine imported

    commands.POLICY_FMU_BUILDER = _build_policy_fmu  # `cobot7 fmu build --model policy`, `cosim --policy`
    commands.MISMATCH = _mismatch  # `cobot7 cosim --fmus --mismatch`

    fmt: dict[str, Any] = {"formatter_class": DefaultsHelpFormatter}
    p = sub.add_parser(
        "train",
        help="train an SB3 agent (SAC, TD3, PPO) on a cobot7 env into a run directory",
        description="Train an SB3 agent into a run directory. Ctrl-C (SIGTERM) finishes the current "
        "episode, saves a checkpoint and exits 130 (143); a second one stops at once; "
        "--resume continues exactly from the newest checkpoint.",
        **fmt,
    )
    p.add_argument("--algo", required=True, choices=ALGOS)
    p.add_argument(
        "--env",
        required=True,
        help="env ID, e.g. cobot7/Reach-v0 (module:ID imports module first, "
        "e.g. a new task's; an ID without a config trains with the generic default)",
    )
    p.add_argument("--control", choices=("torque", "residual", "task"), help="control mode (default: the config's)")
    p.add_argument("--steps", type=int, help="total env steps (default: the config's n_timesteps)")
    p.add_argument("--seed", type=int, default=0, help="the run's seed (networks, exploration, env resets)")
    p.add_argument("--out", help="run directory (default runs/<algo>_<task>_<control>[_mismatch][_rand]_s<seed>)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its newest checkpoint")
    p.add_argument("--tensorboard", action="store_true", help="log to <out>/tb")
    p.add_argument("--config", help="hyperparameter YAML (default agents/configs/<algo>_<task>.yaml)")
    p.add_argument(
        "--mismatch",
        action="store_true",
        help="train on the mismatched plant (cobot7_agents.config.MISMATCH: +2 kg payload, joint friction)",
    )
    p.add_argument(
        "--randomize",
        action="store_true",
        help="draw the plant per reset (cobot7_agents.config.RANDOMIZE: payload, friction, torque noise, "
        "a 0-2 tick torque delay, a joint-speed limit)",
    )
    p.add_argument(
        "--hyperparams",
        "-params",
        nargs="*",
        metavar="KEY=VALUE",
        help="override config entries (YAML values; dots nest: policy_kwargs.net_arch=[64,64])",
    )
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE", help="extra gym.make kwargs")
    p.add_argument("--checkpoint-freq", type=int, help="env steps between checkpoints (default: the config's)")
    p.add_argument("--init-actor", help="model.zip whose actor starts this run's (e.g. a `cobot7 bc` run's)")
    p.add_argument(
        "--engines",
        nargs="+",
        metavar="ENGINE",
        help="train on these engines at once, one env each (rank r on engine r %% k; n_envs and "
        "gradient_steps scaled: cobot7_agents.engines), e.g. pybullet mujoco ideal fmu",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--vec",
        help="the vector env: dummy (SB3's DummyVecEnv, a new run's default) or native (the ideal-plant "
        "arms' physics in one C call; the same bits, so a run may resume on either; default on --resume: "
        "the run's own)",
    )
    p.add_argument(
        "--vec-threads",
        metavar="N",
        help="--vec native: the threads its C call splits the arms over (default: the run's own, else 1)",
    )
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("bc", help="behaviour cloning of the expert into an SB3 (SAC) policy", **fmt)
    p.add_argument("--env", required=True)
    p.add_argument("--control", choices=("torque", "residual", "task"))
    p.add_argument("--seed", type=int, default=0, help="seed of the recording and the training")
    p.add_argument("--out", help="run directory (default runs/bc_<task>_<control>[_mismatch]_s<seed>)")
    p.add_argument("--data", help="an .npz of cobot7_env.envs.expert.record_expert_episodes (default: record here)")
    p.add_argument(
        "--dataset", metavar="ID", help="train on a local Minari dataset (cobot7 dataset create; the datasets extra)"
    )
    p.add_argument("--episodes", type=int, help="expert episodes to record (default: the config's)")
    p.add_argument("--epochs", type=int, help="training epochs (default: the config's)")
    p.add_argument("--noise-std", type=float, help="DART noise on the executed action (default: the config's)")
    p.add_argument("--config", help="BC YAML (default agents/configs/bc_<task>.yaml)")
    p.add_argument("--mismatch", action="store_true", help="record on the mismatched plant")
    p.add_argument("--hyperparams", "-params", nargs="*", metavar="KEY=VALUE")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE")
    p.set_defaults(func=_cmd_bc)

    from .dataset_cli import add_dataset_command

    add_dataset_command(sub, fmt, _cmd_dataset)

    p = sub.add_parser(
        "bench",
        help="the expert and every trained agent on the same seeded episodes",
        description="Bench the expert and every run directory under --runs on the same seeded "
        "episodes; or, with --sweep DIR, the expert on a cobot7 sweep's evaluation episodes and "
        "the sweep's statistics across seeds (IQM with 95% bootstrap CIs, probability of "
        "improvement over the expert, performance profiles). See docs/AGENTS.md.",
        **fmt,
    )
    p.add_argument("--runs", default="runs", action=_Given, help="directory searched for run directories")
    p.add_argument(
        "--sweep",
        metavar="DIR",
        help="a cobot7 sweep directory: bench the expert on its cells' "
        "evaluation episodes, write expert.json, stats.json, stats.md and plots, print the table",
    )
    p.add_argument(
        "--out",
        default="results/bench_agents",
        action=_Given,
        help="output directory (with --sweep DIR: DIR itself unless given)",
    )
    p.add_argument("--episodes", type=int, default=20, action=_Given, help="episodes per policy and plant")
    p.add_argument("--seed", type=int, default=1000, action=_Given, help="reset seed of the first episode")
    p.add_argument(
        "--plants",
        nargs="+",
        default=["nominal", "mismatch"],
        choices=("nominal", "mismatch"),
        action=_Given,
        help="plants to bench on (mismatch: cobot7_agents.config.MISMATCH)",
    )
    p.add_argument(
        "--engines",
        nargs="+",
        default=["pybullet"],
        metavar="ENGINE",
        action=_Given,
        help=f"{ENGINES_HELP} (default: pybullet alone, no engine columns)",
    )
    p.add_argument(
        "--expert-env",
        nargs="*",
        metavar="ID[:CONTROL]",
        action=_Given,
        help="also bench the expert here (default: only where an agent is benched)",
    )
    p.set_defaults(func=_cmd_bench)

    p = sub.add_parser(
        "sweep",
        help="train and evaluate every cell of a grid of cobot7 train options, resumably",
        description="Train and evaluate every cell of GRID.yaml (cobot7 train's options; a list "
        "is an axis) into DIR/cells/, on a pool of local worker processes or as Ray tasks. A rerun "
        "skips done "
        "cells and resumes interrupted ones from their checkpoints; Ctrl-C (SIGTERM) stops every cell at "
        "a checkpoint (exit 130, 143). See docs/AGENTS.md.",
        **fmt,
    )
    p.add_argument("grid", nargs="?", metavar="GRID.yaml", help="the grid file")
    p.add_argument("--out", metavar="DIR", help="the sweep directory (manifest.json, cells/)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="cells at a time, one torch thread each (default: 1 locally, the Ray cluster's CPUs)",
    )
    p.add_argument(
        "--backend",
        default="local",
        choices=("local", "ray"),
        help="where the cells run: local processes, or Ray tasks with retries (the ray extra)",
    )
    p.add_argument(
        "--address",
        metavar="HOST:PORT",
        help="with --backend ray: join this Ray cluster (default: start a local one on 127.0.0.1)",
    )
    p.add_argument("--status", metavar="DIR", help="print the manifest of the sweep in DIR and exit")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("export", help="export a trained policy (onnx: one ONNX file)", **fmt)
    esub = p.add_subparsers(dest="format", required=True)
    e = esub.add_parser(
        "onnx",
        help="the run's deterministic policy as ONNX, VecNormalize and extractor inside (the onnx extra)",
        description="Write the run's deterministic policy (SAC, TD3: the actor's action; PPO: the mean) "
        "as ONNX, with its VecNormalize statistics, features extractor and action scaling inside the "
        "graph and the run's env, control mode and config hash in its metadata, then check it with "
        "onnxruntime against SB3's predict. See docs/AGENTS.md.",
        **fmt,
    )
    e.add_argument("--run", required=True, metavar="RUN", help="a finished run directory (cobot7 train's --out)")
    e.add_argument("--out", metavar="PATH", help="the ONNX file (default: RUN/policy.onnx)")
    e.add_argument(
        "--check",
        type=int,
        default=1000,
        metavar="N",
        help="compare with SB3's predict on N observations of episodes of the run's env (0: no check)",
    )
    e.add_argument("--seed", type=int, default=0, help="reset seed of the check's first episode")
    e.set_defaults(func=_cmd_export_onnx)
