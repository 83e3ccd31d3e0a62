"""On-disk layouts: one module per dataset kind, and the JSON conventions they share.

* :mod:`gcdata.layout.render` -- what ``gcdata render`` writes (views, cameras, the ground-truth mesh);
* :mod:`gcdata.layout.pairs` -- what ``gcdata simulate`` writes (training pairs, self-contained).

Every JSON file is written by :func:`write_json` (sorted keys, so equal content gives equal bytes) through the
atomic writer of :mod:`gcdata.imageio`; every asset folder is finished when its ``meta.json`` says
``"status": "complete"``, and ``meta.json`` is written last. Before an asset is (re)written its marker is removed
first and then what an earlier run left (:meth:`AssetFolder.begin_rewrite`, called by the engine), so a run killed
part-way, under any settings, never leaves an earlier "complete" over newer files. Dataset indexes are derived from those markers and
rebuilt by every run, so a killed run can never lose an asset from them.

Every reader checks what it reads with :func:`check_fields` (a file's keys and their JSON kinds, declared once per
file kind beside its reader), so a damaged file is a LayoutError naming the file and the key, never a KeyError or
AttributeError deep inside a later stage.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from ..errors import LayoutError
from ..imageio import write_text_atomic

LAYOUT_VERSION = 2

__all__ = ["LAYOUT_VERSION", "LayoutError", "AssetFolder", "dumps", "write_json", "read_json", "write_jsonl",
           "read_jsonl", "check_fields", "json_kind"]

#: JSON kinds :func:`check_fields` knows; ``"list[KIND]"`` is a list whose every item is of KIND
_KINDS = {"object": "an object", "list": "a list", "string": "a string", "number": "a finite number",
          "integer": "an integer", "boolean": "true or false"}


def json_kind(value) -> str:
    """The JSON kind of a decoded value, as messages name it ('a list', 'the string \'x\'', 'NaN')."""
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return f"the string {value[:40]!r}" + ("..." if len(value) > 40 else "")
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return "null" if value is None else f"{type(value).__name__} {value!r}"


def _is_kind(value, kind: str) -> bool:
    if kind.startswith("list[") and kind.endswith("]"):
        return isinstance(value, list) and all(_is_kind(v, kind[5:-1]) for v in value)
    if kind == "number":
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if kind == "integer":
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, {"object": dict, "list": list, "string": str, "boolean": bool}[kind])


def _kind_name(kind: str) -> str:
    return f"a list of {_KINDS[kind[5:-1]].split(' ', 1)[1]}s" if kind.startswith("list[") else _KINDS[kind]


def check_fields(doc, fields: dict[str, str], where: str) -> dict:
    """``doc`` (a decoded JSON document) if it is an object holding every dotted key of ``fields`` with its JSON
    kind (``{"source.sha256": "string", "views": "list[object]"}``); else LayoutError naming ``where`` (the file,
    and a line or record where there is one) and the first key that is missing or of another kind. A key ending in
    ``?`` may be absent (or null)."""
    if not isinstance(doc, dict):
        raise LayoutError(f"{where}: expected a JSON object, got {json_kind(doc)}")
    for dotted, kind in fields.items():
        optional = dotted.endswith("?")
        dotted = dotted.rstrip("?")
        value, node = doc, ""
        for part in dotted.split("."):
            if isinstance(value, dict) and value.get(part) is not None:
                value, node = value[part], f"{node}.{part}" if node else part
                continue
            if optional:
                break
            if not isinstance(value, dict):
                raise LayoutError(f"{where}: key '{node}': expected an object, got {json_kind(value)}")
            raise LayoutError(f"{where}: key '{dotted}' is missing")
        else:
            if kind.startswith("list[") and isinstance(value, list):
                inner = kind[5:-1]
                bad = next((i for i, v in enumerate(value) if not _is_kind(v, inner)), None)
                if bad is not None:
                    raise LayoutError(f"{where}: key '{dotted}': item {bad} is {json_kind(value[bad])}, expected "
                                      f"{_kind_name(inner)}")
            elif not _is_kind(value, kind):
                raise LayoutError(f"{where}: key '{dotted}': expected {_kind_name(kind)}, got {json_kind(value)}")
    return doc


def dumps(obj) -> str:
    """JSON exactly as every file of the layouts is written (stable key order, so equal content = equal bytes)."""
    return json.dumps(obj, indent=1, sort_keys=True) + "\n"


def write_json(path: Path, obj) -> None:
    write_text_atomic(path, dumps(obj))


def read_json(path: Path):
    """A JSON file, or LayoutError naming it (missing, unreadable, not JSON)."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LayoutError(f"{path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise LayoutError(f"{path}: not valid JSON ({e})") from None
    except OSError as e:
        raise LayoutError(f"{path}: cannot read ({e.strerror or e})") from None


def write_jsonl(path: Path, rows: list[dict]) -> None:
    write_text_atomic(path, "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows))


def read_jsonl(path: Path, fields: dict[str, str] | None = None) -> list[dict]:
    """The rows of a JSON-lines file (blank lines skipped), each checked by :func:`check_fields` against ``fields``
    where given; LayoutError naming the file and the line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LayoutError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise LayoutError(f"{path}: cannot read ({e})") from None
    rows = []
    for i, line in enumerate(text.splitlines(), start=1):
        if line.strip():
            try:
                row = json.loads(line)
            except json.JSONDecodeError as e:
                raise LayoutError(f"{path}: line {i} is not valid JSON ({e})") from None
            rows.append(check_fields(row, fields or {}, f"{path}: line {i}"))
    return rows


class AssetFolder:
    """One asset's folder of a dataset, finished when its ``meta.json`` (always written last) says complete."""

    #: names (fnmatch patterns) of what the layout writes into the folder: :meth:`begin_rewrite` removes these and
    #: leaves anything else (a file someone put there) alone
    ENTRIES: tuple[str, ...] = ("meta.json",)
    #: entries :meth:`begin_rewrite` keeps: parts with markers of their own that judge whether they can be reused
    KEEP_ON_REWRITE: tuple[str, ...] = ()

    def __init__(self, root: str | Path):
        self.root = Path(root)

    @property
    def asset_id(self) -> str:
        return self.root.name

    @property
    def meta_path(self) -> Path:
        return self.root / "meta.json"

    def begin_rewrite(self) -> None:
        """Make the folder ready for its asset to be written again: first the marker goes (one unlink: from here
        on the folder is not complete, whatever happens next, a kill included), then what the layout writes
        (:attr:`ENTRIES`, but not :attr:`KEEP_ON_REWRITE`) and temporary files -- so the folder ends holding what
        this run writes and nothing an earlier run under other settings wrote. OutputError naming the folder where
        it cannot be cleared."""
        import fnmatch
        import shutil

        from ..errors import OutputError
        from ..imageio import is_temp_file

        if not self.root.is_dir():
            return
        try:
            self.meta_path.unlink(missing_ok=True)
            for p in sorted(self.root.iterdir()):
                if p.name in self.KEEP_ON_REWRITE:
                    continue
                if not (is_temp_file(p) or any(fnmatch.fnmatchcase(p.name, pat) for pat in self.ENTRIES)):
                    continue
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
        except OSError as e:
            raise OutputError(f"{self.root}: cannot clear the asset folder before writing it again "
                              f"({e.strerror or e})") from None

    def write_meta(self, meta: dict) -> None:
        write_json(self.meta_path, meta)

    #: keys (and JSON kinds, see :func:`check_fields`) a complete marker of this layout always holds
    COMPLETE_FIELDS: dict[str, str] = {}

    def meta(self) -> dict:
        """The marker, checked: a JSON object, and a complete one with every key of :attr:`COMPLETE_FIELDS`."""
        meta = check_fields(read_json(self.meta_path), {"status?": "string"}, str(self.meta_path))
        if meta.get("status") == "complete":
            check_fields(meta, self.COMPLETE_FIELDS, str(self.meta_path))
        return meta

    def is_complete(self) -> bool:
        try:
            return self.meta().get("status") == "complete"
        except LayoutError:
            return False

    def complete_meta(self) -> dict:
        """``meta.json`` of a finished asset, else LayoutError naming the folder."""
        meta = self.meta()
        if meta.get("status") != "complete":
            raise LayoutError(f"{self.meta_path}: the asset is not complete")
        return meta
