"""Compare two output trees (renders or pairs) file by file: which files are byte-identical, which differ and how.

    python benchmarks/compare_trees.py OLD NEW [--ignore-json-keys timings,versions]

Images that differ are decoded and their largest pixel difference printed; JSON files that differ list the keys
(dotted) whose values differ. Used to check that a restructuring keeps the outputs (issue 7: before/after).
Exit status 0 when every file present in both is identical and no file is missing from either.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def _json_diff(a, b, prefix="") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{prefix}{k} ({'only new' if k not in a else 'only old'})")
            else:
                out += _json_diff(a[k], b[k], f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".") or "(value)"]


def _decode(p: Path):
    from gcdata.imageio import read_exr, read_png

    if p.suffix == ".png":
        return read_png(p).astype(np.float64)
    if p.suffix == ".exr":
        return np.concatenate([np.atleast_3d(v) for _, v in sorted(read_exr(p).items())], axis=-1).astype(np.float64)
    return None


def compare(old: Path, new: Path, ignore: set[str]) -> dict:
    files_old = {p.relative_to(old) for p in old.rglob("*") if p.is_file()}
    files_new = {p.relative_to(new) for p in new.rglob("*") if p.is_file()}
    report = {"identical": [], "differ": {}, "only_old": sorted(map(str, files_old - files_new)),
              "only_new": sorted(map(str, files_new - files_old))}
    for rel in sorted(files_old & files_new):
        a, b = (old / rel).read_bytes(), (new / rel).read_bytes()
        if a == b:
            report["identical"].append(str(rel))
            continue
        how = "bytes differ"
        if rel.suffix in (".json", ".jsonl"):
            try:
                ja = [json.loads(l) for l in a.decode().splitlines() if l.strip()] if rel.suffix == ".jsonl" else json.loads(a)
                jb = [json.loads(l) for l in b.decode().splitlines() if l.strip()] if rel.suffix == ".jsonl" else json.loads(b)
                if rel.suffix == ".jsonl":
                    keys = sorted({k for x, y in zip(ja, jb) for k in _json_diff(x, y)})
                else:
                    keys = _json_diff(ja, jb)
                keys = [k for k in keys if k.split(".")[0] not in ignore]
                if not keys:
                    report["identical"].append(f"{rel} (except ignored keys)")
                    continue
                how = "keys differ: " + ", ".join(keys[:12]) + (" ..." if len(keys) > 12 else "")
            except (ValueError, UnicodeDecodeError):
                pass
        elif rel.suffix in (".png", ".exr"):
            try:
                da, db = _decode(old / rel), _decode(new / rel)
                how = (f"shape {da.shape} vs {db.shape}" if da.shape != db.shape else
                       f"pixels differ: max |diff| {np.abs(da - db).max():.4g}, {np.mean(np.any(da != db, axis=-1)):.2%} of pixels")
            except Exception as e:  # a file that does not decode is reported as such
                how = f"does not decode ({e})"
        report["differ"][str(rel)] = how
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--ignore-json-keys", default="timings", help="comma-separated top-level JSON keys to ignore")
    ap.add_argument("--list", action="store_true", help="list every differing file, not only a summary by kind")
    args = ap.parse_args(argv)
    r = compare(args.old, args.new, set(filter(None, args.ignore_json_keys.split(","))))
    print(f"{args.old} vs {args.new}: {len(r['identical'])} identical, {len(r['differ'])} differ, "
          f"{len(r['only_old'])} only in old, {len(r['only_new'])} only in new")
    groups: dict[str, list[str]] = {}
    for rel, how in r["differ"].items():
        kind = Path(rel).name if Path(rel).suffix in (".json", ".jsonl") else Path(rel).suffix
        groups.setdefault(f"{kind}: {how if Path(rel).suffix in ('.json', '.jsonl') else how.split(':')[0]}", []).append(rel)
    for g, rels in sorted(groups.items()):
        print(f"  differ  {len(rels):4d} x {g}" + ("" if not args.list else "\n    " + "\n    ".join(rels)))
    for name in ("only_old", "only_new"):
        kinds: dict[str, int] = {}
        for rel in r[name]:
            kinds[Path(rel).name if "/" not in rel or Path(rel).suffix in (".json", ".jsonl", ".glb", ".ply") else Path(rel).parent.name + "/"] = kinds.get(Path(rel).name if "/" not in rel or Path(rel).suffix in (".json", ".jsonl", ".glb", ".ply") else Path(rel).parent.name + "/", 0) + 1
        for k, n in sorted(kinds.items()):
            print(f"  {name.replace('_', ' ')} {n:4d} x {k}")
    return 0 if not r["differ"] and not r["only_old"] and not r["only_new"] else 1


if __name__ == "__main__":
    sys.exit(main())
