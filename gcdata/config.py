"""YAML configs validated against dataclass schemas.

Each command has one dataclass whose fields are its config keys (with defaults); ``configs/<command>.yaml`` holds the
same keys. :func:`load_config` reads a YAML file, rejects unknown keys and wrong types with an error naming the file
and the key, and applies CLI overrides (every CLI flag maps to one key).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"

T = TypeVar("T")


class ConfigError(ValueError):
    """A config file or override that does not fit the schema; the message names the file and the key."""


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
        raise ConfigError(errors[0] if errors else f"{where}: bad value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: must be one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: must be a list, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f"{where}: must have {len(args)} entries, got {len(value)}")
            return tuple(_check_type(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        out = [_check_type(v, inner, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        source, _, key = where.rpartition(": key ")
        return from_mapping(tp, value, source, prefix=key.strip("'") + ".")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: must be a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: must be a string, got {value!r}")
        return value
    return value


def from_mapping(cls: type[T], data: dict, source: str = "config", prefix: str = "") -> T:
    """Build dataclass ``cls`` from a mapping, naming ``source`` and the key in every error (``prefix`` names the
    section of a nested one, e.g. ``progressive.``)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: key {prefix.rstrip('.')!r} must be a mapping of keys to values, got {data!r}"
                          if prefix else f"{source}: must be a mapping of keys to values, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{source}: unknown key {prefix + unknown[0]!r}; known keys: "
                          f"{', '.join(prefix + k for k in sorted(fields))}")
    kwargs = {k: _check_type(v, hints[k], f"{source}: key {prefix + k!r}") for k, v in data.items()}
    try:
        obj = cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{source}: {e}") from None
    validate = getattr(obj, "validate", None)
    if validate is not None:
        try:
            validate()
        except ValueError as e:
            raise ConfigError(f"{source}: {e}") from None
    return obj


def load_config(cls: type[T], path: str | Path | None = None, overrides: dict | None = None) -> T:
    """Defaults of ``cls``, then the YAML file (if any), then ``overrides`` (CLI flags; None values ignored)."""
    data: dict = {}
    source = "defaults"
    if path is not None:
        path = Path(path)
        source = str(path)
        try:
            loaded = yaml.safe_load(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"{path}: config file not found") from None
        except yaml.YAMLError as e:
            raise ConfigError(f"{path}: not valid YAML ({e})") from None
        data.update(loaded or {})
    cfg = from_mapping(cls, data, source)
    if overrides:
        clean = {k: v for k, v in overrides.items() if v is not None}
        merged = {**dataclasses.asdict(cfg)}
        for k, v in clean.items():  # dotted keys ('progressive.outlier_removal') reach nested sections
            head, _, rest = k.partition(".")
            if rest and isinstance(merged.get(head), dict):
                merged[head] = {**merged[head], rest: v}
            else:
                merged[k] = v
        cfg = from_mapping(cls, merged, f"{source} + command-line flags")
    return cfg


def to_dict(cfg) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def fingerprint(d: dict) -> str:
    """Short stable hash of a JSON-able mapping (sorted keys)."""
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]
