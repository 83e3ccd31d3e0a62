"""On-disk layouts: one module per dataset kind, and the JSON conventions they share.

* :mod:`gcdata.layout.render` -- what ``gcdata render`` writes (views, cameras, the ground-truth mesh);
* :mod:`gcdata.layout.pairs` -- what ``gcdata simulate`` writes (training pairs, self-contained).

Every JSON file is written by :func:`write_json` (sorted keys, so equal content gives equal bytes) through the
atomic writer of :mod:`gcdata.imageio`; every asset folder is finished when its ``meta.json`` says
``"status": "complete"``, and ``meta.json`` is written last. Before an asset is (re)written its marker is removed
first and then what an earlier run left (:meth:`AssetFolder.begin_rewrite`, called by the engine), so a run killed
part-way, under any settings, never leaves an earlier "complete" over newer files. Dataset indexes are derived from those markers and
rebuilt by every run, so a killed run can never lose an asset from them.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import LayoutError
from ..imageio import write_text_atomic

LAYOUT_VERSION = 2

__all__ = ["LAYOUT_VERSION", "LayoutError", "AssetFolder", "dumps", "write_json", "read_json", "write_jsonl",
           "read_jsonl"]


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


def read_jsonl(path: Path) -> list[dict]:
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
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise LayoutError(f"{path}: line {i} is not valid JSON ({e})") from None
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

    def meta(self) -> dict:
        return read_json(self.meta_path)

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
