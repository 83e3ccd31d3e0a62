"""Top-level names of a package imported on first use (PEP 562 module ``__getattr__``), so importing the package
stays cheap."""
from __future__ import annotations

import importlib


def lazy_exports(package: str, namespace: dict, exports: dict[str, str]):
    """``__getattr__, __dir__ = lazy_exports(__name__, globals(), {"name": "pkg.module", ...})``: ``pkg.name``
    imports ``pkg.module`` and returns its ``name`` (cached in the package's namespace)."""

    def __getattr__(name: str):
        if name in exports:
            value = namespace[name] = getattr(importlib.import_module(exports[name]), name)
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__():
        return sorted({*namespace, *exports})

    return __getattr__, __dir__
