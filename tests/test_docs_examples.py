"""The docs' examples run: every Python block of README.md and docs/*.md, and every `cobot7 ...`
line of their shell blocks with the arguments shown, in order, page by page, in a temporary
folder; a `text` block right after an example is its printed output, checked.

A block says how it runs in a comment line of its own (the reader sees it):

- ``# slow: ...`` (training, sweeps, the whole reproduction): only under ``pytest -m docs_slow
  tests/test_docs_examples.py``, which runs each page's blocks, these included;
- ``# not run here: ...`` (installs, ``dev.py`` itself): never;
- ``# synopsis: ...`` (a command's usage, ``[--option]`` and ``a|b`` in it): never.

A shell line that is not a ``cobot7`` command must be in a block marked so."""
from __future__ import annotations

import contextlib
import io
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^(?P<fence>`{3,})(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=fence)[ \t]*$", re.M | re.S)
PYTHON, SHELL = {"python", "py", "pycon"}, {"bash", "sh", "shell", "console"}
MARKERS = ("slow", "not run here", "synopsis")


@dataclass
class Block:
    page: str
    line: int
    lang: str
    body: str
    marker: str | None
    output: str | None = None

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def _marker(body: str) -> str | None:
    for line in body.splitlines():
        m = re.match(r"#\s*(slow|not run here|synopsis)\s*:", line.strip())
        if m:
            return m[1]
    return None


def blocks(path: Path, root: Path = ROOT) -> list[Block]:
    """The page's examples in order, each with the output block that follows it, if any."""
    text = path.read_text(encoding="utf-8")
    found: list[Block] = []
    last_end, last = -1, None
    for m in FENCE.finditer(text):
        lang = m["info"].strip().split(" ")[0].lower()
        line = text.count("\n", 0, m.start()) + 1
        if lang == "text" and last is not None and not text[last_end:m.start()].strip():
            last.output = m["body"]
            last = None
        elif lang in PYTHON | SHELL:
            last = Block(path.relative_to(root).as_posix(), line, "python" if lang in PYTHON else "shell",
                         m["body"], _marker(m["body"]))
            found.append(last)
        else:
            last = None
        last_end = m.end()
    return found


def shell_commands(block: Block) -> list[list[str]]:
    """The block's commands, continuation lines joined and comments dropped."""
    joined = re.sub(r"\\\n", " ", block.body)
    return [words for line in joined.splitlines() if (words := shlex.split(line, comments=True))]


def _run_shell(block: Block) -> str:
    from cobot7_env.cli.app import main

    out = io.StringIO()
    for words in shell_commands(block):
        assert words[0] == "cobot7", (
            f"{block.where}: `{' '.join(words)}` is not a cobot7 command: mark its block "
            f"`# not run here: ...` (or `# slow: ...`, `# synopsis: ...`)")
        with contextlib.redirect_stdout(out):
            try:
                status = main(words[1:])
            except SystemExit as exc:  # argparse's refusals and --help
                status = exc.code
        assert status in (0, None), f"{block.where}: `{' '.join(words)}` exited {status}"
    return out.getvalue()


def _run_python(block: Block, namespace: dict) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block.body, block.where, "exec"), namespace)
    return out.getvalue()


def _same_output(printed: str, expected: str) -> bool:
    lines = lambda s: [line.rstrip() for line in s.strip().splitlines()]  # noqa: E731
    return lines(printed) == lines(expected)


def run_page(path: Path, tmp_path: Path, monkeypatch, slow: bool) -> int:
    """Run the page's examples in order in ``tmp_path`` (one namespace for its Python blocks);
    the number run."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "agents").symlink_to(ROOT / "agents")  # the grids and configs the commands name
    namespace: dict = {"__name__": "__docs__"}
    ran = 0
    for block in blocks(path):
        if block.marker in ("not run here", "synopsis") or (block.marker == "slow" and not slow):
            continue
        printed = _run_python(block, namespace) if block.lang == "python" else _run_shell(block)
        if block.output is not None:
            assert _same_output(printed, block.output), f"{block.where} printed\n{printed}\nnot\n{block.output}"
        ran += 1
    return ran


RUNNABLE = [p for p in PAGES if any(b.marker is None for b in blocks(p))]
SLOW = [p for p in PAGES if any(b.marker == "slow" for b in blocks(p))]


@pytest.mark.parametrize("page", RUNNABLE, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_examples_of_a_page_run_and_print_what_it_shows(page, tmp_path, monkeypatch):
    assert run_page(page, tmp_path, monkeypatch, slow=False) > 0


@pytest.mark.docs_slow
@pytest.mark.parametrize("page", SLOW, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_the_slow_examples_of_a_page_run(page, tmp_path, monkeypatch, request):
    if "docs_slow" not in (request.config.option.markexpr or "") or "not docs_slow" in request.config.option.markexpr:
        pytest.skip("a slow docs example: pytest -m docs_slow tests/test_docs_examples.py")
    assert run_page(page, tmp_path, monkeypatch, slow=True) > 0


def test_the_pages_have_examples_and_every_shell_line_is_cobot7_or_marked():
    every = [b for p in PAGES for b in blocks(p)]
    assert len([b for b in every if b.marker is None and b.lang == "python"]) >= 5
    assert {"slow", "not run here"} <= {b.marker for b in every}
    for block in every:
        if block.lang == "shell" and block.marker is None:
            for words in shell_commands(block):
                assert words[0] == "cobot7", f"{block.where}: unmarked `{' '.join(words)}`"
        if block.marker in (None, "slow") and block.lang == "shell":
            assert not re.search(r"\[--|\w\|\w", block.body), f"{block.where}: a synopsis; mark it `# synopsis:`"


def test_the_block_parser_pairs_outputs_and_reads_markers(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("```python\nprint(1)\n```\n\n```text\n1\n```\n\n```bash\n# slow: trains\ncobot7 train \\\n"
                    "  --steps 5  # five\n```\nprose\n\n```text\nnot an output\n```\n", encoding="utf-8")
    first, second = blocks(page, root=tmp_path)
    assert (first.lang, first.output, first.marker) == ("python", "1\n", None)
    assert (second.lang, second.output, second.marker) == ("shell", None, "slow")
    assert shell_commands(second) == [["cobot7", "train", "--steps", "5"]]
    assert _same_output("1  \n\n", "1\n") and not _same_output("1\n2\n", "1\n")


def test_every_cobot7_line_even_a_slow_one_parses_with_the_real_parser():
    """A slow block runs only under its marker; its arguments are checked here every time."""
    from cobot7_env.cli.app import build_parser

    parser, checked = build_parser(), 0
    for block in (b for p in PAGES for b in blocks(p) if b.lang == "shell" and b.marker in (None, "slow")):
        for words in shell_commands(block):
            if words[0] == "cobot7":
                try:
                    parser.parse_args(words[1:])
                except SystemExit as exc:
                    pytest.fail(f"{block.where}: `{' '.join(words)}` does not parse (exit {exc.code})")
                checked += 1
    assert checked >= 8
