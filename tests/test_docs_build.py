"""The site builds and its API reference is whole: a quick Sphinx read of a copy of docs/ (the
dummy builder, warnings as errors, no media: the GIFs, the reproduction and the image check are
the full build's, `python3 dev.py docs`) documents every name of every public module's
``__all__``; each public module declares one; `dev.py docs` runs sphinx-build as documented."""
from __future__ import annotations

import importlib
import importlib.util
import pickle
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import cobot7_docs  # noqa: E402  (docs/_ext is no package)

# Sphinx 9 and MyST 5 warn about each other's deprecations (theirs to settle, not this project's).
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::PendingDeprecationWarning")

#: what the pages include from outside docs/ (the {include} directives)
INCLUDED = ("fmu/README.md", "CHANGELOG.md", "BENCHMARKS.md", "CONTRIBUTING.md")


def _dev():
    spec = importlib.util.spec_from_file_location("dev", ROOT / "dev.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def quick_build(tmp_path_factory):
    """docs/ and what it includes, copied without its generated pages and read by Sphinx's dummy
    builder with -W: the doctrees of the whole site."""
    sphinx_build = pytest.importorskip("sphinx.cmd.build")
    work = tmp_path_factory.mktemp("docs")
    shutil.copytree(ROOT / "docs", work / "docs", ignore=shutil.ignore_patterns("generated", "__pycache__"))
    for name in INCLUDED:
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, work / name)
    mp = pytest.MonkeyPatch()
    mp.setenv("COBOT7_DOCS_MEDIA", "0")
    try:
        status = sphinx_build.build_main(["-W", "--keep-going", "-q", "-b", "dummy", "-d", str(work / "doctrees"),
                                          str(work / "docs"), str(work / "out")])
    finally:
        mp.undo()
    assert status == 0, "sphinx-build -W -b dummy failed: see its warnings above"
    return work


def _described(doctree) -> set[str]:
    from sphinx import addnodes

    return {f"{sig['module']}.{sig['fullname']}" for sig in doctree.findall(addnodes.desc_signature)
            if sig.get("module") and sig.get("fullname")}


def test_every_public_module_declares_all_and_every_name_exists():
    assert len(cobot7_docs.PUBLIC_MODULES) == len(set(cobot7_docs.PUBLIC_MODULES)) >= 10
    for module in cobot7_docs.PUBLIC_MODULES:
        mod = importlib.import_module(module)
        names = getattr(mod, "__all__", None)
        assert names, f"{module} declares no __all__"
        assert len(names) == len(set(names)), module
        missing = [n for n in names if not hasattr(mod, n)]
        assert not missing, f"{module}.__all__ names what it lacks: {missing}"


@pytest.mark.slow  # a Sphinx build of docs/ (about 9 s): out of the fast lane
def test_the_api_reference_documents_every_public_name(quick_build):
    doctree = pickle.loads((quick_build / "doctrees" / "generated" / "api.doctree").read_bytes())
    described = _described(doctree)
    expected = {f"{m}.{n}" for m in cobot7_docs.PUBLIC_MODULES for n in importlib.import_module(m).__all__}
    assert not expected - described, f"not in the API reference: {sorted(expected - described)}"
    # and the methods of the classes come along (autodoc's :members:)
    assert {"cobot7_env.model.robot.Robot.fk", "cobot7_env.envs.expert.Expert.predict"} <= described


@pytest.mark.slow  # a Sphinx build of docs/ (about 9 s): out of the fast lane
def test_each_env_id_has_its_generated_page(quick_build):
    from cobot7_env.envs import ENV_IDS

    for env_id in ENV_IDS:
        doctree = pickle.loads((quick_build / "doctrees" / "generated" / "envs" / f"{cobot7_docs.slug(env_id)}.doctree")
                               .read_bytes())
        text = doctree.astext()
        assert env_id in text and "Action Space" in text and "Version History" in text, env_id
        from sphinx import addnodes

        signatures = [sig.astext() for sig in doctree.findall(addnodes.desc_signature)]
        assert any(s.startswith("class cobot7_env.envs.") and "control" in s for s in signatures), signatures


@pytest.mark.slow  # a Sphinx build of docs/ (about 9 s): out of the fast lane
def test_the_cli_reference_has_every_subcommand(quick_build):
    from cobot7_env.cli.app import build_parser

    text = pickle.loads((quick_build / "doctrees" / "generated" / "cli.doctree").read_bytes()).astext()
    for name in cobot7_docs._subparsers(build_parser()):
        assert f"usage: cobot7 {name}" in text, name
    assert "usage: cobot7 fmu build" in text and "usage: cobot7 fmu ssp" in text


def test_dev_py_docs_runs_sphinx_with_warnings_as_errors_into_an_uncommitted_folder():
    dev = _dev()
    args = dev.sphinx_args(["--test", "-j", "2"])
    assert args[:5] == ["-W", "--keep-going", "-q", "-b", "html"] and args[-2:] == ["-j", "2"]
    out = Path(args[6])
    assert args[5] == "docs" and out == ROOT / "build" / "docs"
    assert "build/" in (ROOT / ".gitignore").read_text().splitlines()
    assert "docs/generated/" in (ROOT / ".gitignore").read_text().splitlines()
