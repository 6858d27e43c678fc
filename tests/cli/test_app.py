"""The ``cobot7`` command's one error rule, and subcommands registered by entry points."""
from __future__ import annotations

import argparse
import subprocess
import sys

import pytest

from cobot7_env.cli import app as cli
from cobot7_env.errors import Cobot7ValueError, IKError

BUILD_PARSER = cli.build_parser


def _parser_with(func):
    """cobot7's parser plus a subcommand ``boom`` that runs ``func``."""
    parser = BUILD_PARSER()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sub.add_parser("boom").set_defaults(func=lambda args: func())
    return parser


@pytest.mark.parametrize("exc", [Cobot7ValueError("--steps = -1: expected a positive integer"),
                                 IKError("target beyond reach"),
                                 FileNotFoundError(2, "No such file or directory", "/nope/x.yaml")])
def test_a_user_error_is_one_line_and_exit_2(monkeypatch, capsys, exc):
    def fail():
        raise exc

    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(fail))
    assert cli.main(["boom"]) == 2
    err = capsys.readouterr().err
    assert err == f"cobot7 boom: error: {exc}\n"


@pytest.mark.parametrize("exc", [ValueError("a bug"), KeyError("a bug"), OSError("no filename"),
                                 ZeroDivisionError()])
def test_anything_else_is_a_bug_with_its_traceback(monkeypatch, exc):
    def fail():
        raise exc

    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(fail))
    with pytest.raises(type(exc)):
        cli.main(["boom"])


def test_traceback_on_request(monkeypatch):
    def fail():
        raise Cobot7ValueError("bad")

    monkeypatch.setenv("COBOT7_TRACEBACK", "1")
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(fail))
    with pytest.raises(Cobot7ValueError):
        cli.main(["boom"])


def test_entry_points_add_subcommands(monkeypatch):
    """A package that declares a ``cobot7.commands`` entry point gets its subcommand."""
    class FakeEntryPoint:
        name = "extra"

        @staticmethod
        def load():
            def add_commands(sub):
                sub.add_parser("hello").set_defaults(func=lambda args: print("hi") or 0)
            return add_commands

    monkeypatch.setattr(cli, "entry_points", lambda group: [FakeEntryPoint()] if group == cli.ENTRY_POINT_GROUP else [])
    assert cli.main(["hello"]) == 0


def test_installed_command_lists_the_agents_subcommands():
    """The real installation: the agents package registers train, bc, bench through its entry
    point, and the library never imports it (tests/test_layers.py)."""
    out = subprocess.run([sys.executable, "-m", "cobot7_env.cli.app", "--help"], capture_output=True,
                         text=True, check=True).stdout
    for name in ("urdf", "info", "reproduce", "fmu", "cosim", "train", "bc", "bench"):
        assert name in out
