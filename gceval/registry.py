"""Lazy registries of pluggable parts (methods, completers), after NerfBaselines' registry.

A name maps to a ``"module:Class"`` string and the module is imported only when the part is built, so listing
parts or using one never imports the others (or their heavy dependencies). Names come from three places, later ones
never replacing earlier ones: the toolkit's built-ins, the ``entry_points`` group of the registry (a user's package
declares ``[project.entry-points."gceval.methods"] mymethod = "mypkg.method:MyMethod"``), and a ``module:Class``
spec given directly (``--method mypkg.method:MyMethod``). An unknown name is a ConfigError listing the valid ones.

Whatever a plug-in does wrong while it is named, imported or built -- a malformed spec, a module that raises (or
calls ``sys.exit``) at import, a syntax error, a name that is not a class with the registry's method, an abstract
class, a constructor that raises -- is one ConfigError naming the spec and the cause, never a traceback.
"""
from __future__ import annotations

import importlib
import inspect
import keyword
from dataclasses import dataclass
from importlib.metadata import entry_points

from gcdata.errors import ConfigError, GcdataError


@dataclass(frozen=True)
class Entry:
    name: str
    spec: str  # module:Class
    origin: str  # 'built-in', 'entry point (DIST)', 'spec'


def _dotted(name: str) -> bool:
    """A dotted Python name (``pkg.module``, ``Class.attr``): no empty, relative or non-identifier part."""
    return bool(name) and all(p.isidentifier() and not keyword.iskeyword(p) for p in name.split("."))


def _cause(e: BaseException) -> str:
    """One line: the exception's type and message (a syntax error with its file and line)."""
    if isinstance(e, SyntaxError):
        return f"SyntaxError in {e.filename}, line {e.lineno}: {e.msg}"
    if isinstance(e, SystemExit):
        return f"it called sys.exit({e.code!r})"
    return f"{type(e).__name__}: {' '.join(str(e).split())[:300]}"


class Registry:
    def __init__(self, kind: str, group: str, builtins: dict[str, str], requires: str | None = None):
        self.kind = kind  # 'method', 'image completer', ...
        self.group = group
        self.builtins = dict(builtins)
        self.requires = requires  # the method every part of this kind has ('reconstruct', 'complete_image', ...)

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
        """The class (or factory) behind a name or spec, imported now; ConfigError naming the spec and the cause for
        anything that does not give a usable part."""
        entry = self.resolve(name_or_spec)
        what = f"{self.kind} {name_or_spec!r}"
        module, _, attr = entry.spec.partition(":")
        if not _dotted(module) or not _dotted(attr):
            raise ConfigError(f"{what}: not a module:Class spec (an absolute module path and a name, e.g. "
                              f"mypkg.module:MyClass)")
        try:
            obj = importlib.import_module(module)
        except ModuleNotFoundError as e:
            raise ConfigError(f"{what}: cannot import {module!r} ({e})") from None
        except (Exception, SystemExit) as e:  # a plug-in's own module may raise anything, or exit, at import
            raise ConfigError(f"{what}: importing {module!r} failed ({_cause(e)})") from None
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise ConfigError(f"{what}: {module!r} has no {attr!r}") from None
        if not callable(obj):
            raise ConfigError(f"{what}: {entry.spec} is a {type(obj).__name__}, not a class")
        if inspect.isclass(obj):
            if self.requires and not callable(getattr(obj, self.requires, None)):
                raise ConfigError(f"{what}: {entry.spec} has no {self.requires}() method (every {self.kind} "
                                  f"class has one)")
            if inspect.isabstract(obj):
                missing = ", ".join(sorted(getattr(obj, "__abstractmethods__", ())))
                raise ConfigError(f"{what}: {entry.spec} is abstract (it does not implement {missing})")
        return obj

    def build(self, name_or_spec: str, *args, **kwargs):
        """An instance of the part; ConfigError naming the spec when its constructor raises (or exits)."""
        cls = self.load(name_or_spec)
        try:
            return cls(*args, **kwargs)
        except GcdataError:
            raise  # the part's own user-facing error names what is wrong (a missing --pred, ...)
        except (Exception, SystemExit) as e:
            how = f"raised {_cause(e)}" if not isinstance(e, SystemExit) else _cause(e).removeprefix("it ")
            raise ConfigError(f"{self.kind} {name_or_spec!r}: constructing {self.resolve(name_or_spec).spec} "
                              f"{how}") from None

    def describe(self, name: str) -> str:
        """One line: the first line of the class docstring (imports the module)."""
        try:
            doc = (self.load(name).__doc__ or "").strip().splitlines()
        except ConfigError as e:
            return f"(cannot load: {e})"
        return doc[0] if doc else ""
