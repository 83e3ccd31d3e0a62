"""Reading `gceval run` results for a report: a summary.json validated once against its schema (docs/results.md,
``summary.schema.json`` beside this file), its per-asset values per table and metric, and the names that are safe to
build file names from.

A summary is data from anywhere: every key the report reads is type-checked on load (JSON Schema, jsonschema), and a
bad one is a :class:`~gcdata.errors.LayoutError` naming the file and the key. Non-finite metric values (``NaN``,
``Infinity``: Python's json reads them) are not dropped: they are kept per run as ``nonfinite`` and the report flags
them (a mean over them is not computed, so the ranking is never made on a silently smaller set).
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

from gcdata.errors import LayoutError

from .metrics import TABLES


@lru_cache(maxsize=1)
def _validator():
    import jsonschema

    schema = json.loads(resources.files(__package__).joinpath("summary.schema.json").read_text())
    return jsonschema.Draft202012Validator(schema)


def _key_path(path) -> str:
    return ".".join(str(p) for p in path) or "(top level)"


def validate_summary(summary, where: Path | str) -> None:
    """LayoutError naming ``where`` and the first bad key when ``summary`` does not follow the summary schema."""
    errors = sorted(_validator().iter_errors(summary), key=lambda e: (len(e.absolute_path), list(map(str, e.absolute_path))))
    if errors:
        e = errors[0]
        got = json.dumps(e.instance, default=str)
        got = got if len(got) <= 60 else got[:57] + "..."
        raise LayoutError(f"{where}: key {_key_path(e.absolute_path)}: expected {_expected(e)}, got {got}")


def _expected(e) -> str:
    if e.validator == "type":
        t = e.validator_value
        return " or ".join(t) if isinstance(t, list) else str(t)
    if e.validator == "required":
        return f"the key(s) {', '.join(map(repr, e.validator_value))}"
    return f"{e.validator} {e.validator_value!r}"


def safe_stem(name: str) -> str:
    """A file-name stem for ``name`` (a run or asset name from a summary: data, not a path): letters, digits, ``.``,
    ``_`` and ``-`` kept, anything else ``_``, plus a short hash of the name when it had to change (so two names never
    collide) -- never a separator, never ``..``."""
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", name.replace(".", "_")).strip("_") or "run"
    if stem != name:
        stem += "-" + hashlib.sha256(name.encode()).hexdigest()[:8]
    return stem[:80]


def inside(root: Path, path: Path) -> Path:
    """``path``, checked to lie inside ``root`` once resolved (LayoutError otherwise): every report file goes there."""
    from gcdata.paths import confine  # the one confinement rule (an OutsideRootError is a LayoutError)

    confine(root, Path(path).resolve(), f"{path}: a report file (not written)")
    return Path(path)


def child(root: Path, name: str) -> Path | None:
    """``root/name`` when ``name`` (an asset name from a summary) is one plain path component, else None: a report
    reads nothing outside the run and ground-truth folders, whatever a summary says."""
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
        return None
    return Path(root) / name


@dataclass
class Run:
    """One `gceval run` result as the leaderboard reads it."""

    name: str
    root: Path
    summary: dict
    values: dict = field(default_factory=dict)  # {table: {metric: {asset: value}}}
    nonfinite: dict = field(default_factory=dict)  # {table: {metric: {asset: "nan" | "inf" | "-inf"}}}

    @property
    def upper_bound(self) -> bool:
        return self.summary.get("method", {}).get("uses_ground_truth") is True

    @property
    def assets(self) -> set[str]:
        return {a for a, m in self.summary.get("assets", {}).items() if m.get("status", "complete") == "complete"}

    @property
    def stem(self) -> str:
        """This run's name as a file-name stem (see :func:`safe_stem`)."""
        return safe_stem(self.name)

    def describe(self) -> str:
        """The method's configuration in a line: completers, trajectory and step (else its spec)."""
        m = self.summary.get("method", {})
        d = m.get("describe") or {}
        comp = d.get("completers") or {}
        bits = [f"{k.replace('_', ' ')}: {v}" for k, v in comp.items() if isinstance(v, str)] if isinstance(comp, dict) else []
        bits += [f"{k.replace('_', ' ')} {v:g}" if isinstance(v, float) else f"{k.replace('_', ' ')} {v}"
                 for k, v in d.items() if k in ("trajectory", "step_deg") and isinstance(v, (str, int, float))]
        return ", ".join(bits) or str(m.get("spec", ""))


def load_run(path: str | Path) -> Run:
    """A run from its folder (RESULTS/NAME) or its summary.json; LayoutError naming the file (and the key) if it is
    unreadable or does not follow the schema."""
    p = Path(path)
    f = p if p.suffix == ".json" else p / "summary.json"
    try:
        summary = json.loads(f.read_text())
    except FileNotFoundError:
        raise LayoutError(f"{f}: not found (a `gceval run` results folder holds NAME/summary.json)") from None
    except (OSError, ValueError) as e:
        raise LayoutError(f"{f}: unreadable ({e})") from None
    if not isinstance(summary, dict) or not str(summary.get("schema", "")).startswith("gceval-summary/"):
        got = summary.get("schema") if isinstance(summary, dict) else f"a JSON {type(summary).__name__}"
        raise LayoutError(f"{f}: not a gceval summary (schema {got!r})")
    validate_summary(summary, f)
    run = Run(summary.get("method", {}).get("name") or f.parent.name, f.parent, summary)
    for table, metrics in TABLES.items():
        run.values[table], run.nonfinite[table] = {}, {}
        for m in metrics:
            vals, bad = {}, {}
            for aid, a in summary["assets"].items():
                v = (a.get(table) or {}).get(m.key)
                if a.get("status", "complete") != "complete" or v is None:
                    continue
                if math.isfinite(v):
                    vals[aid] = float(v)
                else:
                    bad[aid] = str(float(v))
            run.values[table][m.key], run.nonfinite[table][m.key] = vals, bad
    return run


def find_runs(paths: list[str | Path]) -> list[Run]:
    """Every run under ``paths``: a results folder (its NAME/summary.json), a run folder or a summary.json."""
    runs = []
    for p in map(Path, paths):
        if p.is_file() or (p / "summary.json").is_file():
            runs.append(load_run(p))
        elif p.is_dir():
            found = sorted(q.parent for q in p.glob("*/summary.json"))
            if not found:
                raise LayoutError(f"{p}: no NAME/summary.json below it (run `gceval run` first)")
            runs += [load_run(q) for q in found]
        else:
            raise LayoutError(f"{p}: not found")
    names = [r.name for r in runs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise LayoutError(f"runs named twice: {', '.join(dup)} ({', '.join(str(r.root) for r in runs if r.name in dup)})")
    stems = [r.stem for r in runs]
    if len(set(stems)) != len(stems):  # the hash suffix makes this practically impossible; checked all the same
        raise LayoutError(f"run names map to the same file names: {', '.join(names)}")
    return runs
