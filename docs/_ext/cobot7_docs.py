"""The site's generated pages, written into docs/generated/ (not committed) before Sphinx reads
the sources, so that nothing on them is typed twice:

- one page per env ID from its class's docstring (envs/_doc.py fills it from the code), its
  signature and its registration, with a GIF of the expert rendered by the env's own
  ``render_mode="rgb_array"`` (PyBullet's TinyRenderer, headless);
- the CLI reference from the argparse parsers (``cobot7_env.cli.app.build_parser``, the
  subcommands of other packages included);
- the API reference from the public modules' ``__all__`` (:data:`PUBLIC_MODULES`, autodoc);
- the paper's figures, made by ``cobot7 reproduce`` (its ``reproduce()``) into generated/reproduce/.

The FMU's variables are fmu/README.md's tables, which tests/export keep equal to their generator
(``cobot7_env.export.fmu_variables.variables_markdown``); the FMU page includes that file.
Run alone: ``python docs/_ext/cobot7_docs.py`` writes the pages (and the media) without Sphinx.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
OUT = DOCS / "generated"

#: The public API, in one place: the modules a user imports from. Each declares ``__all__``; the
#: API reference documents every name in it (tests/test_docs_build.py checks the built site).
PUBLIC_MODULES = (
    "cobot7_env",
    "cobot7_env.errors",
    "cobot7_env.model",
    "cobot7_env.model.robot",
    "cobot7_env.motion.cases",
    "cobot7_env.plants.base",
    "cobot7_env.plants.cameras",
    "cobot7_env.envs",
    "cobot7_env.envs.core",
    "cobot7_env.envs.expert",
    "cobot7_env.export.urdf",
    "cobot7_env.export.fmu",
    "cobot7_env.export.ssp",
    "cobot7_env.experiments.reproduce",
    "cobot7_env.experiments.cosim",
    "cobot7_env.cli",
    "cobot7_agents.loading",
    "cobot7_agents.actor",
    "cobot7_agents.onnx_export",
)

#: The expert's control mode per env ID for its animation (the modes the README's results use).
ANIMATION_CONTROL = {"cobot7/Reach-v0": "task"}
GIF_SIZE, GIF_FRAMES = (320, 240), 40


def slug(env_id: str) -> str:
    """``cobot7/TrackLine-v0`` -> ``trackline-v0`` (the page's and the GIF's name)."""
    return env_id.split("/")[-1].lower()


def _write(path: Path, text: str) -> None:
    """Write only when the text changed, so that Sphinx rereads only what changed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


# --- env pages --------------------------------------------------------------------------------


def env_page(env_id: str) -> str:
    from gymnasium.envs.registration import registry

    import cobot7_env.envs  # noqa: F401  (registers the IDs)

    spec = registry[env_id]
    module_name, class_name = spec.entry_point.split(":")
    cls = getattr(importlib.import_module(module_name), class_name)
    kwargs = ", ".join(f"{k}={v!r}" for k, v in spec.kwargs.items())
    try:  # the annotations as types, not as the strings `from __future__ import annotations` leaves
        signature = str(inspect.signature(cls, eval_str=True))
    except (NameError, TypeError):
        signature = str(inspect.signature(cls))
    doc = inspect.cleandoc(cls.__doc__ or "")
    lines = [
        f"# {env_id}",
        "",
        f"![{env_id}: the expert, rendered by the env](../media/{slug(env_id)}.gif)",
        "",
        "| | |",
        "|---|---|",
        f"| make | `gym.make(\"{env_id}\")` |",
        f"| entry point | `{spec.entry_point}`{f' ({kwargs})' if kwargs else ''} |",
        f"| max_episode_steps | {spec.max_episode_steps} |",
        (f"| animation | the expert (`cobot7_env.Expert`), `control=\"{ANIMATION_CONTROL.get(env_id, 'residual')}\"`, "
         f"seed 0, every {max(1, spec.max_episode_steps // GIF_FRAMES)}th step |"),
        "",
        "```{py:class} " + f"{module_name}.{class_name}{signature}",
        ":no-index:" if env_id != _first_id_of(spec.entry_point) else ":canonical: " + f"{module_name}.{class_name}",
        "",
        f"The class behind the ID; `gym.make(\"{env_id}\", **arguments)` passes the arguments below.",
        "```",
        "",
        doc,
        "",
    ]
    return "\n".join(lines)


def _first_id_of(entry_point: str) -> str:
    from cobot7_env.envs import _SPECS, ENV_IDS

    return next(i for i in ENV_IDS if _SPECS[i][0] == entry_point)


def env_index() -> str:
    from cobot7_env.envs import ENV_IDS

    pages = "\n".join(slug(i) for i in ENV_IDS)
    return f"# The env pages\n\n```{{toctree}}\n:maxdepth: 1\n\n{pages}\n```\n"


def render_gif(env_id: str, path: Path, frames: int = GIF_FRAMES, size=GIF_SIZE) -> Path:
    """The expert's episode on ``env_id``, ``frames`` frames of its rgb_array render, as a GIF."""
    import gymnasium as gym
    from PIL import Image

    import cobot7_env

    env = gym.make(env_id, control=ANIMATION_CONTROL.get(env_id, "residual"), render_mode="rgb_array",
                   width=size[0], height=size[1])
    try:
        expert = cobot7_env.Expert(env)
        obs, _ = env.reset(seed=0)
        every = max(1, env.spec.max_episode_steps // frames)
        images = [Image.fromarray(env.render())]
        for step in range(1, env.spec.max_episode_steps + 1):
            obs, _, terminated, truncated, _ = env.step(expert.predict(obs)[0])
            if step % every == 0:
                images.append(Image.fromarray(env.render()))
            if terminated or truncated:
                break
    finally:
        env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, save_all=True, append_images=images[1:], duration=100, loop=0, optimize=True)
    return path


# --- CLI reference ------------------------------------------------------------------------------


def _subparsers(parser):
    import argparse

    for action in parser._actions:  # argparse keeps its subparsers here only
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def cli_page() -> str:
    from cobot7_env.cli.app import build_parser

    os.environ["COLUMNS"] = "100"  # argparse wraps --help at the terminal's width
    parser = build_parser()
    lines = ["# CLI reference", "",
             ("Every `cobot7` subcommand's `--help`, generated from its parser. An error of the user's "
              "(bad value, path, missing extra) prints one line `cobot7 <cmd>: error: ...` and exits 2: "
              "see [Troubleshooting](../troubleshooting.md)."), "",
             "```text", parser.format_help().rstrip(), "```", ""]

    def walk(prefix: str, sub) -> None:
        for name, child in sub.items():
            lines.extend([f"{'#' * min(prefix.count(' ') + 2, 4)} `{prefix} {name}`", "",
                          "```text", child.format_help().rstrip(), "```", ""])
            walk(f"{prefix} {name}", _subparsers(child))

    walk("cobot7", _subparsers(parser))
    return "\n".join(lines)


# --- API reference ------------------------------------------------------------------------------


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return "function"
    return "data"


def _homes() -> dict[int, str]:
    """Where each public object gets its full entry: the public module that defines it, else the
    first one (in :data:`PUBLIC_MODULES`' order) that exports it. Its other exports get a short
    entry pointing there, so that no object is described twice."""
    homes: dict[int, str] = {}
    for module in PUBLIC_MODULES:
        for name in importlib.import_module(module).__all__:
            obj = getattr(importlib.import_module(module), name)
            if inspect.ismodule(obj) or isinstance(obj, (str, int, float, tuple, frozenset, dict, Path)):
                continue  # values, not objects with an identity of their own
            home = getattr(obj, "__module__", None)
            homes[id(obj)] = home if home in PUBLIC_MODULES and name in vars(importlib.import_module(home)).get(
                "__all__", ()) else homes.get(id(obj), module)
    return homes


def _entry(module: str, name: str, obj, homes: dict[int, str]) -> str:
    kind, home = _kind(obj), homes.get(id(obj), module)
    if home != module:
        role = {"exception": "exc", "class": "class", "function": "func"}.get(kind, "data")
        # no-index: one target per object, so that a docstring's short reference stays unambiguous
        return f".. py:{kind}:: {name}\n   :no-index:\n\n   The same as :{role}:`{home}.{name}`.\n"
    if inspect.ismodule(obj):
        return f".. py:data:: {name}\n\n   The module ``{obj.__name__}``.\n"
    extra = "\n   :members:" if kind == "class" else ""
    return f".. auto{kind}:: {module}::{name}{extra}\n"


def api_page() -> str:
    lines = ["# API reference", "",
             ("The public modules and every name in their `__all__`, from their docstrings. The env classes "
              "have their own pages (the docstrings there are the envs' documentation)."), ""]
    homes = _homes()
    for module in PUBLIC_MODULES:
        mod = importlib.import_module(module)
        # autodoc writes reStructuredText (and the docstrings are reST): one eval-rst block per module
        lines += [f"## `{module}`", "", "```{eval-rst}", f".. automodule:: {module}", "   :no-members:", ""]
        lines += [_entry(module, name, getattr(mod, name), homes) for name in mod.__all__]
        lines += ["```", ""]
    return "\n".join(lines)


def _md_table_to_rst(lines: list[str]) -> list[str]:
    """A docstring's Markdown tables (the env package's ID table) as reST list-tables."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        if lines[i].lstrip().startswith("|") and i + 1 < len(lines) and set(lines[i + 1].strip()) <= set("|-: "):
            rows = []
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                if not set(lines[i].strip()) <= set("|-: "):
                    cells = [c.strip() for c in lines[i].strip().strip("|").split("|")]
                    rows.append([re.sub(r"(?<!`)`([^`]+)`(?!`)", r"``\1``", c) for c in cells])
                i += 1
            out += [".. list-table::", "   :header-rows: 1", ""]
            for row in rows:
                out += [f"   {'*' if j == 0 else ' '} - {cell}" for j, cell in enumerate(row)]
            out.append("")
        else:
            out.append(lines[i])
            i += 1
    return out


def _on_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    # A value without a doc comment of its own gets its type's docstring (dict's, ndarray's): drop it.
    if what in ("data", "attribute") and not inspect.isclass(obj):
        own = (inspect.getdoc(type(obj)) or "").strip()
        if own and own.splitlines()[0].strip() in "\n".join(lines[:5]):
            lines[:] = []
    lines[:] = _md_table_to_rst(lines)


# --- the whole set ------------------------------------------------------------------------------


def generate(media: bool = True, out: Path = OUT) -> None:
    from cobot7_env.envs import ENV_IDS

    for env_id in ENV_IDS:
        _write(out / "envs" / f"{slug(env_id)}.md", env_page(env_id))
    _write(out / "envs" / "index.md", env_index())
    _write(out / "cli.md", cli_page())
    _write(out / "api.md", api_page())
    if media:
        from cobot7_env.experiments.reproduce import reproduce

        for env_id in ENV_IDS:
            render_gif(env_id, out / "media" / f"{slug(env_id)}.gif")
        reproduce(out / "reproduce", figures=True, log=lambda *_: None)  # the build's log is Sphinx's


def _on_builder_inited(app) -> None:
    generate(media=app.config.cobot7_media, out=Path(app.srcdir) / "generated")


def setup(app):
    app.add_config_value("cobot7_media", True, "env")
    app.connect("builder-inited", _on_builder_inited)
    app.connect("autodoc-process-docstring", _on_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


if __name__ == "__main__":
    generate(media=os.environ.get("COBOT7_DOCS_MEDIA", "1") != "0")
    print(f"wrote {OUT}")
