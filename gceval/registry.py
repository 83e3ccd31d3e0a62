"""Lazy registries of pluggable parts (methods, completers), after NerfBaselines' registry.

A name maps to a ``"module:Class"`` string and the module is imported only when the part is built, so listing
parts or using one never imports the others (or their heavy dependencies). Names come from three places, later ones
never replacing earlier ones: the toolkit's built-ins, the ``entry_points`` group of the registry (a user's package
declares ``[project.entry-points."gceval.methods"] mymethod = "mypkg.method:MyMethod"``), and a ``module:Class``
spec given directly (``--method mypkg.method:MyMethod``). An unknown name is a ConfigError listing the valid ones.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from importlib.metadata import entry_points

from gcdata.errors import ConfigError


@dataclass(frozen=True)
class Entry:
    name: str
    spec: str  # module:Class
    origin: str  # 'built-in', 'entry point (DIST)', 'spec'


class Registry:
    def __init__(self, kind: str, group: str, builtins: dict[str, str]):
        self.kind = kind  # 'method', 'image completer', ...
        self.group = group
        self.builtins = dict(builtins)

    def entries(self) -> dict[str, Entry]:
        out = {n: Entry(n, s, "built-in") for n, s in self.builtins.items()}
        for ep in entry_points(group=self.group):
            if ep.name not in out:
                dist = getattr(ep, "dist", None)
                out[ep.name] = Entry(ep.name, ep.value, f"entry point ({dist.name if dist else '?'})")
        return out

    def names(self) -> list[str]:
        return sorted(self.entries())

    def resolve(self, name_or_spec: str) -> Entry:
        entries = self.entries()
        if name_or_spec in entries:
            return entries[name_or_spec]
        if ":" in name_or_spec:
            return Entry(name_or_spec.rpartition(":")[2], name_or_spec, "spec")
        raise ConfigError(f"unknown {self.kind} {name_or_spec!r}; available: {', '.join(sorted(entries))} "
                          f"(or give module:Class)")

    def load(self, name_or_spec: str):
        """The class (or factory) behind a name or spec, imported now."""
        entry = self.resolve(name_or_spec)
        module, _, attr = entry.spec.partition(":")
        try:
            obj = importlib.import_module(module)
        except ImportError as e:
            raise ConfigError(f"{self.kind} {name_or_spec!r}: cannot import {module!r} ({e})") from None
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise ConfigError(f"{self.kind} {name_or_spec!r}: {module!r} has no {attr!r}") from None
        return obj

    def build(self, name_or_spec: str, *args, **kwargs):
        return self.load(name_or_spec)(*args, **kwargs)

    def describe(self, name: str) -> str:
        """One line: the first line of the class docstring (imports the module)."""
        try:
            doc = (self.load(name).__doc__ or "").strip().splitlines()
        except ConfigError as e:
            return f"(cannot load: {e})"
        return doc[0] if doc else ""
