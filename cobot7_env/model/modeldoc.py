"""``docs/model.md``'s tables, generated from the model file (``data/cobot7.toml``).

The model file is the one home of every number and of its source, which its comments give. Each
block of ``docs/model.md`` between ``<!-- model-file: TABLE ... -->`` and ``<!-- end model-file -->``
renders those tables of the file in its own order: each comment as a paragraph (the source of the
keys below it) and each run of keys as a table of key, value and unit; the ``[[link]]`` tables as
one table, a row per link. The prose around the blocks is written by hand.

``python -m cobot7_env.model.modeldoc --write`` rewrites the blocks; ``--check`` (and
``tests/model/test_modeldoc.py``) fails where the committed file differs.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

from ..errors import ModelError
from . import loading
from .modelfile import RANGES
from .params import DATA_FILE

DOC_FILE = Path(__file__).resolve().parents[2] / "docs" / "model.md"
_BLOCK = re.compile(r"(<!-- model-file: ([\w. ]+?) -->\n)(.*?)(<!-- end model-file -->)", re.S)

#: units of the entries that modelfile.RANGES does not hold (the controller and the cases)
_UNITS = {
    "name": "-",
    "version": "-",
    "base": "-",
    "link.inertia_paper": "kg m^2",
    "control.kp": "1/s^2",
    "control.kd": "1/s",
    "control.dt": "s",
    "clik.K": "1/s",
    "clik.alpha": "- (gain of the eq. (16) gradient)",
    "clik.dls_threshold": "- (manipulability)",
    "clik.dls_lambda_max": "- (damping factor)",
    "cases.A": "m",
    "cases.B": "m",
    "cases.duration_s": "s",
    "cases.start_seed_deg": "deg",
}


def units() -> dict[str, str]:
    """File entry (``table.key``; ``cases.key`` for every case) -> unit: the robot's from
    :data:`~cobot7_env.model.modelfile.RANGES` (degrees where the key says ``_deg``)."""
    out = dict(_UNITS)
    for row in RANGES:
        entry = re.sub(r"\[[ik]\]", "", row.entry.split(" ")[0])
        if " - " not in row.entry:  # not a derived check
            out.setdefault(entry, "deg" if entry.endswith("_deg") else row.unit)
    return out


def _value(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(map(_value, v)) + "]"
    return f'"{v}"' if isinstance(v, str) else repr(v)


def _prose(lines: list[str]) -> list[str]:
    """A comment block as paragraphs (an empty comment line breaks one), links to this page's own
    sections made relative."""
    text = "\n".join(lines).strip("\n -")
    return [_own_links(" ".join(p.split())) for p in text.split("\n\n") if p.strip()]


def _own_links(text: str) -> str:
    """``docs/model.md#robot`` (how the code cites this page) as a link to the section."""
    return re.sub(r"docs/model\.md#([\w-]+)", r"[\1](#\1)", text)


def _sections(text: str) -> dict[str, list]:
    """Table name ('' for the top level, 'link' for every [[link]]) -> its items in file order:
    ``("text", lines)``, ``("keys", [(key, trailing comment)])`` or ``("link", [(key, comment)])``
    (one per [[link]]). A comment block that only blank lines part from the next header is that
    table's."""
    sections: dict[str, list] = {"": []}
    current = ""
    block: list[str] = []
    floating: list[tuple[str, list]] = []

    def flush_block():
        if block:
            floating.append(("text", block[:]))
            block.clear()

    for raw in text.splitlines():
        line = raw.strip()
        if line.startswith("#"):
            block.append(line[1:].strip() if len(line) > 1 else "")
        elif not line:
            flush_block()
        elif line.startswith("["):
            flush_block()
            name = line.strip("[]").strip()
            current = name
            items = sections.setdefault(name, [])
            items.extend(floating)
            floating.clear()
            if line.startswith("[["):
                items.append(("link", []))
        else:
            flush_block()
            items = sections[current]
            items.extend(floating)
            floating.clear()
            key, _, rest = line.partition("=")
            comment = rest.split("#", 1)[1].strip() if "#" in rest else ""
            if items and items[-1][0] in ("keys", "link"):  # the run of keys goes on
                items[-1][1].append((key.strip(), comment))
            else:
                items.append(("keys", [(key.strip(), comment)]))
    flush_block()
    sections[current].extend(floating)
    return sections


def _lookup(raw: dict, table: str, key: str) -> Any:
    node: Any = raw
    for part in [p for p in table.split(".") if p] + [key]:
        node = node[part]
    return node


def render(names: list[str], path: str | Path = DATA_FILE) -> str:
    """The Markdown of the model file's tables ``names`` ('file' for its top-level keys; 'cases'
    for every ``[cases.*]``)."""
    text = Path(path).read_text(encoding="utf-8")
    # the values through the one reader (a base's included), the comments from this file's text
    raw, sections, unit = loading.read(path), _sections(text), units()
    out: list[str] = []
    for name in names:
        tables = [t for t in sections if t == ("" if name == "file" else name) or t.startswith(name + ".")]
        if not tables:
            raise ModelError(f"docs/model.md names table {name!r}, which the model file lacks")
        for table in tables:
            out.append(
                f"`[{table}]`"
                if table and table != "link"
                else "`[[link]]`, links 1 to 7"
                if table
                else "Top-level keys"
            )
            out.append("")
            links = [keys for kind, keys in sections[table] if kind == "link"]
            for kind, items in sections[table]:
                if kind == "text":
                    out += [p for para in _prose(items) for p in (para, "")]
                elif kind == "keys":
                    out += _key_table(raw, table, items, unit) + [""]
            if links:
                out += _link_table(raw, links, unit) + [""]
    return "\n".join(out)


def _unit(unit: dict, table: str, key: str) -> str:
    entry = f"{table.split('.')[0]}.{key}" if table else key
    if entry not in unit:
        raise ModelError(f"model file entry {entry!r} has no unit (cobot7_env.model.modeldoc._UNITS)")
    return unit[entry]


def _key_table(raw: dict, table: str, items: list, unit: dict) -> list[str]:
    rows = ["| key | value | unit | note |", "|---|---|---|---|"]
    for key, note in items:
        rows.append(
            f"| `{key}` | {_value(_lookup(raw, table, key))} | {_unit(unit, table, key)} | {_own_links(note)} |"
        )
    return rows


def _link_table(raw: dict, links: list, unit: dict) -> list[str]:
    keys = list(dict.fromkeys(k for items in links for k, _ in items))
    head = "| link | " + " | ".join(f"`{k}` ({_unit(unit, 'link', k)})" for k in keys) + " | note |"
    rows = [head, "|---" * (len(keys) + 2) + "|"]
    for i, items in enumerate(links):
        notes = _own_links("; ".join(f"{k}: {c}" for k, c in items if c))
        rows.append(
            f"| {i + 1} | "
            + " | ".join(_value(raw["link"][i][k]) if k in raw["link"][i] else "" for k in keys)
            + f" | {notes} |"
        )
    return rows


def update(doc: str, path: str | Path = DATA_FILE) -> str:
    """``doc`` with every model-file block regenerated."""
    return _BLOCK.sub(lambda m: m[1] + render(m[2].split(), path) + "\n" + m[4], doc)


def blocks(doc: str) -> list[str]:
    """The table names of ``doc``'s blocks, in order."""
    return [name for m in _BLOCK.finditer(doc) for name in m[2].split()]


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    doc = DOC_FILE.read_text(encoding="utf-8")
    new = update(doc)
    if args == ["--write"]:
        DOC_FILE.write_text(new, encoding="utf-8")
        return 0
    if args == ["--check"]:
        print(f"{DOC_FILE}: {'up to date' if new == doc else 'differs from the model file; run --write'}")
        return 0 if new == doc else 1
    print("usage: python -m cobot7_env.model.modeldoc --write | --check", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
