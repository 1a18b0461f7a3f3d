"""Lazy package attributes (PEP 562): a package names its public API without importing its heavy modules."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable, Mapping


def lazy_exports(
    package: str,
    where: Mapping[str, str],
    namespace: dict,
    deprecated: Mapping[str, str] | None = None,
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """`(__getattr__, __dir__)` for `package`: attribute `name` is imported from module `where[name]` on first
    use and cached in `namespace` (the package's `globals()`). A module path starting with "." is relative to
    the package. `deprecated` maps old names to modules the same way; using one warns (DeprecationWarning)."""
    deprecated = dict(deprecated or {})

    def resolve(module: str) -> str:
        return package + module if module.startswith(".") else module

    def __getattr__(name: str) -> object:
        if name in where:
            module = where[name]
        elif name in deprecated:
            module = deprecated[name]
            warnings.warn(f"{package}.{name} moved: import it from {resolve(module)}", DeprecationWarning, stacklevel=2)
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}; public names: {sorted(where)}")
        value = getattr(importlib.import_module(resolve(module)), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    return __getattr__, __dir__
