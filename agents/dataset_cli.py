"""``cobot7 dataset create|list|show|delete`` (:mod:`.datasets`, which needs the datasets extra and is
imported only when the command runs) and the recipes ``create --recipe FILE`` reads (the shipped
standard set: ``agents/recipes/standard.yaml``).

A recipe is a YAML mapping: optional defaults ``episodes``, ``seed``, ``ref_episodes``, and
``datasets``, a list of entries with ``env`` and optionally ``control``, ``policy``, ``mismatch``,
``episodes``, ``seed``, ``id``; an ``env`` or ``control`` that is a list is an axis (one dataset per
combination). Every entry is checked, and no ID may exist (without ``--force``), before the first
dataset is made.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

from cobot7_env.errors import Cobot7ValueError

RECIPE_DEFAULTS = {"episodes": 10, "seed": 0, "ref_episodes": 3}
ENTRY_KEYS = ("env", "control", "policy", "mismatch", "episodes", "seed", "id")
CONTROLS = ("torque", "residual", "task")


def add_dataset_command(sub: argparse._SubParsersAction, fmt: dict, func) -> None:
    p = sub.add_parser(
        "dataset",
        help="the expert's or a trained agent's episodes as Minari datasets (the datasets extra)",
        description="Create, list, show and delete local Minari datasets (MINARI_DATASETS_PATH, "
        "default ~/.minari/datasets) of cobot7 episodes. See docs/datasets.md.",
        **fmt,
    )
    dsub = p.add_subparsers(dest="action", required=True)
    c = dsub.add_parser("create", help="collect episodes into a new dataset", **fmt)
    c.add_argument("--env", help="env ID, e.g. cobot7/TrackLine-v0 (or --recipe)")
    c.add_argument("--control", choices=CONTROLS, help="control mode (default: the env's, or the RUN's)")
    c.add_argument("--policy", default="expert", metavar="expert|RUN", help="the expert or a run directory")
    c.add_argument("--episodes", type=int, default=RECIPE_DEFAULTS["episodes"], help="episodes to collect")
    c.add_argument("--seed", type=int, default=RECIPE_DEFAULTS["seed"], help="reset seed of the first episode")
    c.add_argument("--mismatch", action="store_true", help="collect on the mismatched plant (config.MISMATCH)")
    c.add_argument("--id", help="dataset ID namespace/name-vN (default cobot7/<task>-<control>-<policy>[-mismatch]-v0)")
    c.add_argument("--force", action="store_true", help="replace a dataset of the same ID")
    c.add_argument(
        "--ref-episodes",
        type=int,
        default=RECIPE_DEFAULTS["ref_episodes"],
        help="episodes of the random policy and the expert for ref_min_score and ref_max_score",
    )
    c.add_argument("--recipe", metavar="FILE", help="create every dataset of a recipe YAML (with --force only)")
    dsub.add_parser("list", help="the local datasets, one line each", **fmt)
    for name, what in (("show", "print a dataset's metadata as JSON"), ("delete", "delete a local dataset")):
        d = dsub.add_parser(name, help=what, **fmt)
        d.add_argument("dataset_id", metavar="ID")
    p.set_defaults(func=func)


def run_dataset(args: argparse.Namespace) -> int:
    from . import datasets

    if args.action == "list":
        for ds_id in sorted(datasets.minari.list_local_datasets()):
            s = datasets.summary(datasets.minari.load_dataset(ds_id))
            print(
                f"{s['id']}  {s['env']}  {s.get('control', '?')}  {s['episodes']} episodes  "
                f"{s['steps']} steps  {s['size_mb']:g} MB  {s['algorithm']}"
            )
        return 0
    if args.action == "show":
        meta = dict(datasets.load(args.dataset_id, "ID").storage.metadata)
        print(json.dumps(meta, indent=2, sort_keys=True, default=_plain))
        return 0
    if args.action == "delete":
        datasets.delete(args.dataset_id)
        print(f"deleted {args.dataset_id}")
        return 0
    if args.recipe:
        given = [o for o in ("env", "control", "id", "mismatch") if getattr(args, o) not in (None, False)]
        if given:
            raise Cobot7ValueError(f"--recipe {args.recipe}: --{given[0]} is the recipe's to give; pass only --force")
        jobs = read_recipe(args.recipe)
    elif not args.env:
        raise Cobot7ValueError("create: expected --env ID (or --recipe FILE)")
    else:
        jobs = [
            {
                "env": args.env,
                "control": args.control,
                "policy": args.policy,
                "mismatch": args.mismatch,
                "episodes": args.episodes,
                "seed": args.seed,
                "id": args.id,
                "ref_episodes": args.ref_episodes,
            }
        ]
    if args.recipe:
        _check_jobs(args, jobs, datasets)
    for job in jobs:
        datasets.create(
            job["env"],
            control=job["control"],
            policy=job["policy"],
            episodes=job["episodes"],
            seed=job["seed"],
            mismatch=job["mismatch"],
            dataset_id=job["id"],
            force=args.force,
            ref_episodes=job["ref_episodes"],
        )
    return 0


def _check_jobs(args, jobs: list[dict], datasets) -> None:
    """Every env of a recipe a cobot7 ID, every ``id`` well formed, none existing (without --force)."""
    from cobot7_env.envs.arm import ArmConfig

    from .envids import check_env

    ids = []
    for job in jobs:
        check_env(job["env"])
        if job["id"] is not None:
            ids.append(datasets.check_id(job["id"], f"--recipe {args.recipe}: id"))
        elif job["policy"] == "expert":
            ids.append(datasets.default_id(job["env"], job["control"] or ArmConfig.control, "expert", job["mismatch"]))
    if not args.force and (taken := [i for i in ids if datasets.exists(i)]):
        raise Cobot7ValueError(
            f"--recipe {args.recipe}: {', '.join(taken)} exist; pass --force to replace them (nothing was made)"
        )


def _plain(x):
    return sorted(x) if isinstance(x, set) else str(x)


def read_recipe(path: str | Path) -> list[dict]:
    """The jobs of a recipe file (module docstring), each entry checked and its axes expanded."""
    import yaml

    from . import yamlfile

    try:
        doc = yamlfile.load(path)
    except yaml.YAMLError as exc:
        raise Cobot7ValueError(f"--recipe {path}: not a readable YAML file ({' '.join(str(exc).split())})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("datasets"), list):
        raise Cobot7ValueError(f"--recipe {path}: expected a mapping with a list 'datasets' (agents/recipes/*.yaml)")
    if bad := sorted(set(doc) - {"datasets", *RECIPE_DEFAULTS}):
        raise Cobot7ValueError(
            f"--recipe {path}: unknown key {bad[0]!r}; expected datasets, {', '.join(RECIPE_DEFAULTS)}"
        )
    defaults = {**RECIPE_DEFAULTS, **{k: doc[k] for k in RECIPE_DEFAULTS if k in doc}}
    jobs = []
    for i, entry in enumerate(doc["datasets"]):
        where = f"--recipe {path}: datasets[{i}]"
        if not isinstance(entry, dict) or "env" not in entry:
            raise Cobot7ValueError(f"{where}: expected a mapping with 'env', got {entry!r}")
        if bad := sorted(set(entry) - set(ENTRY_KEYS)):
            raise Cobot7ValueError(f"{where}: unknown key {bad[0]!r}; expected one of {', '.join(ENTRY_KEYS)}")
        envs = entry["env"] if isinstance(entry["env"], list) else [entry["env"]]
        control = entry.get("control")
        controls = control if isinstance(control, list) else [control]
        if bad_c := [c for c in controls if c not in (None, *CONTROLS)]:
            raise Cobot7ValueError(f"{where}: control {bad_c[0]!r}; expected one of {', '.join(CONTROLS)}")
        if entry.get("id") is not None and len(envs) * len(controls) > 1:
            raise Cobot7ValueError(f"{where}: an 'id' names one dataset, but the entry has axes")
        for env, ctrl in itertools.product(envs, controls):
            jobs.append(
                {
                    "env": env,
                    "control": ctrl,
                    "policy": entry.get("policy", "expert"),
                    "mismatch": bool(entry.get("mismatch", False)),
                    "episodes": entry.get("episodes", defaults["episodes"]),
                    "seed": entry.get("seed", defaults["seed"]),
                    "id": entry.get("id"),
                    "ref_episodes": defaults["ref_episodes"],
                }
            )
    return jobs
