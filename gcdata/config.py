"""YAML configs validated against dataclass schemas, and the command-line flags derived from them.

Each command has one config dataclass whose fields are its keys: :func:`key` declares a field with its default and
help text: the defaults are set there, once. :func:`config_yaml` writes them out as a commented YAML file
(``PROG config NAME`` prints it; the checkout's top-level ``configs/`` holds those files for users to read and copy,
and a test keeps them equal to it). :func:`load_config` reads a YAML file, rejects unknown keys and wrong types with
an error naming the file and the key, and applies overrides (dotted keys reach nested sections:
``progressive.outlier_removal``). :func:`add_config_flags` derives one flag per key (name, type, help) so every
flag is a key and no flag is mapped by hand.

Every config dataclass derives from :class:`Config`: an instance is checked when it is made -- from YAML, from
flags or directly in Python (``RenderConfig(resolution=3)`` raises) -- against its fields' types (``Literal``
included; numbers finite) and the constraints :func:`key` declares beside each field (``gt``/``ge``/``lt``/``le``
bounds, ``choices``), then by the class's ``validate()`` for rules between keys. YAML aliases are refused (a config
needs none, and their expansion is the "billion laughs" bomb), and values quoted in errors are cut short.
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import json
import math
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, cast

import yaml

from .errors import ConfigError

T = TypeVar("T")

__all__ = ["ConfigError", "Config", "key", "load_config", "from_mapping", "to_dict", "fingerprint", "add_config_flags",
           "overrides_from_args", "config_yaml"]


def key(default: Any = dataclasses.MISSING, *, help: str, factory=None, flag: str | None = None, cli: bool = True,
        gt: float | None = None, ge: float | None = None, lt: float | None = None, le: float | None = None,
        choices: tuple | None = None):
    """A config field: its default (or ``factory`` for a mutable one), a help line, optionally the flag name
    (default ``--the-key``) or ``cli=False`` for a key that is set only in YAML, and its constraints, checked
    whenever a config is made (:class:`Config`): bounds ``gt`` (>), ``ge`` (>=), ``lt`` (<), ``le`` (<=) for a
    number, and ``choices`` for a string -- for a list or tuple key, of each entry; a None value (an optional key
    left unset) is not checked. A key with a fixed set of values is better annotated ``Literal[...]`` (or
    ``list[Literal[...]]``) than given ``choices``: it is checked the same, its flag lists the values in ``--help``,
    and the type checker sees them."""
    md = {"help": help, "flag": flag, "cli": cli, "choices": tuple(choices) if choices is not None else None,
          "bounds": {k: v for k, v in (("gt", gt), ("ge", ge), ("lt", lt), ("le", le)) if v is not None}}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=md)
    return dataclasses.field(default=default, metadata=md)


def _quote(value: Any) -> str:
    from .paths import short

    return short(value)


_BOUND_TEXT = {"gt": ("> ", lambda v, b: v > b), "ge": (">= ", lambda v, b: v >= b),
               "lt": ("< ", lambda v, b: v < b), "le": ("<= ", lambda v, b: v <= b)}


def _check_constraints(value: Any, metadata, where: str) -> None:
    """The ``key(...)`` constraints of a field (bounds, choices) on ``value``, checked after its type."""
    bounds, choices = metadata.get("bounds") or {}, metadata.get("choices")
    if value is None or not (bounds or choices):
        return
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    for i, v in enumerate(items):
        at = f"{where}[{i}]" if isinstance(value, (list, tuple)) else where
        if choices is not None and v not in choices:
            raise ConfigError(f"{at}: must be one of {', '.join(map(str, choices))}, got {_quote(v)}")
        if bounds and isinstance(v, (int, float)) and not isinstance(v, bool):
            if not all(_BOUND_TEXT[k][1](v, b) for k, b in bounds.items()):
                want = " and ".join(f"{_BOUND_TEXT[k][0]}{b:g}" for k, b in bounds.items())
                raise ConfigError(f"{at}: must be {want}, got {_quote(v)}")


def _check_type(value: Any, tp: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for a in args:
            if a is type(None) and value is None:
                return None
            if a is type(None):
                continue
            try:
                return _check_type(value, a, where)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError(errors[0] if errors else f"{where}: bad value {_quote(value)}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: must be one of {', '.join(map(str, args))}, got {_quote(value)}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: must be a list, got {_quote(value)}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{where}: must have {len(args)} entries, got {len(value)}")
            return tuple(_check_type(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        out = [_check_type(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: must be a mapping, got {_quote(value)}")
        kt, vt = args if args else (Any, Any)
        return {_check_type(k, kt, f"{where} (a name)"): _check_type(v, vt, f"{where}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if isinstance(value, cast(type, tp)):
            return value
        source, _, k = where.rpartition(": key ")
        return from_mapping(cast(type, tp), value, source, prefix=k.strip("'") + ".")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: must be true or false, got {_quote(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: must be an integer, got {_quote(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: must be a number, got {_quote(value)}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be a finite number, got {_quote(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: must be a string, got {_quote(value)}")
        return value
    return value


def _check_field(value: Any, tp: Any, metadata, where: str) -> Any:
    value = _check_type(value, tp, where)
    _check_constraints(value, metadata, where)
    return value


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


class Config:
    """Base of every config dataclass: an instance is checked when it is made, however it is made -- each field
    against its type and its :func:`key` constraints, then :meth:`validate` -- and a bad value raises
    :class:`ConfigError` naming the key (and, from :func:`load_config`, the file)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(cast(Any, self)):  # every subclass is a dataclass
            where = f"{type(self).__name__}: key {f.name!r}"
            hints = _hints(type(self))  # type: ignore[arg-type]  # a class is Hashable; mypy sees its unbound __hash__
            object.__setattr__(self, f.name, _check_field(getattr(self, f.name), hints[f.name],
                                                          f.metadata, where))
        try:
            self.validate()
        except ConfigError:
            raise
        except ValueError as e:
            raise ConfigError(str(e)) from None

    def validate(self) -> None:
        """Rules between keys (ValueError or ConfigError ``key 'x': ...``); single keys are checked from
        their declarations before this runs."""


def from_mapping(cls: type[T], data: dict, source: str = "config", prefix: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, naming ``source`` and the key in every error (``prefix`` names the
    section of a nested one, e.g. ``progressive.``)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: key {prefix.rstrip('.')!r} must be a mapping of keys to values, got {_quote(data)}"
                          if prefix else f"{source}: must be a mapping of keys to values, got {_quote(data)}")
    hints = _hints(cls)  # type: ignore[arg-type]  # a class is Hashable; mypy sees its unbound __hash__
    fields = {f.name: f for f in dataclasses.fields(cast(Any, cls))}
    odd = [k for k in data if not isinstance(k, str)]
    if odd:
        raise ConfigError(f"{source}: key {_quote(odd[0])} is not a name (keys are words such as {prefix}seed)")
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{source}: unknown key {_quote(prefix + unknown[0])}; known keys: "
                          f"{', '.join(prefix + k for k in sorted(fields))}")
    kwargs = {k: _check_field(v, hints[k], fields[k].metadata, f"{source}: key {prefix + k!r}")
              for k, v in data.items()}
    try:
        obj = cls(**kwargs)
    except (TypeError, ValueError) as e:
        msg = str(e)
        if prefix and msg.startswith("key '"):  # a nested section's rule: name the key with its section
            msg = f"key '{prefix}{msg[5:]}"
        raise ConfigError(f"{source}: {msg}") from None
    if not isinstance(obj, Config):  # a plain dataclass: its own validate(), if it has one
        validate = getattr(obj, "validate", None)
        if validate is not None:
            try:
                validate()
            except ValueError as e:
                raise ConfigError(f"{source}: {e}") from None
    return obj


def config_yaml(cls) -> str:
    """The defaults of config class ``cls`` as a YAML file, each key with its help as a comment: what
    ``PROG config NAME`` prints and the checkout's ``configs/NAME.yaml`` holds. Written from the dataclass, so each
    default is set once, beside its key (a test keeps ``configs/`` equal to this)."""
    doc = " ".join((cls.__doc__ or cls.__name__).split("\n\n")[0].split())
    lines = [f"# {doc.replace('``', '')}",
             f"# The defaults, written from {cls.__module__}.{cls.__qualname__} (each is set there, once); every key is "
             "validated on load.", ""][:2]

    def scalar(v: Any) -> str:
        if isinstance(v, tuple):
            v = list(v)
        text = yaml.safe_dump(v, default_flow_style=True, width=10_000, allow_unicode=True).strip()
        return text[:-3].strip() if text.endswith("...") else text

    def section(c, obj, indent: str) -> None:
        for f in dataclasses.fields(c):
            v = getattr(obj, f.name)
            comment = " ".join(str(f.metadata.get("help", "")).split())
            if dataclasses.is_dataclass(v):
                lines.append(f"{indent}{f.name}:".ljust(30) + f" # {comment}".rstrip())
                section(type(v), v, indent + "  ")
                continue
            lines.append((f"{indent}{f.name}: {scalar(v)}".ljust(30) + f" # {comment}").rstrip(" #"))

    section(cls, cls(), "")
    return "\n".join(lines) + "\n"


def load_config(cls: type[T], path: str | Path | None = None, overrides: dict | None = None) -> T:
    """The YAML file, if any, then ``overrides`` (CLI flags; None values ignored); keys missing from the file keep
    the dataclass defaults."""
    data: dict = {}
    source = "defaults"
    if path is not None:
        path = Path(path)
        source = str(path)
        try:
            loaded = yaml.load(path.read_text(encoding="utf-8"), Loader=_NoAliasLoader)
        except _AliasRefused as e:
            raise ConfigError(f"{path}: {e}") from None
        except FileNotFoundError:
            raise ConfigError(f"{path}: config file not found") from None
        except (OSError, UnicodeDecodeError) as e:
            raise ConfigError(f"{path}: cannot read the config file ({e})") from None
        except yaml.YAMLError as e:
            raise ConfigError(f"{path}: not valid YAML ({' '.join(str(e).split())})") from None
        if loaded is None:
            loaded = {}
        if not isinstance(loaded, dict):
            kinds: dict[type, str] = {list: "a list", str: "a string"}
            kind = kinds.get(type(loaded), f"a single value ({type(loaded).__name__})")
            raise ConfigError(f"{path}: must be a mapping of keys to values (lines such as `seed: 0`), but the "
                              f"document is {kind}: {_quote(loaded)}")
        data.update(loaded)
    cfg = from_mapping(cls, data, source)
    if overrides:
        clean = {k: v for k, v in overrides.items() if v is not None}
        merged = dataclasses.asdict(cast(Any, cfg))
        for k, v in clean.items():  # dotted keys ('options.progressive.outlier_removal') reach nested sections
            section, parts = merged, k.split(".")
            while len(parts) > 1 and isinstance(section.get(parts[0]), dict):
                inner = dict(section[parts[0]])
                section[parts[0]] = inner
                section = inner
                parts = parts[1:]
            section[".".join(parts)] = v  # (a dotted rest is an unknown key there, named in the error)
        cfg = from_mapping(cls, merged, f"{source} + command-line flags")
    return cfg


class _AliasRefused(Exception):
    pass


class _NoAliasLoader(yaml.SafeLoader):
    """PyYAML's safe loader without aliases: a config never needs one, and expanding nested aliases (the "billion
    laughs" document) takes minutes and gigabytes before any key can be checked. Refused at the first alias, before
    anything is expanded (PyYAML has no switch for this; its composer's compose_node is where aliases resolve)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _AliasRefused(f"line {event.start_mark.line + 1}: YAML aliases (*{str(event.anchor)[:40]}) are not "
                                f"allowed in a config; write the value out")
        return super().compose_node(parent, index)


def to_dict(cfg) -> dict:
    """The config as plain JSON types."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def fingerprint(d: dict) -> str:
    """Short stable hash of a JSON-able mapping (sorted keys)."""
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


# -- command-line flags from the config dataclass ------------------------------------------------------------------
def _dest(dotted: str) -> str:
    return "cfg__" + dotted.replace(".", "__")


def config_flags(cls, prefix: str = "") -> list[tuple[str, str, Any, dict]]:
    """(flag, dotted key, type, metadata) for every key of ``cls`` that has a flag, nested sections included."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if not f.metadata.get("cli", True):
            continue
        tp = hints[f.name]
        dotted = prefix + f.name
        if dataclasses.is_dataclass(tp):
            out += config_flags(tp, dotted + ".")
            continue
        flag = f.metadata.get("flag") or "--" + f.name.replace("_", "-")
        out.append((flag, dotted, tp, dict(f.metadata)))
    return out


class _ChoiceList(argparse.Action):
    """A list flag whose values are choices (a ``list[Literal[...]]`` key): commas split values too."""

    allowed: tuple[str, ...] = ()

    def __call__(self, parser, namespace, values, option_string=None):
        out = [v for value in values for v in str(value).split(",") if v]
        bad = [v for v in out if v not in self.allowed]
        if bad:  # worded as argparse words a refused choice
            parser.error(f"argument {option_string}: invalid choice: {bad[0]!r} "
                         f"(choose from {', '.join(map(repr, self.allowed))})")
        setattr(namespace, self.dest, out)


def _flag_groups(cls) -> dict[str, tuple[str, str]]:
    """{section prefix: (title, description)} of the help's flag groups: each nested section (``protocol.``,
    ``options.``, ...) by its key's help, and the keys a base config class declares (the engine's) by its name."""
    out: dict[str, tuple[str, str]] = {}

    def walk(c, prefix=""):
        hints = typing.get_type_hints(c)
        for f in dataclasses.fields(c):
            if dataclasses.is_dataclass(hints[f.name]):
                out[prefix + f.name + "."] = (f"{prefix + f.name} keys", f.metadata.get("help", ""))
                walk(hints[f.name], prefix + f.name + ".")

    walk(cls)
    return out


def _declared_by(cls, name: str):
    """The class of ``cls``'s MRO that declares field ``name`` first (a base config, or ``cls`` itself)."""
    for base in reversed(cls.__mro__):
        if name in getattr(base, "__annotations__", {}):
            return base
    return cls


def add_config_flags(parser: argparse.ArgumentParser, cls) -> None:
    """One flag per config key of ``cls`` (see :func:`config_flags`), each saying which key it sets; in ``--help``
    the flags of each nested section, and those a base config declares, are grouped under its title."""
    seen: dict[str, str] = {}
    sections = _flag_groups(cls)
    groups: dict[str, argparse._ArgumentGroup] = {}

    def target(dotted: str):
        prefix = max((p for p in sections if dotted.startswith(p)), key=len, default=None)
        if prefix is not None:
            title, desc = sections[prefix]
        else:
            base = _declared_by(cls, dotted)
            if base is cls:
                return parser
            name = base.__name__.removesuffix("Options").removesuffix("Config").lower() or base.__name__
            title, desc = f"{name} keys", (base.__doc__ or "").strip().split("\n")[0]
        if title not in groups:
            groups[title] = parser.add_argument_group(title, desc or None)
        return groups[title]

    for flag, dotted, tp, md in config_flags(cls):
        if flag in seen:
            raise ValueError(f"flag {flag} would set both {seen[flag]!r} and {dotted!r}; give one an explicit flag")
        seen[flag] = dotted
        help_ = f"{md.get('help', '')} (key: {dotted})".strip()
        kw: dict = {"dest": _dest(dotted), "default": None, "help": help_, "metavar": dotted.rpartition(".")[2].upper()}
        origin, args = typing.get_origin(tp), typing.get_args(tp)
        if origin in (typing.Union, types.UnionType):  # Optional[X]: the flag takes an X
            tp = next(a for a in args if a is not type(None))
            origin, args = typing.get_origin(tp), typing.get_args(tp)
        if tp is bool:
            kw["action"] = argparse.BooleanOptionalAction
            del kw["metavar"]
        elif origin is typing.Literal:  # --help shows the choices: --key {a,b}
            kw["choices"] = list(args)
            del kw["metavar"]
        elif origin is list and args and typing.get_origin(args[0]) is typing.Literal:
            # a list of choices: space- or comma-separated (--layers rgb,depth or --layers rgb depth), each checked;
            # --help shows them as argparse shows a choice flag's: --key {a,b} [{a,b} ...]
            choices = tuple(map(str, typing.get_args(args[0])))
            kw["nargs"] = "+"
            kw["action"] = type("ChoiceList", (_ChoiceList,), {"allowed": choices})
            kw["metavar"] = "{" + ",".join(choices) + "}"
        elif origin is list:
            kw["nargs"] = "+"
            kw["type"] = args[0] if args and args[0] in (int, float, str) else str
        elif origin is tuple and args and args[-1] is not Ellipsis:
            kw["nargs"] = len(args)
            kw["type"] = args[0]
            kw["metavar"] = tuple(["LO", "HI"] if len(args) == 2 else [f"V{i}" for i in range(len(args))])
        elif tp in (int, float, str):
            kw["type"] = tp
        else:
            kw["type"] = str
        if md.get("choices") and kw.get("type") is str:
            kw["choices"] = list(md["choices"])
            kw.pop("metavar", None)
        target(dotted).add_argument(flag, **kw)


def overrides_from_args(args: argparse.Namespace, cls) -> dict:
    """The config keys the command line set (dotted names), for :func:`load_config`."""
    out = {}
    for _, dotted, _, _ in config_flags(cls):
        v = getattr(args, _dest(dotted), None)
        if v is not None:
            out[dotted] = list(v) if isinstance(v, tuple) else v
    return out
