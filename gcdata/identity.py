"""Asset identity: a readable id for the folder an asset is written to, and a content key for its randomness.

* :func:`content_key` -- SHA-256 of the asset file's bytes. It seeds every random draw of the asset
  (:mod:`gcdata.seeding`) and tells whether an output folder already holds *this* asset, so neither the data nor
  the resume decision depends on the id, the batch, or the directory a command ran in.
* :func:`assign_ids` -- readable, distinct ids for a batch: the file stem (``shirt`` from ``shirt.obj``), the
  folder's name where the stem says nothing (``jacket`` from ``jacket/mesh.obj``), with the format for non-OBJ
  files (``shirt_glb``). Ids that would still be equal get the folders that tell them apart
  (``a__9_jacket``, ``b__9_jacket``). Any Unicode name stays readable; only characters that cannot be in a file
  name are replaced.
"""
from __future__ import annotations

import hashlib
import os
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

#: File stems (and folder names) that say nothing about the garment, compared case-insensitively.
GENERIC_NAMES = frozenset({
    "mesh", "meshes", "model", "models", "model_normalized", "scene", "object", "objects", "obj", "garment", "garments",
    "cloth", "clothes", "clothing", "untitled", "default", "export", "exported", "output", "out", "base", "geometry",
    "asset", "assets", "file", "data", "item", "shape", "main", "final", "new", "textured", "mesh_textured", "scan",
    "raw", "source", "src", "usd", "glb", "gltf", "ply", "texture", "textures",
})
_UNSAFE = re.compile(r'[\x00-\x1f\x7f/\\:*?"<>|\s]+')


def sanitize(name: str) -> str:
    """``name`` as a folder name: NFC-normalised, characters no file system allows (and white space) replaced by
    ``_``, no leading dot; letters of every script are kept."""
    s = _UNSAFE.sub("_", unicodedata.normalize("NFC", name)).strip("_")
    s = s.lstrip(".").rstrip(". ")
    return s or "asset"


def _generic(name: str) -> bool:
    n = name.lower()
    return n in GENERIC_NAMES or n.isdigit() or len(n) <= 1


def _name_parts(path: Path) -> tuple[str, str, bool]:
    """(readable base, format suffix or '', whether the base is a folder's name)."""
    base, from_folder = path.stem, False
    if _generic(base):
        for parent in list(path.resolve().parents)[:3]:
            if parent.name and not _generic(parent.name):
                base, from_folder = parent.name, True
                break
    suffix = path.suffix.lower().lstrip(".")
    return sanitize(base), ("" if suffix == "obj" else f"_{suffix}"), from_folder


def readable_id(path: Path) -> str:
    """The id of one asset file on its own (see the module docstring)."""
    base, suffix, _ = _name_parts(Path(path))
    return base + suffix


def assign_ids(paths: list[Path]) -> dict[Path, str]:
    """Readable ids for a batch, distinct wherever the files are distinct (see the module docstring). Equal ids are
    left only for names that differ in nothing but replaced characters; callers treat those as a collision."""
    paths = [Path(p) for p in paths]
    ids = {p: readable_id(p) for p in paths}
    groups: dict[str, list[Path]] = {}
    for p, i in ids.items():
        groups.setdefault(i, []).append(p)
    for i, group in groups.items():
        if len(group) < 2:
            continue
        resolved = [p.resolve() for p in group]
        common = Path(os.path.commonpath([str(r.parent) for r in resolved]))
        for p, r in zip(group, resolved):
            base, suffix, from_folder = _name_parts(p)
            dirs = list(r.parent.relative_to(common).parts)
            if from_folder and dirs and sanitize(dirs[-1]) == base:
                dirs = dirs[:-1]  # the folder already names it
            if from_folder and not dirs:
                ids[p] = f"{base}__{sanitize(r.stem)}{suffix}"  # two generic files in one garment's folder
            else:
                ids[p] = "__".join([sanitize(d) for d in dirs] + [base]) + suffix
    return ids


def content_key(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of the file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(frozen=True)
class AssetSource:
    """Where an asset came from, as recorded in its outputs (``meta.json`` -> ``source``, ``index.json``): its path
    relative to the input root (the folder given on the command line; the file's name when a file was given) and its
    content key, plus the licence and provenance file the input names (:func:`gcdata.card.source_record`). No machine
    path is recorded: a dataset moves without carrying where it was made. ``given`` and ``absolute`` stay in memory
    only (messages, the check that a folder holds the same file)."""

    given: str
    absolute: str
    sha256: str
    record: tuple = ()  # (key, value) pairs of the recorded fields beyond sha256: path, license, provenance, ...

    @classmethod
    def of(cls, path: str | os.PathLike, root: str | os.PathLike | None = None) -> "AssetSource":
        from .card import source_record

        p = Path(path)
        rec = source_record(p, Path(root) if root is not None else p.parent)
        return cls(str(p), str(p.resolve()), content_key(p), tuple(sorted(rec.items())))

    @property
    def path(self) -> str:
        """The path relative to the input root, as recorded."""
        return dict(self.record).get("path", Path(self.given).name)

    @property
    def location_key(self) -> str:
        """A hash of the absolute path, not the path: on the machine that rendered it, it tells a source edited in
        place (same key) from another file under the same id (a collision), and it shows nothing of that machine."""
        return hashlib.sha256(self.absolute.encode("utf-8", "surrogateescape")).hexdigest()[:16]

    def to_dict(self) -> dict:
        return {**dict(self.record), "sha256": self.sha256, "location_key": self.location_key}
