"""The package's layers point one way: a module imports only modules of its own layer or of layers before it.

Every import counts, at module level or inside a function (a lazy import is still a dependency).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hairbot"

LAYERS = (
    ("hairbot._lazy", "hairbot.errors", "hairbot.files", "hairbot.head", "hairbot.stroke", "hairbot.assets"),
    ("hairbot.hair",),
    ("hairbot.sim",),
    ("hairbot.state", "hairbot.metrics", "hairbot.viz"),
    ("hairbot.scene",),
    ("hairbot.robot",),
    ("hairbot.executors",),
    ("hairbot.data",),
    ("hairbot.dynamics",),
    ("hairbot.perception",),
    ("hairbot.planning",),
    ("hairbot.demos", "hairbot.viewer"),
    ("hairbot.commands", "hairbot.cli"),
    ("hairbot",),
)
"""Left (bottom) to right (top): errors, strokes and model assets; hair; simulator; state and metrics; scene;
robot; executors; dataset; dynamics; perception; planning; demos and the viewer; the command line."""

COMPAT_ALIASES = {"hairbot.robot.executors", "hairbot.robot.sim_executor"}
"""Old module paths kept importable: each only re-exports the names that moved up, with a DeprecationWarning."""


def layer_of(module: str) -> int:
    """Index in LAYERS of the longest prefix that names `module`'s package or module."""
    best, length = None, -1
    for index, names in enumerate(LAYERS):
        for name in names:
            if (module == name or module.startswith(name + ".")) and len(name) > length:
                best, length = index, len(name)
    if best is None:
        raise KeyError(f"{module} is in no layer: add it to LAYERS")
    return best


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, is_package: bool) -> set[str]:
    """Every hairbot module `source` imports (absolute or relative, at any depth of the syntax tree)."""
    found = set()
    package_parts = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.split(".")[0] == "hairbot")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_parts[: len(package_parts) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "hairbot":
                found.add(target)
    return found


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    own = layer_of(module)
    return [
        f"{module} (layer {own}) imports {target} (layer {layer_of(target)})"
        for target in sorted(imported_modules(source, module, is_package))
        if layer_of(target) > own
    ]


def package_modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_module_imports_only_its_own_or_lower_layers():
    problems = []
    for path in package_modules():
        module = module_name(path)
        if module in COMPAT_ALIASES:
            continue
        problems += violations(path.read_text(), module, path.name == "__init__.py")
    assert not problems, "imports against the layer order:\n" + "\n".join(problems)


def test_every_module_is_in_a_layer():
    for path in package_modules():
        layer_of(module_name(path))


@pytest.mark.parametrize(
    ("module", "source"),
    [
        ("hairbot.scene.hair_scene", "from hairbot.robot.model import HEAD_BODY\n"),
        ("hairbot.scene.batched", "def f():\n    from hairbot.robot import plan_stroke\n"),
        ("hairbot.data.dataset", "import hairbot.planning.mppi\n"),
        ("hairbot.sim.solver", "from ..state import grid\n"),
    ],
)
def test_the_check_catches_an_import_of_a_higher_layer(module, source):
    assert violations(source, module)


def test_the_check_allows_lower_and_same_layer_imports():
    source = "from hairbot.sim.config import SimConfig\nfrom . import batched\nfrom hairbot.errors import ConfigError\n"
    assert not violations(source, "hairbot.scene.hair_scene")


def test_compat_aliases_only_reexport():
    for module in COMPAT_ALIASES:
        path = PACKAGE.parent / (module.replace(".", "/") + ".py")
        tree = ast.parse(path.read_text())
        for node in tree.body:
            assert isinstance(node, (ast.Expr, ast.Import, ast.ImportFrom, ast.Assign)), (
                f"{module}: a compatibility alias holds only imports, a warning and __all__"
            )
