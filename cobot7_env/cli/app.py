"""The ``cobot7`` command: the package's subcommands plus those other installed packages register.

Error policy (one rule): an error of the package's hierarchy (:class:`cobot7_env.errors.Cobot7Error`)
or an OSError on a path is the user's mistake, printed as one line ``cobot7 <cmd>: error: ...``
with exit status 2 (``COBOT7_TRACEBACK=1`` shows the traceback); anything else is a bug and
propagates with its traceback. A missing optional dependency is the user's too: a
``ModuleNotFoundError`` of a module an extra installs (:data:`cobot7_env.errors.OPTIONAL_MODULES`)
becomes ``cobot7 train: error: needs the rl extra (yaml is not installed): pip install
'cobot7-env[rl]'``.

Every subcommand's ``--help`` shows its defaults (:class:`HelpFormatter`): the subparsers are made
with :class:`Parser`, so the subcommands of other packages get it too.

Other packages add subcommands through the entry-point group ``cobot7.commands``: each entry
point names a function ``add_commands(subparsers)`` (the agents register ``train``, ``bc`` and
``bench`` this way), so this package never imports them.
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
from importlib.metadata import entry_points

from ..errors import ENVIRONMENT_ERRNOS, Cobot7Error, as_missing_extra
from . import commands

ENTRY_POINT_GROUP = "cobot7.commands"


def _shows_default(action: argparse.Action) -> bool:
    """An option whose default is worth printing: not None (the help text says what happens
    then), not a flag's False, not suppressed."""
    return (
        bool(action.option_strings)
        and not action.required
        and action.default is not None
        and action.default is not argparse.SUPPRESS
        and not isinstance(action.default, bool)
    )


class HelpFormatter(argparse.HelpFormatter):
    """``argparse.ArgumentDefaultsHelpFormatter``, but quiet where it would only add noise: an
    option whose help already names its default (``"(default: the config's)"``), whose default is
    None or a flag's False. An option with a default and no help text gets ``default: X``."""

    def _format_action(self, action: argparse.Action) -> str:
        if not action.help and _shows_default(action):
            action = copy.copy(action)
            action.help = "default: %(default)s"
        return super()._format_action(action)

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text.lower() or not _shows_default(action):
            return text
        return f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """The parser of ``cobot7`` and of every subcommand (``add_subparsers`` makes its parsers of
    the parent's class): :class:`HelpFormatter` unless a caller names another formatter."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="cobot7", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    commands.add_commands(sub)
    for ep in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        ep.load()(sub)
    return parser


def is_user_error(exc: BaseException) -> bool:
    """A mistake in the user's input (bad value, wrong path, an extra not installed), as opposed
    to a bug."""
    if isinstance(exc, Cobot7Error) or as_missing_extra(exc) is not None:
        return True
    if not isinstance(exc, OSError):
        return False
    return getattr(exc, "filename", None) is not None or exc.errno in ENVIRONMENT_ERRNOS


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except Exception as exc:
        if not is_user_error(exc) or os.environ.get("COBOT7_TRACEBACK"):
            raise
        print(f"cobot7 {args.command}: error: {as_missing_extra(exc) or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
