"""The dataset card: ``README.md`` at the root of every dataset the toolkit writes (render, pairs, shards), with the
Hugging Face card YAML header (``license``, ``pretty_name``, ``tags``, ``size_categories``, and for shards the
``configs`` that tell the Hub which files are which split).

``gcdata render``, ``gcdata simulate`` and ``gcdata export`` (re)write it at the end of each run from what the
dataset holds, so it is always derived state: counts (assets, views, pairs, shards per split), the garments with
their licences and provenance files where the input named them (an ``index.json`` listing ``path`` and ``license``
in the input root, the nearest ``PROVENANCE.md`` between the asset and the input root: :func:`source_record`),
render settings, lighting, splits, toolkit versions and the command that made it. Nothing in it is a machine path:
sources are relative to the input root; absolute paths in the command are reduced to their last component.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from . import __version__
from .imageio import write_text_atomic
from .layout import read_json

CARD = "README.md"


def source_record(path: Path, root: Path) -> dict:
    """What a dataset records of an asset file: its path relative to the input ``root`` (the file's name where it is
    not inside it), and, where the input says so, its licence (``root/index.json``: a list of {path, license}) and
    the nearest ``PROVENANCE.md`` (relative to the root) with the first line of its table row naming the asset's
    top folder, as attribution."""
    path, root = Path(path), Path(root)
    try:
        rel = path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        rel = path.name
    rec: dict = {"path": rel}
    index = root / "index.json"
    if index.is_file():
        try:
            entries = read_json(index)
        except Exception:  # noqa: BLE001 -- an input's own index that is not ours: no licence, not a failure
            entries = []
        for e in entries if isinstance(entries, list) else []:
            if isinstance(e, dict) and e.get("path") == rel and e.get("license"):
                rec["license"] = str(e["license"])
    folder = path.resolve().parent
    top = root.resolve()
    while True:
        prov = folder / "PROVENANCE.md"
        if prov.is_file():
            try:
                rec["provenance"] = prov.relative_to(top).as_posix()
            except ValueError:
                rec["provenance"] = prov.name
            first = rel.split("/")[0]
            for line in prov.read_text(encoding="utf-8", errors="replace").splitlines():
                if line.startswith("|") and (first + "/") in line:
                    rec["attribution"] = " ".join(line.strip("| ").split())
                    break
            break
        if folder == top or folder.parent == folder or top not in folder.parents:
            break
        folder = folder.parent
    return rec


def portable_command(argv: list[str] | None = None) -> str:
    """The command line that made a dataset, without machine paths (absolute arguments reduced to their name)."""
    argv = list(sys.argv if argv is None else argv)
    if argv:
        argv[0] = Path(argv[0]).name
    out = []
    for a in argv:
        if os.path.isabs(a):
            a = Path(a).name
        out.append(a if a and not any(c in a for c in " '\"$") else repr(a))
    return " ".join(out)


def _size_category(n: int) -> str:
    for bound, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"), (1_000_000, "100K<n<1M")):
        if n < bound:
            return name
    return "1M<n<10M"


def _asset_metas(root: Path) -> dict[str, dict]:
    out = {}
    for p in sorted(root.glob("*/meta.json")):
        try:
            m = read_json(p)
        except Exception:  # noqa: BLE001 -- a damaged marker: the asset is not counted
            continue
        if isinstance(m, dict) and m.get("status") == "complete":
            out[p.parent.name] = m
    return out


def _yaml_list(name: str, items: list[str]) -> list[str]:
    return [f"{name}:"] + [f"- {i}" for i in items]


def card_text(root: Path, kind: str, source: Path | None = None, manifest: dict | None = None,
              command: str | None = None) -> str:
    """The card of dataset ``root`` of ``kind`` (render, pairs, shards: then ``source`` is the exported folder and
    ``manifest`` the shard manifest)."""
    from .splits import SPLITS_FILE, read_splits

    data_root = Path(source) if kind == "shards" and source is not None else Path(root)
    metas = _asset_metas(data_root)
    # pairs folders record the render's source and settings per asset (render_source, render_settings)
    sources: dict[str, Any] = {a: m.get("source") or m.get("render_source") or {} for a, m in metas.items()}
    licences = sorted({s.get("license") for s in sources.values() if s.get("license")})
    licence = licences[0].lower() if len(licences) == 1 else "other"
    splits = None
    if (data_root / SPLITS_FILE).is_file():
        try:
            splits = read_splits(data_root / SPLITS_FILE)
        except Exception:  # noqa: BLE001
            splits = None
    data_kind = (manifest or {}).get("kind", kind)
    n_pairs = None
    if data_kind == "pairs" and (data_root / "index.jsonl").is_file():
        n_pairs = sum(1 for line in (data_root / "index.jsonl").read_text(encoding="utf-8").splitlines() if line.strip())
    n_views = sum(len(m.get("views", [])) for m in metas.values()) if data_kind == "render" else None
    n = n_pairs if n_pairs is not None else (n_views or len(metas))
    header = ["---", f"license: {licence}", f"pretty_name: GarmentCrafter {data_kind} dataset ({data_root.name})"]
    header += _yaml_list("tags", ["garments", "3d", "novel-view-synthesis", "gcdata"])
    header += _yaml_list("task_categories", ["image-to-3d"])
    header += _yaml_list("size_categories", [_size_category(n)])
    if kind == "shards" and manifest:
        ext = "parquet" if manifest.get("format") == "hf" else "tar"
        header += ["configs:", "- config_name: default", "  data_files:"]
        for split in manifest.get("splits", {}):
            header += [f"  - split: {split}", f"    path: {split}/*.{ext}"]
    header.append("---")
    body = [f"# GarmentCrafter {data_kind} dataset: {data_root.name}", ""]
    what = {"render": "ground-truth renders (`gcdata render`): RGB (8-bit sRGB, straight alpha), exact z-depth, masks, "
                      "normals, cameras (cameras.json, nerfstudio transforms.json) and the normalised mesh per asset",
            "pairs": "training pairs for progressive novel-view synthesis (`gcdata simulate`): warped partial view, anchor "
                     "view, relative pose and ground truth, for images and depth; `index.jsonl` lists them"}[data_kind]
    body.append(f"Made by the GarmentCrafter toolkit (`gcdata` {__version__}): {what}.")
    if kind == "shards" and manifest:
        fmt = manifest.get("format")
        body += ["", f"This folder holds it as {'webdataset tar' if fmt == 'webdataset' else 'Hugging Face Parquet'} "
                     f"shards (`gcdata export`); `manifest.json` lists every shard with its samples and sha256. "
                     f"Read them with `gcdata.stream.ShardStream(FOLDER, split=...)` (items equal "
                     f"`gcdata.dataset.PairDataset`'s; `batch_size=B` for batches made by the stream)" +
                 (", or `datasets.load_dataset(\"parquet\", data_files=...)`." if fmt == "hf" else ".")]
    body += ["", "## Counts", "", "| what | count |", "| --- | --- |", f"| garments (assets) | {len(metas)} |"]
    if n_views is not None:
        body.append(f"| views | {n_views} |")
    if n_pairs is not None:
        body.append(f"| pairs | {n_pairs} |")
    if kind == "shards" and manifest:
        for split, rec in manifest.get("splits", {}).items():
            body.append(f"| {split}: samples / shards | {rec.get('samples')} / {len(rec.get('shards', []))} |")
    if splits is not None:
        body += ["", "## Splits", "", "By asset (`splits.json`, `gcdata split`): " +
                 ", ".join(f"{s} {len(ids)}" for s, ids in splits.items()) + "."]
    else:
        body += ["", "## Splits", "", "No `splits.json`: every asset is in `train`."]
    body += ["", "## Garments", "", "| asset | source (relative to the input root) | sha256 | licence | provenance |",
             "| --- | --- | --- | --- | --- |"]
    attributions: dict[str, str] = {}
    for a, s in sources.items():
        sha = (s.get("sha256") or "")[:12]
        body.append(f"| {a} | {s.get('path') or Path(s.get('given') or '').name} | {sha} | {s.get('license', 'unknown')} | "
                    f"{s.get('provenance', '')} |")
        if s.get("attribution"):
            attributions[s.get("provenance", "")] = s["attribution"]
    if attributions:
        body += ["", "Attribution, from the input's provenance files:", ""]
        body += [f"- {p}: {t}" for p, t in sorted(attributions.items())]
    first = next(iter(metas.values()), {})
    settings = first.get("settings") if data_kind == "render" else first.get("render_settings")
    lighting = first.get("lighting") if data_kind == "render" else first.get("render_lighting")
    if settings:
        keys = ("resolution", "spp", "sampler", "fov_deg", "camera_distance", "trajectories", "random_views",
                "zigzag_step_deg", "lighting", "random_lighting", "seed")
        body += ["", "## Render settings", "", ", ".join(f"{k}: {settings[k]}" for k in keys if k in settings) + "."]
    if lighting:
        body += ["", f"Lighting: {lighting.get('kind', lighting.get('name', ''))} "
                     f"({', '.join(f'{k} {v}' for k, v in sorted(lighting.items()) if not isinstance(v, (dict, list)))})."]
    if data_kind == "pairs" and first.get("settings"):
        body += ["", "## Simulation settings", "", ", ".join(f"{k}: {v}" for k, v in sorted(first["settings"].items())
                                                              if not isinstance(v, (dict, list))) + "."]
    versions = {**(first.get("render_versions") or {}), **(first.get("versions") or {})}
    versions.setdefault("gcdata", __version__)
    body += ["", "## Toolkit versions", "", ", ".join(f"{k} {v}" for k, v in sorted(versions.items())) + "."]
    body += ["", "## Made by", "", "```text", command or portable_command(), "```", "",
             "Conventions (axes, depth, units): the toolkit's docs/conventions.md. Depth is z-depth in normalised "
             "units (the garment's largest extent is 1), 0 on background.", ""]
    return "\n".join(header + body)


def write_card(root: str | Path, kind: str, source: str | Path | None = None, manifest: dict | None = None,
               command: str | None = None) -> Path:
    """(Re)write ``ROOT/README.md`` (atomically); returns its path."""
    path = Path(root) / CARD
    write_text_atomic(path, card_text(Path(root), kind, Path(source) if source else None, manifest, command))
    return path


def refresh_card(root: str | Path) -> Path | None:
    """Rewrite an existing card of a render or pairs folder after something changed what it states (``gcdata split``
    writes ``splits.json``), keeping the command that made the dataset; None where the folder has no card."""
    path = Path(root) / CARD
    if not path.is_file():
        return None
    text = path.read_text(encoding="utf-8")
    made = text.split("## Made by", 1)[-1]
    command = made.split("```text\n", 1)[-1].split("\n```", 1)[0] if "```text\n" in made else None
    kind = "pairs" if (Path(root) / "index.jsonl").is_file() else "render"
    return write_card(root, kind, command=command)
