"""The public API: every name in every package's `__all__` imports and is documented, and `import hairbot`
stays cheap (no Warp, torch or MuJoCo until a name that needs them is used)."""

from __future__ import annotations

import ast
import importlib
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "hairbot"
INTERNAL = {"hairbot.commands", "hairbot.demos", "hairbot.sim.kernels"}
"""Packages with no user API of their own (the command line, the demos behind it, the Warp kernels)."""
PACKAGES = sorted(
    name
    for name in (
        ".".join(p.parent.relative_to(PACKAGE.parent).parts)
        for p in PACKAGE.rglob("__init__.py")
        if "__pycache__" not in p.parts
    )
    if name not in INTERNAL
)


def attribute_docstrings(module) -> dict[str, str]:
    """Module-level `NAME = ...` followed by a string literal: the attribute's docstring."""
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError):
        return {}
    docs = {}
    for first, second in zip(tree.body, tree.body[1:]):
        targets = (
            first.targets
            if isinstance(first, ast.Assign)
            else [first.target]
            if isinstance(first, ast.AnnAssign)
            else []
        )
        if (
            isinstance(second, ast.Expr)
            and isinstance(second.value, ast.Constant)
            and isinstance(second.value.value, str)
        ):
            for t in targets:
                if isinstance(t, ast.Name):
                    docs[t.id] = second.value.value
    return docs


def documented(package: str, name: str, value) -> bool:
    if inspect.isclass(value):
        return bool(value.__dict__.get("__doc__"))
    if callable(value) or inspect.ismodule(value):
        return bool(value.__doc__)
    # A constant: its docstring sits beside its assignment in the module that defines it.
    modules = [importlib.import_module(package)]
    where = getattr(modules[0], "_WHERE", {})
    if name in where:
        target = where[name]
        modules.append(importlib.import_module(package + target if target.startswith(".") else target))
    modules += [m for m in list(sys.modules.values()) if getattr(m, "__name__", "").startswith(package + ".")]
    return any(name in attribute_docstrings(m) for m in modules)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_imports_and_has_a_docstring(package):
    module = importlib.import_module(package)
    names = getattr(module, "__all__", None)
    assert names is not None, f"{package} has no __all__"
    assert len(names) == len(set(names)), f"{package}.__all__ repeats names"
    missing, undocumented = [], []
    for name in names:
        try:
            value = getattr(module, name)
        except AttributeError:
            missing.append(name)
            continue
        if not documented(package, name, value):
            undocumented.append(name)
    assert not missing, f"{package}.__all__ names what it does not have: {missing}"
    assert not undocumented, f"{package}: public names without a docstring: {undocumented}"


def test_import_hairbot_loads_no_simulator_or_learning_stack():
    code = (
        "import sys, hairbot; heavy = [m for m in ('warp', 'torch', 'mujoco', 'mujoco_warp', 'cv2', 'zarr') "
        "if m in sys.modules]; print(','.join(heavy))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"import hairbot imported {done.stdout.strip()}"


def test_unknown_names_list_the_public_ones():
    import hairbot

    with pytest.raises(AttributeError, match="HairSolver"):
        hairbot.NoSuchThing  # noqa: B018
