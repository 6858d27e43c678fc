"""No broken internal link or missing image in the site's sources: every relative link and image
of README.md, docs/*.md and the files the pages include resolves to a file of the checkout (or to
a page the docs build generates), and every `#anchor` to a heading of its target. The full build
(`python3 dev.py docs`, -W) checks the same of the HTML, images included."""
from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
sys.path.insert(0, str(DOCS / "_ext"))
import cobot7_docs  # noqa: E402  (docs/_ext is no package)

LINK = re.compile(r"(!?)\[(?:[^\]\[]|\[[^\]]*\])*\]\(([^)\s]+)\)")
INCLUDE = re.compile(r"^```\{include\} (\S+)", re.M)
FENCE = re.compile(r"^(`{3,}).*?^\1[ \t]*$", re.M | re.S)


def _prose(text: str) -> str:
    """The text outside code blocks (a link in a code block is code); directives' fences stay."""
    return FENCE.sub(lambda m: m[0] if m[0].startswith("```{") else "", text)


def pages() -> list[Path]:
    found = [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]
    for page in list(found):
        found += [(page.parent / inc).resolve() for inc in INCLUDE.findall(page.read_text(encoding="utf-8"))]
    return found


def slug(heading: str) -> str:
    """MyST's (and GitHub's) anchor of a heading: lower case, punctuation dropped, spaces to -."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", text))


def anchors(path: Path) -> set[str]:
    """The heading anchors of a page, those of the files it includes too."""
    text = path.read_text(encoding="utf-8")
    found = {slug(h) for h in re.findall(r"^#{1,6} (.+)$", _prose(text), re.M)}
    for inc in INCLUDE.findall(text):
        found |= anchors((path.parent / inc).resolve())
    return found


def generated() -> set[Path]:
    """What the docs build writes into docs/generated/ (cobot7_docs.generate)."""
    from cobot7_env.envs import ENV_IDS

    out = DOCS / "generated"
    files = {out / "cli.md", out / "api.md", out / "envs" / "index.md"}
    files |= {out / "envs" / f"{cobot7_docs.slug(i)}.md" for i in ENV_IDS}
    files |= {out / "media" / f"{cobot7_docs.slug(i)}.gif" for i in ENV_IDS}
    return files


def reproduce_outputs() -> set[str]:
    """The file names `cobot7 reproduce` writes, read from its figure code (f"fig4_{case}_...")."""
    from cobot7_env.motion.cases import CASES

    source = "".join((ROOT / "cobot7_env" / "experiments" / f).read_text() for f in ("reproduce.py", "figures.py"))
    patterns = set(re.findall(r'"((?:\{prefix\})?[\w{}]+\.(?:png|gif))"', source))
    return {p.replace("{prefix}", "").replace("{case}", case) for p in patterns for case in CASES}


def links() -> list[tuple[Path, int, bool, str]]:
    rows = []
    for page in pages():
        text = _prose(page.read_text(encoding="utf-8"))
        for m in LINK.finditer(text):
            target = m[2]
            if not re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                rows.append((page, text.count("\n", 0, m.start()) + 1, bool(m[1]), target))
    return rows


def test_the_pages_have_links_and_images_to_check():
    found = links()
    assert len(found) > 40 and sum(image for _, _, image, _ in found) >= 8


@pytest.mark.parametrize("page, line, image, target", links(),
                         ids=lambda v: v.relative_to(ROOT).as_posix() if isinstance(v, Path) else str(v))
def test_a_link_resolves(page, line, image, target):
    where = f"{page.relative_to(ROOT)}:{line}: {target}"
    path_part, _, anchor = target.partition("#")
    path = (page.parent / path_part).resolve() if path_part else page
    if (DOCS / "generated" / "reproduce") in path.parents:
        assert path.name in reproduce_outputs(), f"{where}: `cobot7 reproduce` writes no such file"
        return
    if DOCS / "generated" in path.parents:
        assert path in generated(), f"{where}: the docs build generates no such page"
        return
    assert path.exists(), f"{where}: no such file"
    if image:
        assert path.suffix in (".png", ".gif", ".svg", ".jpg") and path.stat().st_size > 0, where
    if anchor:
        assert anchor in anchors(path), f"{where}: {path.name} has no heading #{anchor}"


def test_the_slugs_are_myst_s():
    assert slug("The whole loop: controller FMU and SSP") == "the-whole-loop-controller-fmu-and-ssp"
    assert slug("FMI 3.0") == "fmi-30" and slug("The test suite and dev.py") == "the-test-suite-and-devpy"
