"""The ``cobot7`` command's one error rule, and subcommands registered by entry points."""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys

import pytest

from cobot7_env.cli import app as cli
from cobot7_env.errors import Cobot7ValueError, IKError, MissingExtraError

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


# --- --help shows every default (issue 12) ------------------------------------------------------

def _subparsers(parser: argparse.ArgumentParser, prefix: str = "cobot7"):
    """(command, parser) of every parser below ``parser``, nested ones too (``fmu build``)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield f"{prefix} {name}", sub
                yield from _subparsers(sub, f"{prefix} {name}")


def test_every_help_shows_every_default():
    """Every option with a default (not None, not a flag's False) prints it in --help, in every
    subcommand made with cli.Parser's formatter (all of the package's own; those of other packages
    unless they name their own formatter); an option of the package's own commands whose default
    is None says in its help what happens then."""
    own = {"urdf", "info", "reproduce", "fmu", "cosim"}
    commands = list(_subparsers(BUILD_PARSER()))
    assert {c.split()[1] for c, _ in commands} >= own | {"train", "bc", "bench"}
    for command, parser in commands:
        if command.split()[1] in own:
            assert parser.formatter_class is cli.HelpFormatter, command
        elif parser.formatter_class is not cli.HelpFormatter:
            continue  # the package's own choice
        text = " ".join(parser.format_help().split())
        for action in parser._actions:
            if not action.option_strings or action.required or isinstance(action, argparse._HelpAction):
                continue
            if cli._shows_default(action):
                assert f"default: {action.default}" in text, (command, action.dest)
            elif command.split()[1] in own and not isinstance(action.default, bool):
                assert "default" in (action.help or ""), (command, action.dest)


def test_the_formatter_adds_no_noise():
    parser = cli.Parser(prog="x")
    parser.add_argument("--a", default=3, help="a number")
    parser.add_argument("--b", help="a path (default: the config's)")
    parser.add_argument("--c", action="store_true", help="a flag")
    parser.add_argument("--d", default="runs")
    text = " ".join(parser.format_help().split())
    assert "a number (default: 3)" in text and "(default: None)" not in text
    assert "(default: False)" not in text and "--d D default: runs" in text


# --- a missing extra is one line naming the pip command (issue 12, item 2) -------------------

def _raises(exc):
    def fail():
        raise exc
    return fail


def test_a_missing_optional_module_is_one_line_naming_its_extra(monkeypatch, capsys):
    monkeypatch.delenv("COBOT7_TRACEBACK", raising=False)
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(
        _raises(ModuleNotFoundError("No module named 'yaml'", name="yaml"))))
    assert cli.main(["boom"]) == 2
    assert capsys.readouterr().err == ("cobot7 boom: error: needs the rl extra (yaml is not "
                                       "installed): pip install 'cobot7-env[rl]'\n")
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(
        _raises(ModuleNotFoundError("No module named 'rl_zoo3.utils'", name="rl_zoo3.utils"))))
    assert cli.main(["boom"]) == 2
    assert capsys.readouterr().err.endswith("needs the zoo extra (rl_zoo3 is not installed): "
                                            "pip install 'cobot7-env[zoo]'\n")


def test_a_missing_core_module_is_a_bug_with_its_traceback(monkeypatch):
    """numpy (a core dependency) missing is a broken install, not a missing extra."""
    monkeypatch.setattr(cli, "build_parser", lambda: _parser_with(
        _raises(ModuleNotFoundError("No module named 'numpy'", name="numpy"))))
    with pytest.raises(ModuleNotFoundError):
        cli.main(["boom"])


def test_require_imports_or_names_the_extra(tmp_path, monkeypatch):
    from cobot7_env import errors

    assert errors.require("json") is __import__("json")
    with pytest.raises(MissingExtraError, match=r"^needs the rl extra \(no_such_mod is not "
                       r"installed\): pip install 'cobot7-env\[rl\]'$") as info:
        errors.require("no_such_mod", "rl")
    assert isinstance(info.value, ImportError) and info.value.name == "no_such_mod"
    # a module that is there but imports a missing optional one: that one's extra
    (tmp_path / "uses_pinocchio.py").write_text("import pinocchio_missing_here\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(errors.OPTIONAL_MODULES, "pinocchio_missing_here", "bench")
    with pytest.raises(MissingExtraError, match=r"needs the bench extra \(pinocchio_missing_here"):
        errors.require("uses_pinocchio", "rl")
    # a missing module that no extra installs propagates as it is (a broken install)
    (tmp_path / "uses_nothing.py").write_text("import no_such_core_module\n")
    with pytest.raises(ModuleNotFoundError) as plain:
        errors.require("uses_nothing", "rl")
    assert not isinstance(plain.value, MissingExtraError)


def test_the_optional_modules_are_the_extras_of_pyproject():
    """errors.OPTIONAL_MODULES names only extras pyproject declares, and every distribution of
    the rl, zoo and bench extras has its import name there."""
    from pathlib import Path

    from cobot7_env.errors import OPTIONAL_MODULES
    from cobot7_env.model import tomllib

    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    extras = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]
    assert set(OPTIONAL_MODULES.values()) <= set(extras)
    import_name = {"pyyaml": "yaml", "pin": "pinocchio"}
    for extra in ("rl", "zoo", "bench"):
        for req in extras.get(extra, []):
            dist = re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0].lower()
            if dist in ("cobot7-env", "requests"):  # the rl extra itself; a general library
                continue
            module = import_name.get(dist, dist.replace("-", "_"))
            assert OPTIONAL_MODULES.get(module) == extra, (extra, req)


HIDE = """
import sys
from cobot7_env.errors import OPTIONAL_MODULES
class Blocker:  # as if the extras were not installed
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in OPTIONAL_MODULES:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Blocker())
from cobot7_env.cli import main
"""


def _run_hidden(code: str, cwd) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "COBOT7_TRACEBACK"}
    return subprocess.run([sys.executable, "-c", HIDE + code], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=120)


def test_train_without_the_rl_extra_is_one_line(tmp_path):
    """The real `cobot7 train` with the rl extra's modules hidden: one line, exit 2 (the agents'
    own code imports yaml; the CLI maps it)."""
    proc = _run_hidden("sys.exit(main(['train', '--algo', 'ppo', '--env', 'cobot7/TrackLine-v0', "
                       "'--steps', '10']))", tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == ("cobot7 train: error: needs the rl extra (yaml is not installed): "
                           "pip install 'cobot7-env[rl]'\n")


def test_the_packages_own_commands_need_no_extra(tmp_path):
    """urdf, info and --help (which lists the agents' commands) with every optional module hidden."""
    proc = _run_hidden("main(['urdf', '--out', 'x.urdf']); main(['info'])\n"
                       "try:\n    main(['--help'])\nexcept SystemExit as e:\n    sys.exit(e.code)",
                       tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "wrote x.urdf" in proc.stdout and "train" in proc.stdout and (tmp_path / "x.urdf").is_file()
