"""The ``cobot7`` command: the package's subcommands plus those other installed packages register.

Error policy (one rule): an error of the package's hierarchy (:class:`cobot7_env.errors.Cobot7Error`)
or an OSError on a path is the user's mistake, printed as one line ``cobot7 <cmd>: error: ...``
with exit status 2 (``COBOT7_TRACEBACK=1`` shows the traceback); anything else is a bug and
propagates with its traceback.

Other packages add subcommands through the entry-point group ``cobot7.commands``: each entry
point names a function ``add_commands(subparsers)`` (the agents register ``train``, ``bc`` and
``bench`` this way), so this package never imports them.
"""
from __future__ import annotations

import argparse
import os
import sys
from importlib.metadata import entry_points

from ..errors import Cobot7Error
from . import commands

ENTRY_POINT_GROUP = "cobot7.commands"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cobot7", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    commands.add_commands(sub)
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        ep.load()(sub)
    return parser


def is_user_error(exc: BaseException) -> bool:
    """A mistake in the user's input (bad value, wrong path), as opposed to a bug."""
    if isinstance(exc, Cobot7Error):
        return True
    return isinstance(exc, OSError) and getattr(exc, "filename", None) is not None


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except Exception as exc:
        if not is_user_error(exc) or os.environ.get("COBOT7_TRACEBACK"):
            raise
        print(f"cobot7 {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
