"""Test-set manifests: every file of a folder of garment assets with its sha256 and size, the assets they make up,
their licence and attribution, and optionally where each file can be downloaded. A second lab checks that it
scores the same files (:func:`verify`), or fetches them (:func:`fetch`: resumed, verified, never fetched twice).

Schema ``gcdata-manifest/1`` (JSON)::

    {"schema", "name", "protocol": {...} or null (gceval's, when made by `gceval benchmark create`),
     "licence": {"licence", "attribution"} (flags), "files": [{"path", "sha256", "size", "url"?}],
     "assets": {ASSET: {"file", "files": [paths], "licence_files": [LICENSE/PROVENANCE beside it]}}}

Paths are relative, with ``/``; hidden files and folders (a leading dot: also a download in progress) are not part
of a test set. ``gceval benchmark create`` writes manifests, ``gceval run --benchmark`` checks them,
``gcdata fetch`` downloads them.
"""
from __future__ import annotations

import hashlib
import json
import os
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

from .errors import GcdataError

SCHEMA = "gcdata-manifest/1"
LICENCE_NAMES = ("LICENSE", "LICENCE", "COPYING", "PROVENANCE", "README")
CHUNK = 1 << 20


class ManifestError(GcdataError):
    """A manifest that cannot be read, or files that do not match it (the message names them)."""


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def tree_files(root: Path) -> list[str]:
    """Every regular file under ``root`` as a relative ``/`` path, hidden ones left out, sorted."""
    out = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if not f.startswith("."):
                out.append(Path(dirpath, f).relative_to(root).as_posix())
    return sorted(out)


def _licence_files(rel_asset: str, files: list[str]) -> list[str]:
    """LICENSE/PROVENANCE/... files in the asset's folder or any folder above it, up to the root."""
    parents = {Path(rel_asset).parent, *Path(rel_asset).parents}
    return [f for f in files if Path(f).parent in parents and Path(f).stem.upper().split("-")[0] in LICENCE_NAMES]


def build_manifest(root: str | Path, name: str, protocol: dict | None = None, licence: str | None = None,
                   attribution: str | None = None, base_url: str | None = None) -> dict:
    """The manifest of every file under ``root`` (see the module docstring). An asset's files: its folder's files
    when the folder holds that asset alone, else the files beside it that share its stem (OBJ + MTL + PNG)."""
    from .exchange import find_assets
    from .identity import assign_ids

    root = Path(root)
    if not root.is_dir():
        raise ManifestError(f"{root}: no such folder")
    files = tree_files(root)
    if not files:
        raise ManifestError(f"{root}: no files")
    paths = find_assets(root)
    if not paths:
        raise ManifestError(f"{root}: no garment assets")
    ids = assign_ids(paths)
    by_folder: dict[Path, list[Path]] = {}
    for p in paths:
        by_folder.setdefault(p.parent, []).append(p)
    assets = {}
    for p in paths:
        rel = p.relative_to(root).as_posix()
        folder = p.parent.relative_to(root)
        if len(by_folder[p.parent]) == 1 and p.parent != root:
            mine = [f for f in files if Path(f).is_relative_to(folder)]
        else:
            mine = [f for f in files if Path(f).parent == folder and Path(f).stem.startswith(p.stem)]
        assets[ids[p]] = {"file": rel, "files": mine, "licence_files": _licence_files(rel, files)}
    entries = []
    for f in files:
        e = {"path": f, "sha256": sha256_file(root / f), "size": (root / f).stat().st_size}
        if base_url:
            e["url"] = base_url.rstrip("/") + "/" + urllib.parse.quote(f)
        entries.append(e)
    return {"schema": SCHEMA, "name": name, "protocol": protocol,
            "licence": {"licence": licence, "attribution": attribution}, "files": entries,
            "assets": dict(sorted(assets.items()))}


def manifest_bytes(doc: dict) -> bytes:
    return (json.dumps(doc, indent=1, sort_keys=True, ensure_ascii=False) + "\n").encode()


def read_hashed_json(path: str | Path, error=None, what: str = "file"):
    """(the JSON document of ``path``, sha256 of its bytes): what a run records of an input file it depends on.
    ``error`` (default ManifestError) names the file for a missing or unparsable one."""
    error = error or ManifestError
    p = Path(path)
    if not p.is_file():
        raise error(f"{p}: {what} not found")
    data = p.read_bytes()
    try:
        return json.loads(data), hashlib.sha256(data).hexdigest()
    except (ValueError, UnicodeDecodeError) as e:
        raise error(f"{p}: not JSON ({e})") from None


def read_manifest(path: str | Path) -> tuple[dict, str]:
    """(manifest, sha256 of its bytes); ManifestError naming the file for anything malformed, including a path
    that would leave the folder it describes."""
    p = Path(path)
    doc, sha = read_hashed_json(p, ManifestError, "manifest")
    if not isinstance(doc, dict) or doc.get("schema") != SCHEMA or not isinstance(doc.get("files"), list):
        raise ManifestError(f"{p}: not a {SCHEMA} manifest (schema, files)")
    for i, e in enumerate(doc["files"]):
        ok = isinstance(e, dict) and isinstance(e.get("path"), str) and isinstance(e.get("sha256"), str) and \
            len(e["sha256"]) == 64 and isinstance(e.get("size"), int) and not isinstance(e["size"], bool) and \
            e["size"] >= 0
        if not ok:
            raise ManifestError(f"{p}: files[{i}] needs path, sha256 (64 hex digits) and size")
        rel = Path(e["path"])
        if rel.is_absolute() or ".." in rel.parts or "\\" in e["path"] or not e["path"] or \
                any(part.startswith(".") for part in rel.parts):
            raise ManifestError(f"{p}: files[{i}]: {e['path']!r} is not a plain relative path inside the test set")
        if "url" in e and not (isinstance(e["url"], str) and e["url"].split(":", 1)[0] in ("http", "https")):
            raise ManifestError(f"{p}: files[{i}]: url must be http(s), got {e.get('url')!r}")
    return doc, sha


def verify(doc: dict, root: str | Path, where: str = "manifest") -> None:
    """Refuse ``root`` unless its files are exactly the manifest's: each missing, extra or changed file is named."""
    root = Path(root)
    if not root.is_dir():
        raise ManifestError(f"{root}: no such folder (the test set of {where})")
    want = {e["path"]: e for e in doc["files"]}
    have = set(tree_files(root))
    problems = [f"{root / f}: missing" for f in sorted(set(want) - have)]
    problems += [f"{root / f}: not in the manifest" for f in sorted(have - set(want))]
    for f in sorted(set(want) & have):
        p, e = root / f, want[f]
        size = p.stat().st_size
        if size != e["size"]:
            problems.append(f"{p}: changed ({size} bytes, the manifest says {e['size']})")
        elif sha256_file(p) != e["sha256"]:
            problems.append(f"{p}: changed (sha256 differs from the manifest's {e['sha256'][:12]}...)")
    if problems:
        shown = "; ".join(problems[:10]) + (f"; and {len(problems) - 10} more" if len(problems) > 10 else "")
        raise ManifestError(f"{root} does not match {where} ({len(problems)} file"
                            f"{'s' if len(problems) != 1 else ''}): {shown}")


# -- fetch -----------------------------------------------------------------------------------------------------------
@dataclass
class FetchSummary:
    fetched: list[str] = field(default_factory=list)
    verified: list[str] = field(default_factory=list)  # already there with the right hash: not fetched again
    resumed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed

    def text(self) -> str:
        lines = [f"{len(self.fetched)} fetched ({len(self.resumed)} resumed), {len(self.verified)} already there "
                 f"and verified, {len(self.failed)} failed"]
        lines += [f"  FAILED {k}: {v}" for k, v in self.failed.items()]
        return "\n".join(lines)


def partial_path(final: Path) -> Path:
    """Where a download in progress lives: hidden beside its final name, so nothing half-written is under it."""
    return final.with_name(f".{final.name}.part")


def _download(url: str, part: Path, size: int, timeout: float) -> bool:
    """Append the rest of ``url`` to ``part`` (a Range request when part of it is there); True if it resumed."""
    import urllib.request

    have = part.stat().st_size if part.exists() else 0
    if have >= size:
        part.unlink()
        have = 0
    req = urllib.request.Request(url, headers={"Range": f"bytes={have}-"} if have else {})
    import http.client

    with urllib.request.urlopen(req, timeout=timeout) as resp:
        resumed = have > 0 and resp.status == 206
        with open(part, "ab" if resumed else "wb") as fh:
            while fh.tell() <= size:
                try:
                    block = resp.read(1 << 16)
                except http.client.IncompleteRead as e:  # the connection ended early: keep what came, to resume
                    fh.write(e.partial)
                    raise
                if not block:
                    break
                fh.write(block)
    return resumed


def fetch(manifest: str | Path, dest: str | Path, timeout: float = 60.0) -> FetchSummary:
    """Download the manifest's files that carry a URL into ``dest``: a verified file is never fetched again; a
    download in progress is kept hidden (:func:`partial_path`) and resumed by a Range request on the next call; a
    complete download whose size or sha256 differs is refused and removed; only a verified file is moved (atomically)
    under its final name. A file already there with another hash is refused, not overwritten."""
    import http.client
    import urllib.error

    doc, _ = read_manifest(manifest)
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = FetchSummary()
    for e in doc["files"]:
        rel, final = e["path"], dest / e["path"]
        if final.exists():
            if final.is_file() and final.stat().st_size == e["size"] and sha256_file(final) == e["sha256"]:
                out.verified.append(rel)
            else:
                out.failed[rel] = f"{final}: already there with another size or sha256; remove it to fetch it again"
            continue
        if not e.get("url"):
            out.failed[rel] = f"{final}: missing, and the manifest gives no URL for it"
            continue
        part = partial_path(final)
        part.parent.mkdir(parents=True, exist_ok=True)
        try:
            resumed = _download(e["url"], part, e["size"], timeout)
        except urllib.error.HTTPError as err:  # the server refused: nothing to resume
            out.failed[rel] = f"{e['url']}: HTTP {err.code} {err.reason}"
            continue
        except (urllib.error.URLError, http.client.HTTPException, OSError, TimeoutError) as err:
            have = part.stat().st_size if part.exists() else 0
            reason = getattr(err, "reason", None) or err
            out.failed[rel] = (f"{e['url']}: download interrupted after {have} of {e['size']} bytes "
                               f"({type(err).__name__}: {' '.join(str(reason).split())[:200]}); run again to resume")
            continue
        size = part.stat().st_size
        if size < e["size"]:  # the server ended the body early: kept, to resume
            out.failed[rel] = (f"{e['url']}: download interrupted after {size} of {e['size']} bytes (the connection "
                               "ended); run again to resume")
            continue
        digest = sha256_file(part) if size == e["size"] else None
        if digest != e["sha256"]:
            part.unlink()
            what = f"{size} bytes, the manifest says {e['size']}" if digest is None else \
                f"sha256 {digest[:12]}..., the manifest says {e['sha256'][:12]}..."
            out.failed[rel] = f"{e['url']}: wrong content ({what}); refused and removed"
            continue
        os.replace(part, final)
        out.fetched.append(rel)
        if resumed:
            out.resumed.append(rel)
    return out
