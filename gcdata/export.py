"""`gcdata export DATASET --format webdataset|hf --out SHARDS`: a pairs or render folder as shards a training job
streams (few large files instead of ~70 small ones per asset).

::

    SHARDS/
      train/train-00000.tar ...        webdataset: one sample per pair (or per view of a render), members
                                       KEY.FIELD.EXT; or train/train-00000.parquet (Hugging Face: one row per sample)
      val/..., test/...                the dataset's splits.json decides the split of each asset (without one,
                                       every asset is in train)
      manifest.json                    what was exported: kind, format, settings, per shard its samples, bytes,
                                       sha256 and identity; rewritten after each shard
      README.md                        the dataset card (gcdata.card), Hugging Face YAML header

One sample of a pairs dataset holds every file ``PairDataset`` reads for that pair: ``warped_rgb``, ``anchor_rgb``,
``target_rgb``, ``anchor_mask``, ``target_mask`` (and ``edit_mask`` on edit pairs) as the stored PNG bytes
(``images: png``, the default) or, for webdataset, as the decoded 8-bit arrays in ``.npy`` (``images: npy``: no PNG
decoding when read -- the reader's time is then mostly PairDataset's compositing -- at 2x the shard size);
``warped_depth``, ``anchor_depth``, ``target_depth`` as float32 ``.npy`` (``depth: npy``, the default: a
DataLoader reads them 6x faster than it decodes EXR) or as the stored EXR bytes (``depth: exr``, ZIP-compressed,
lossless: 5x smaller tar shards); ``json`` = the pair's
``index.jsonl`` line (asset, view, step, task, edit, R, T, K, both c2w, the relative paths the files had).
:mod:`gcdata.stream` turns a sample back into exactly ``PairDataset``'s item. A render sample holds ``rgb.png``,
``mask.png``, ``depth``, ``normal`` (EXR or npy) and ``json`` (the view record of ``cameras.json`` plus the asset id).

Determinism: samples sorted by key inside a split, ``samples_per_shard`` per shard, tar headers fixed (mtime 0,
uid/gid 0, user/group ``gcdata``, mode 0444, USTAR: webdataset's ``TarWriter`` with these arguments), parquet
written with fixed options (zstd level 3, fixed row groups, no statistics): the same input gives the same bytes.
Resume: a shard is written atomically (hidden temporary name, renamed into place) and then recorded in
``manifest.json`` with its identity (a hash of the settings, its samples' index lines and the sha256 of each
asset's ``meta.json``); a re-run skips every shard whose file and record agree and writes the rest. A shard with a
damaged input file is not written: its failure names the file, the other shards go on, the exit status is 1.
"""
from __future__ import annotations

import hashlib
import io
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from .config import key, to_dict
from .errors import GcdataError, LayoutError, OutputError
from .imageio import atomic_path, ensure_dir, read_exr_channel, read_png, sweep_temp_files
from .layout import dumps, read_json, write_json
from .layout.pairs import PairsDir
from .layout.render import DEPTH_CHANNEL, NORMAL_CHANNEL, RenderDir

if TYPE_CHECKING:
    from .views import ViewFiles

FORMATS = ("webdataset", "hf")
DEPTH_FORMATS = ("exr", "npy")
IMAGE_FORMATS = ("png", "npy")
MANIFEST = "manifest.json"
SCHEMA = "gcdata-shards/1"
SHARD_SUFFIX = {"webdataset": ".tar", "hf": ".parquet"}
#: the image fields of a pair sample, in the order PairDataset reads them; depths separately
PAIR_IMAGES = ("warped_rgb", "anchor_rgb", "target_rgb", "anchor_mask", "target_mask", "edit_mask")
PAIR_DEPTHS = ("warped_depth", "anchor_depth", "target_depth")
RENDER_IMAGES = ("rgb", "mask")
RENDER_ARRAYS = ("depth", "normal")
#: fixed tar header fields (webdataset's TarWriter sets name, size, mtime, mode, uname, gname; uid/gid stay 0)
#: (an integer mtime: a float one would add a pax header to every member)
TAR_HEADER = {"user": "gcdata", "group": "gcdata", "mode": 0o444, "mtime": 0}
#: fixed parquet writer options (same rows -> same bytes with the same pyarrow)
PARQUET_OPTIONS = {"compression": "zstd", "compression_level": 3, "write_statistics": False, "use_dictionary": False,
                   "data_page_size": 1 << 20}
PARQUET_ROW_GROUP = 32


@dataclass
class ExportConfig:
    """``gcdata export``: shards of a pairs or render folder."""
    format: str = key("webdataset", help="webdataset (tar shards) or hf (Hugging Face Parquet shards with Image "
                                         "features)")
    samples_per_shard: int = key(256, help="samples (pairs, or views of a render) per shard; the last shard of a "
                                           "split holds the rest")
    depth: str = key("npy", help="depth (and normal) encoding: npy (float32 arrays: 6x faster to read than EXR, 5x "
                                 "larger in a tar, small in zstd Parquet) or exr (the stored files' bytes, lossless)")
    images: str = key("png", help="image and mask encoding: png (the stored files' bytes) or npy (webdataset only: "
                                  "the decoded 8-bit arrays, read without decoding, 2x larger shards)")
    force: bool = key(False, help="write every shard again although the manifest records it")

    def __post_init__(self):
        from .errors import ConfigError

        if self.format not in FORMATS:
            raise ConfigError(f"key 'format': must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if self.depth not in DEPTH_FORMATS:
            raise ConfigError(f"key 'depth': must be one of {', '.join(DEPTH_FORMATS)}, got {self.depth!r}")
        if self.images not in IMAGE_FORMATS:
            raise ConfigError(f"key 'images': must be one of {', '.join(IMAGE_FORMATS)}, got {self.images!r}")
        if self.images == "npy" and self.format != "webdataset":
            raise ConfigError("key 'images': npy is for --format webdataset (Hugging Face Image features hold the "
                              "PNG bytes)")
        if not (isinstance(self.samples_per_shard, int) and self.samples_per_shard >= 1):
            raise ConfigError(f"key 'samples_per_shard': must be an integer >= 1, got {self.samples_per_shard!r}")

    def output_settings(self) -> dict:
        d = to_dict(self)
        d.pop("force")
        if self.images == "png":  # (a key added later, at its default: shards made before keep their identity)
            d.pop("images")
        return d


@dataclass
class Sample:
    """One sample to export: its key (unique in the dataset, no '.' in its last component), split, metadata (the
    ``json`` member) and its files ({field: path relative to the dataset root})."""
    key: str
    split: str
    meta: dict
    files: dict[str, str]
    asset: str


@dataclass
class ExportSummary:
    out: Path
    kind: str = ""
    format: str = ""
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    samples: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed

    def text(self) -> str:
        lines = [f"warning: {w}" for w in self.warnings]
        lines += [f"FAILED {k}: {v}" for k, v in self.failed.items()]
        counts = ", ".join(f"{s} {n}" for s, n in self.samples.items())
        lines.append(f"{len(self.written)} shards written, {len(self.skipped)} already complete (skipped), "
                     f"{len(self.failed)} failed, in {self.seconds:.1f} s ({self.kind} -> {self.format}; samples: "
                     f"{counts}) -> {self.out}")
        return "\n".join(lines)


# -- what to export ------------------------------------------------------------------------------------------------
def dataset_kind(root: Path) -> str:
    """'pairs' (an index.jsonl) or 'render' (complete ASSET/cameras.json folders), else LayoutError naming it."""
    if not root.is_dir():
        raise LayoutError(f"{root}: no such folder (give a `gcdata simulate` or `gcdata render` output folder)")
    if PairsDir(root).index_path.is_file():
        return "pairs"
    if any((a.root / "cameras.json").is_file() for a in RenderDir(root).complete_assets()):
        return "render"
    raise LayoutError(f"{root}: neither a pairs folder (no index.jsonl) nor a render folder (no complete "
                      f"ASSET/meta.json with cameras.json)")


def _split_of(root: Path, assets: list[str]) -> tuple[dict[str, str], list[str]]:
    """{asset: split} from ROOT/splits.json (all 'train' without one) and warnings. A split file naming assets the
    dataset does not hold is a LayoutError naming the file and the assets."""
    from .splits import SPLITS_FILE, read_splits

    path = root / SPLITS_FILE
    if not path.is_file():
        return {a: "train" for a in assets}, []
    splits = read_splits(path)
    have = set(assets)
    named = {a: s for s, ids in splits.items() for a in ids}
    missing = sorted(a for a in named if a not in have)
    if missing:
        more = f" (and {len(missing) - 5} more)" if len(missing) > 5 else ""
        raise LayoutError(f"{path}: names assets that {root} does not hold complete: {', '.join(missing[:5])}{more}")
    left = sorted(a for a in assets if a not in named)
    warnings = [f"{path}: assets in no split, left out: {', '.join(left)}"] if left else []
    return {a: named[a] for a in assets if a in named}, warnings


def _key_part(s: str) -> str:
    """A key component: webdataset splits a member name at the first '.' of its last component."""
    return str(s).replace(".", "_").replace("/", "_")


def pair_samples(root: Path) -> tuple[list[Sample], dict[str, str], list[str]]:
    """The samples of a pairs dataset (one per index.jsonl line), the sha256 of each asset's meta.json, warnings."""
    lines = PairsDir(root).read_index()
    assets = sorted({l["asset"] for l in lines})
    split_of, warnings = _split_of(root, assets)
    out = []
    for l in lines:
        if l["asset"] not in split_of:
            continue
        meta = dict(l)
        if "K" not in meta:  # pairs written before the index carried the cameras
            meta.update(read_json(root / l["pose"]))
        files = {n: l[n] for n in PAIR_IMAGES + PAIR_DEPTHS if l.get(n)}
        kind = _key_part(l.get("edit") or l.get("task", "recon"))
        out.append(Sample(f"{l['asset']}/{kind}/step_{int(l['step']):02d}_{_key_part(l['view'])}",
                          split_of[l["asset"]], meta, files, l["asset"]))
    return out, _meta_hashes(root, assets), warnings


def render_samples(root: Path) -> tuple[list[Sample], dict[str, str], list[str]]:
    """The samples of a render dataset: one per view of every complete asset."""
    assets = RenderDir(root).complete_assets()
    split_of, warnings = _split_of(root, [a.asset_id for a in assets])
    out = []
    for a in assets:
        if a.asset_id not in split_of:
            continue
        for v in a.views():
            rec = v.to_dict()
            vf = cast("ViewFiles", v.files)  # a complete asset's views are rendered
            files = {"rgb": vf.rgb, "mask": vf.mask, "depth": vf.depth, "normal": vf.normal}
            files = {k: f"{a.asset_id}/{p}" for k, p in files.items() if p}
            out.append(Sample(f"{a.asset_id}/{_key_part(v.name)}", split_of[a.asset_id],
                              {"asset": a.asset_id, "view": v.name, **rec}, files, a.asset_id))
    return out, _meta_hashes(root, [a.asset_id for a in assets]), warnings


def _meta_hashes(root: Path, assets: list[str]) -> dict[str, str]:
    out = {}
    for a in assets:
        p = root / a / "meta.json"
        out[a] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else ""
    return out


# -- encoding one sample -------------------------------------------------------------------------------------------
def _npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(arr), allow_pickle=False)
    return buf.getvalue()


def _member_bytes(root: Path, rel: str, field_name: str, depth: str, images: str = "png") -> tuple[str, bytes]:
    """(extension, bytes) of one member; every file is decoded once, so a damaged one is named here
    (ImageReadError) and never reaches a shard."""
    p = root / rel
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise LayoutError(f"{p}: file not found (named by the dataset's index)") from None
    except OSError as e:
        raise LayoutError(f"{p}: cannot read ({e.strerror or e})") from None
    if p.suffix == ".png":
        img = read_png(p, data)  # exactly the array PairDataset reads from the file
        return ("png", data) if images == "png" else ("npy", _npy_bytes(img))
    channel = NORMAL_CHANNEL if field_name == "normal" else DEPTH_CHANNEL
    arr = read_exr_channel(p, channel, data)
    if depth == "exr":
        return "exr", data
    return "npy", _npy_bytes(np.asarray(arr, np.float32))


class _Cache:
    """The encoded members of the files last read: a pair's anchor files are the same for every pair of an asset."""

    def __init__(self, root: Path, depth: str, images: str = "png"):
        self.memo: dict[tuple[str, str], tuple[str, bytes]]
        self.root, self.depth, self.images, self.memo = root, depth, images, {}

    def get(self, rel: str, field_name: str) -> tuple[str, bytes]:
        k = (rel, field_name)
        if k not in self.memo:
            if len(self.memo) > 64:
                self.memo.clear()
            self.memo[k] = _member_bytes(self.root, rel, field_name, self.depth, self.images)
        return self.memo[k]


def _encode(sample: Sample, cache: _Cache) -> dict[str, tuple[str, bytes]]:
    return {f: cache.get(rel, f) for f, rel in sorted(sample.files.items())}


# -- writers -------------------------------------------------------------------------------------------------------
def _write_tar(path: Path, samples: list[Sample], cache: _Cache) -> None:
    """One webdataset shard. webdataset's TarWriter with fixed header fields: the same samples give the same bytes."""
    try:
        from webdataset import TarWriter
    except ImportError:
        raise GcdataError("--format webdataset needs the webdataset package: pip install 'garmentcrafter-toolkit[export]' "
                          "(or pip install webdataset)") from None
    encoded = [(s, _encode(s, cache)) for s in samples]  # decode everything before the file is opened
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f, TarWriter(f, encoder=False, **TAR_HEADER) as w:
            for s, members in encoded:
                obj = {"__key__": s.key, "json": dumps(s.meta).encode()}
                obj.update({f"{name}.{ext}": data for name, (ext, data) in members.items()})
                w.write(obj)


def hf_features(kind: str) -> dict:
    """The Hugging Face ``datasets`` features of a shard's columns (stored in the parquet schema's metadata, which
    ``datasets.load_dataset("parquet", ...)`` reads: images decode as PIL images)."""
    images = PAIR_IMAGES if kind == "pairs" else RENDER_IMAGES
    arrays = PAIR_DEPTHS if kind == "pairs" else RENDER_ARRAYS
    feats = {"__key__": {"dtype": "string", "_type": "Value"}, "asset": {"dtype": "string", "_type": "Value"},
             "view": {"dtype": "string", "_type": "Value"}, "json": {"dtype": "string", "_type": "Value"}}
    if kind == "pairs":
        feats.update({"task": {"dtype": "string", "_type": "Value"}, "edit": {"dtype": "string", "_type": "Value"},
                      "step": {"dtype": "int32", "_type": "Value"}})
    feats.update({n: {"_type": "Image"} for n in images})
    feats.update({n: {"dtype": "binary", "_type": "Value"} for n in arrays})
    feats["depth_encoding"] = {"dtype": "string", "_type": "Value"}
    return feats


def _write_parquet(path: Path, samples: list[Sample], cache: _Cache, kind: str, depth: str) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise GcdataError("--format hf needs pyarrow: pip install 'garmentcrafter-toolkit[export]' (or pip install "
                          "pyarrow)") from None
    feats = hf_features(kind)
    images = PAIR_IMAGES if kind == "pairs" else RENDER_IMAGES
    arrays = PAIR_DEPTHS if kind == "pairs" else RENDER_ARRAYS
    image_type = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    cols: dict[str, list] = {n: [] for n in feats}
    for s in samples:
        members = _encode(s, cache)
        cols["__key__"].append(s.key)
        cols["asset"].append(s.asset)
        cols["view"].append(s.meta["view"])
        cols["json"].append(dumps(s.meta))
        if kind == "pairs":
            cols["task"].append(s.meta.get("task", "recon"))
            cols["edit"].append(s.meta.get("edit", ""))
            cols["step"].append(int(s.meta["step"]))
        for n in images:  # the path is the file's place in the dataset, relative: no machine path
            cols[n].append({"bytes": members[n][1], "path": s.files[n]} if n in members else None)
        for n in arrays:
            cols[n].append(members[n][1] if n in members else None)
        cols["depth_encoding"].append(depth)
    types = {n: (image_type if feats[n]["_type"] == "Image" else
                 {"string": pa.string(), "binary": pa.binary(), "int32": pa.int32()}[feats[n]["dtype"]]) for n in feats}
    schema = pa.schema([(n, types[n]) for n in feats],
                       metadata={"huggingface": json.dumps({"info": {"features": feats}}, sort_keys=True)})
    table = pa.table({n: pa.array(cols[n], type=types[n]) for n in feats}, schema=schema)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, row_group_size=PARQUET_ROW_GROUP, **PARQUET_OPTIONS)


# -- the export ----------------------------------------------------------------------------------------------------
def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def plan_shards(samples: list[Sample], per_shard: int, fmt: str) -> dict[str, list[tuple[str, list[Sample]]]]:
    """{split: [(shard file relative to SHARDS, its samples)]}: samples sorted by key, ``per_shard`` each."""
    by_split: dict[str, list[Sample]] = {}
    for s in samples:
        by_split.setdefault(s.split, []).append(s)
    plan = {}
    for split in sorted(by_split):
        ss = sorted(by_split[split], key=lambda s: s.key)
        keys = [s.key for s in ss]
        if len(set(keys)) != len(keys):
            dup = sorted({k for k in keys if keys.count(k) > 1})[0]
            raise LayoutError(f"two samples share the key {dup!r} (the dataset's index lists one pair twice)")
        plan[split] = [(f"{split}/{split}-{i // per_shard:05d}{SHARD_SUFFIX[fmt]}", ss[i:i + per_shard])
                       for i in range(0, len(ss), per_shard)]
    return plan


def shard_identity(settings: dict, samples: list[Sample], meta_hashes: dict[str, str]) -> str:
    """What a shard's bytes depend on: the settings, its samples' metadata and files, each asset's meta.json."""
    doc = {"settings": settings, "samples": [[s.key, s.meta, s.files, meta_hashes.get(s.asset, "")] for s in samples]}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def check_output(out: Path) -> None:
    """OutputError unless ``out`` is (or can be) a folder."""
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: is a file, not a folder (give a folder for the shards with --out)")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{out}: cannot create the folder ({parent} is a file)")
            break


def export_dataset(dataset: str | Path, out: str | Path, cfg: ExportConfig, show_progress: bool = True,
                   command: str | None = None) -> ExportSummary:
    """Export ``dataset`` (a pairs or render folder) to shards under ``out``; see the module docstring. Bad input
    (no dataset, a split file naming missing assets, an output that is a file) raises a GcdataError before anything is
    written; a damaged file fails its shard only."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    root, out = Path(dataset), Path(out)
    check_output(out)
    kind = dataset_kind(root)
    samples, meta_hashes, warnings = (pair_samples if kind == "pairs" else render_samples)(root)
    if not samples:
        raise LayoutError(f"{root}: no samples to export (no complete asset in any split)")
    plan = plan_shards(samples, cfg.samples_per_shard, cfg.format)
    ensure_dir(out)
    sweep_temp_files(out, recursive=False)  # what a killed export left: a manifest or card write in flight
    for split in plan:
        sweep_temp_files(out / split, recursive=False)  # ... and a shard in flight
    settings = {**cfg.output_settings(), "kind": kind}
    manifest_path = out / MANIFEST
    old: dict[str, dict] = {}
    if manifest_path.is_file() and not cfg.force:
        try:
            doc = read_json(manifest_path)
            old = {r["file"]: r for sp in doc.get("splits", {}).values() for r in sp.get("shards", [])}
        except (LayoutError, AttributeError, KeyError, TypeError):
            old = {}
    summary = ExportSummary(out, kind, cfg.format, warnings=warnings,
                            samples={s: sum(len(x) for _, x in v) for s, v in plan.items()})
    records: dict[str, dict] = {}
    cache = _Cache(root, cfg.depth, cfg.images)
    bar = tqdm(total=sum(len(v) for v in plan.values()), desc="shards", unit="shard", disable=not show_progress,
               file=sys.stderr, dynamic_ncols=True)

    def manifest() -> dict:
        return {"schema": SCHEMA, "kind": kind, "format": cfg.format, "settings": settings,
                "dataset": root.resolve().name, "tar_header": TAR_HEADER if cfg.format == "webdataset" else None,
                "parquet": {**PARQUET_OPTIONS, "row_group_size": PARQUET_ROW_GROUP} if cfg.format == "hf" else None,
                "splits": {split: {"samples": summary.samples[split],
                                   "shards": [records[f] for f, _ in shards if f in records]}
                           for split, shards in plan.items()}}

    try:
        for split, shards in plan.items():
            for rel, ss in shards:
                ident = shard_identity(settings, ss, meta_hashes)
                path = out / rel
                rec = old.get(rel)
                if rec and rec.get("identity") == ident and path.is_file() and path.stat().st_size == rec.get("bytes"):
                    records[rel] = rec
                    summary.skipped.append(rel)
                    bar.update(1)
                    continue
                try:
                    if cfg.format == "webdataset":
                        _write_tar(path, ss, cache)
                    else:
                        _write_parquet(path, ss, cache, kind, cfg.depth)
                except GcdataError as e:
                    summary.failed[rel] = str(e)
                    tqdm.write(f"FAILED {rel}: {e}", file=sys.stderr)
                    if path.is_file():  # an older shard under this name holds other samples now
                        path.unlink()
                    bar.update(1)
                    continue
                records[rel] = {"file": rel, "samples": len(ss), "bytes": path.stat().st_size,
                                "sha256": _sha256(path), "identity": ident, "first": ss[0].key, "last": ss[-1].key}
                summary.written.append(rel)
                write_json(manifest_path, manifest())  # after each shard: a kill loses at most the one in flight
                bar.update(1)
    finally:
        bar.close()
    planned = {rel for shards in plan.values() for rel, _ in shards}
    for split_dir in sorted(p for p in out.iterdir() if p.is_dir()):  # shards of an earlier plan or format
        for suffix in sorted(set(SHARD_SUFFIX.values())):
            for p in split_dir.glob(f"{split_dir.name}-[0-9]*{suffix}"):
                if f"{split_dir.name}/{p.name}" not in planned:
                    p.unlink()
    write_json(manifest_path, manifest())
    from .card import write_card

    write_card(out, kind="shards", source=root, manifest=manifest(), command=command)
    summary.seconds = time.perf_counter() - t0
    return summary
