"""Subcommands beyond `urdf` and `info`, each importing its module lazily."""
from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction) -> None:
    pass
