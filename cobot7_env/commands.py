"""Subcommands beyond `urdf` and `info`; each module registers its own and imports lazily."""
from __future__ import annotations

import argparse
import importlib

# Modules that define `add_commands(subparsers)`.
COMMAND_MODULES = ("cobot7_env.reproduce", "cobot7_env.fmu_tools", "agents.cli")


def add_commands(sub: argparse._SubParsersAction) -> None:
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if not (exc.name == name or name.startswith(f"{exc.name}.")):
                raise  # a missing dependency inside the module is a real error
            continue
        module.add_commands(sub)
