"""Lazy exports: a package names what its submodules define, and each name is imported on first use.

A package's ``__init__`` declares ``{submodule: (names...)}`` and takes its module ``__getattr__``,
``__dir__`` and ``__all__`` from :func:`lazy_exports`; ``from core.editing import Pins`` then imports
``core.editing.pins`` alone, so the torch-free parts of a package load without torch.
``tests/test_import_graph.py`` reads these declarations as imports when it looks for circles.
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping


def lazy_exports(package: str, exports: Mapping[str, tuple[str, ...]]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for ``package`` whose names come from its submodules.

    ``exports`` maps a submodule's name (relative to ``package``) to the names it provides. A name is
    imported when first read and then kept in the package's namespace, so later reads cost nothing.
    """
    where = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str):
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(where))

    return __getattr__, __dir__, sorted(where)
