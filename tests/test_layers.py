"""The package's architecture as a test: imports go down the layers only, with no circle.

Every ``import`` in ``cobot7_env`` (module level and inside functions alike) is read from the
source with ``ast``; a module's layer is its folder. The order is the one the package docstring
and the README give (checked here), and importing a layer in a fresh interpreter loads nothing
above it (checked in subprocesses).
"""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "cobot7_env"
#: folder -> rank; a module may import its own folder or a lower rank. Below 1: shared helpers
#: (atomic writes raise the hierarchy's path errors).
LAYERS = {"errors": 0, "atomic": 0.5, "_version": 0, "_c7": 0, "model": 1, "motion": 2, "export": 3,
          "plants": 4, "tasks": 5, "envs": 6, "experiments": 7, "cli": 8}
#: the numbered layers (rank >= 1), as the package docstring and the README's layout number them
NUMBERED = {name: rank for name, rank in LAYERS.items() if rank >= 1}
#: what a control engineer does not pay for when importing the math and export layers
RL_STACK = ("gymnasium", "pybullet", "mujoco", "fmpy", "torch", "stable_baselines3")
#: third-party imports the math layers may use: "math never imports a simulator"
PURE = {"model": {"numpy", "tomllib", "tomli"}, "motion": {"numpy"}}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Absolute names of what ``path`` imports (relative imports resolved)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            subs = {f"{mod}.{alias.name}" for alias in node.names}
            submodules = subs & SUBMODULES
            found.update(submodules)
            if submodules != subs:  # names defined in mod itself
                found.add(mod)
    return found


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}
SUBMODULES = set(MODULES) | {"cobot7_env._c7"}  # the compiled core
GRAPH = {m: {i for i in imports_of(p) if i in MODULES and i != m} for m, p in MODULES.items()}


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None  # None: the package's __init__ (public face)


def test_every_folder_has_a_layer():
    folders = {layer(m) for m in MODULES} - {None}
    assert folders <= set(LAYERS), f"modules outside the known layers: {folders - set(LAYERS)}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer(m) is not None))
def test_imports_go_down_the_layers(module):
    mine = layer(module)
    for target in GRAPH[module]:
        theirs = layer(target)
        if theirs is None or theirs == mine:
            continue
        assert LAYERS[theirs] < LAYERS[mine], f"{module} ({mine}) imports {target} ({theirs}): upward"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer(m) in PURE))
def test_math_never_imports_a_simulator(module):
    third_party = {i.split(".")[0] for i in imports_of(MODULES[module])} - {"cobot7_env"}
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    extra = third_party - stdlib - PURE[layer(module)]
    assert not extra, f"{module} imports {extra}"


def test_nothing_inside_imports_the_public_face():
    """``cobot7_env/__init__.py`` reaches every layer (``Expert`` lazily); a module importing names
    from it would close a circle through it."""
    for module, path in MODULES.items():
        if layer(module) is not None:
            assert "cobot7_env" not in imports_of(path), f"{module} imports from cobot7_env itself"


def test_no_circles():
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(GRAPH[m]):
            if state.get(t) == 1:
                pytest.fail("import circle: " + " -> ".join(path[path.index(t):] + [t]))
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(MODULES):
        if m not in state:
            visit(m, [m])


def test_the_library_never_imports_the_agents():
    for module, path in MODULES.items():
        bad = {i for i in imports_of(path) if i.split(".")[0] in ("agents", "cobot7_agents")}
        assert not bad, f"{module} imports {bad}"


def test_the_wheel_lists_every_package():
    """pyproject lists the packages explicitly (for the package-dir mappings: the agents, and the
    FMU's C sources as the data package ``cobot7_env._fmu``): none missed."""
    from cobot7_env.model import tomllib

    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = {module_name(p.parent / "__init__.py") for p in PACKAGE.rglob("__init__.py")}
    assert found | {"cobot7_agents", "cobot7_env._fmu"} == set(setuptools["packages"])
    assert setuptools["package-dir"] == {"cobot7_agents": "agents", "cobot7_env._fmu": "fmu"}


def test_one_version():
    """pyproject.toml holds no version of its own: setuptools reads ``_version.__version__``."""
    from cobot7_env import __version__
    from cobot7_env.model import tomllib

    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in pyproject["project"] and "version" in pyproject["project"]["dynamic"]
    assert pyproject["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "cobot7_env._version.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+", __version__)
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## [{__version__}]" in changelog, "CHANGELOG.md has no section for the version"


def test_the_docstring_and_the_readme_number_the_layers_alike():
    import cobot7_env

    listed = {m[1]: int(m[0]) for m in re.findall(r"^(\d+)\. ``(\w+)``", cobot7_env.__doc__, re.M)}
    assert listed == NUMBERED
    readme = (ROOT / "README.md").read_text()
    layout = readme[readme.index("## Layout"):]
    drawn = {m[0]: int(m[1]) for m in re.findall(r"^  (\w+)/ +(\d+) ", layout, re.M)}
    assert drawn == NUMBERED


@pytest.mark.parametrize("name", sorted(NUMBERED, key=NUMBERED.get))
def test_each_layers_docstring_says_its_number(name):
    doc = ast.get_docstring(ast.parse((PACKAGE / name / "__init__.py").read_text())) or ""
    assert doc.startswith(f"Layer {NUMBERED[name]}, "), f"cobot7_env/{name}/__init__.py: {doc[:40]!r}"


def _loaded_after(code: str) -> dict:
    """Run ``code`` in a fresh interpreter; the cobot7_env layers and RL-stack packages it loaded."""
    probe = (f"{code}\nimport json, sys\n"
             "layers = sorted({m.split('.')[1] for m in sys.modules if m.startswith('cobot7_env.')})\n"
             f"print(json.dumps({{'layers': layers, 'third': sorted(m for m in {RL_STACK!r} if m in sys.modules)}}))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", sorted(NUMBERED, key=NUMBERED.get))
def test_importing_a_layer_loads_nothing_above_it(name):
    loaded = _loaded_after(f"import cobot7_env.{name}")
    above = {m for m in loaded["layers"] if LAYERS.get(m, 0) > NUMBERED[name]}
    assert not above, f"import cobot7_env.{name} loaded {above}"
    assert name in loaded["layers"]
    if NUMBERED[name] <= NUMBERED["export"]:
        assert loaded["third"] == [], f"import cobot7_env.{name} loaded {loaded['third']}"


def test_importing_the_package_registers_the_ids_when_gymnasium_comes_later():
    """``import cobot7_env`` alone loads the model only; the IDs are there once Gymnasium is."""
    from cobot7_env.envs import ENV_IDS

    alone = _loaded_after("import cobot7_env")
    assert "model" in alone["layers"] and set(alone["layers"]) <= {"_c7", "_version", "errors", "model"}
    assert alone["third"] == []
    code = ("import sys, cobot7_env, gymnasium as gym\n"
            f"assert all(gym.spec(i).id == i for i in {ENV_IDS!r})\n"
            "assert not [f for f in sys.meta_path if type(f).__module__ == 'cobot7_env']  # one shot")
    loaded = _loaded_after(code)
    assert loaded["third"] == ["gymnasium"]  # registering imports no environment and no simulator
    assert "plants" not in loaded["layers"] and "tasks" not in loaded["layers"]


def test_the_expert_is_on_the_package_face():
    loaded = _loaded_after("import cobot7_env\nlazy = cobot7_env.Expert\n"
                           "from cobot7_env.envs.expert import Expert\n"
                           "assert lazy is Expert and 'Expert' in dir(cobot7_env)")
    assert "envs" in loaded["layers"]


@pytest.mark.parametrize("first", ["import gymnasium", "import gymnasium.envs.registration"])
def test_importing_the_package_after_gymnasium_registers_at_once(first):
    from cobot7_env.envs import ENV_IDS

    loaded = _loaded_after(f"{first}\nimport cobot7_env, gymnasium as gym\n"
                           f"assert all(gym.spec(i).id == i for i in {ENV_IDS!r})")
    assert "envs" in loaded["layers"] and "pybullet" not in loaded["third"]


def test_gymnasium_module_prefix_imports_the_package():
    """``gym.make("cobot7_env:cobot7/Reach-v0")`` (Gymnasium's own way to name the package)."""
    loaded = _loaded_after("import gymnasium as gym\n"
                           "assert gym.make('cobot7_env:cobot7/Reach-v0').spec.id == 'cobot7/Reach-v0'")
    assert "envs" in loaded["layers"]
