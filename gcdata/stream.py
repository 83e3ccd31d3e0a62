"""Stream the shards of ``gcdata export`` into training: a torch ``IterableDataset`` (when torch is installed:
``pip install 'garmentcrafter-toolkit[stream]'``; without it the same class iterates in plain Python).

``ShardStream(SHARDS, split="train", shuffle_buffer=256, seed=0)`` yields, for a pairs export, exactly the items
:class:`gcdata.dataset.PairDataset` gives for the same pairs (same keys, dtypes, shapes and values: it decodes the
stored bytes with PairDataset's own code), and for a render export one item per view (``rgb`` over the background,
``alpha``, ``depth``, ``mask``, ``normal``, ``K``, ``c2w`` (OpenCV axes), ``asset``, ``view``).

Who reads what: the split's shards (sorted by name) are shuffled per epoch by a generator seeded with ``seed`` and
the epoch (``set_epoch``), then dealt round-robin to the distributed ranks (``torch.distributed`` when initialised,
else the ``RANK``/``WORLD_SIZE`` environment, else one rank) and, within a rank, to the DataLoader workers: every
shard is read by exactly one worker of one rank per epoch. Each worker mixes its samples through a shuffle buffer of
``shuffle_buffer`` items drawn by a generator seeded with (seed, epoch, rank, worker), so a run is reproducible for a
given worker count. ``shuffle_buffer=0`` and ``shuffle_shards=False`` read in the stored order.

A worker that gets no shard (more workers x ranks than shards) yields nothing; give more, smaller shards
(``gcdata export --samples-per-shard``). torch is imported when this module is, never by the rest of the toolkit.
"""
from __future__ import annotations

import io
import os
import random
import tarfile
from pathlib import Path

import numpy as np

from .dataset import PairDataset
from .errors import LayoutError
from .export import MANIFEST
from .imageio import BACKGROUNDS, read_exr_channel, read_png
from .layout import read_json
from .layout.render import DEPTH_CHANNEL, NORMAL_CHANNEL
from .paths import confine

try:  # a DataLoader treats only IterableDataset subclasses as streams
    from torch.utils.data import IterableDataset as _Base
except ImportError:  # plain iteration still works
    _Base = object  # type: ignore[misc,assignment]  # the fallback base class where torch is absent


def _load_npy(name: str, data: bytes) -> np.ndarray:
    try:
        return np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, EOFError, OSError) as e:
        raise LayoutError(f"{name}: not a readable .npy member ({e})") from None


def _decode_array(name: str, ext: str, data: bytes, channel: str) -> np.ndarray:
    return _load_npy(name, data) if ext == "npy" else read_exr_channel(name, channel, data)


def _decode_image(name: str, ext: str, data: bytes) -> np.ndarray:
    """An image member: PNG bytes, or (``gcdata export --images npy``) the decoded 8-bit array."""
    return read_png(name, data) if ext == "png" else _load_npy(name, data)


class _PairDecoder(PairDataset):
    """PairDataset's item assembly (compositing, masks, layout, pose arrays) over one sample's bytes instead of a
    folder's files: the sample's ``json`` is its index line, and each path the line names is served from the shard."""

    def __init__(self, background: str, layout: str, threads: int = 1):  # noqa: D107 -- no folder: see decode()
        self.root = Path("<shard>")
        self.background, self.layout, self.threads = background, layout, max(1, int(threads))
        self.lines: list[dict] = []
        self._bg = np.asarray(BACKGROUNDS[background], np.float32)
        self._anchor_key = self._anchor = self._pool = None
        self._pid = os.getpid()
        self._files: dict[str, tuple[str, bytes]] = {}
        self._anchors: dict[tuple, dict] = {}
        self._rgb_memo: dict[int, tuple] = {}

    def _read(self, key_rel: tuple[str, str]):
        rel = key_rel[1]  # (index key, path): PairDataset's reader signature; the bytes come from the shard
        ext, data = self._files[rel]
        name = f"{self._label}:{rel}"
        if rel.endswith(".png"):  # the member's source file: an image (PNG or npy bytes) or a depth
            return _decode_image(name, ext, data)
        return _decode_array(name, ext, data, DEPTH_CHANNEL)

    def _pose(self, l: dict) -> dict:
        return l

    def _rgb(self, a: np.ndarray):
        """PairDataset's compositing; an anchor's result is kept with its decoded anchor (the same for every pair of
        an asset) and handed out as copies."""
        hit = self._rgb_memo.get(id(a))
        if hit is not None and hit[0] is a:
            return hit[1].copy(), hit[2].copy()
        rgb, alpha = super()._rgb(a)
        if self._anchor is not None and a is self._anchor.get("anchor_rgb"):
            self._rgb_memo[id(a)] = (a, rgb, alpha)
            while len(self._rgb_memo) > 8:
                self._rgb_memo.pop(next(iter(self._rgb_memo)))
            return rgb.copy(), alpha.copy()
        return rgb, alpha

    def decode(self, meta: dict, members: dict[str, tuple[str, bytes]], label: str) -> dict:
        self._label = label
        self._files = {meta[f]: m for f, m in members.items()}
        self.lines = [meta]
        # a shuffled stream interleaves assets: keep the decoded anchors of the last few (PairDataset keeps one)
        key = (meta["asset"], meta["anchor_rgb"])
        self._anchor_key, self._anchor = (key, self._anchors[key]) if key in self._anchors else (None, None)
        item = self[0]
        self._anchors[key] = self._anchor
        while len(self._anchors) > 8:
            self._anchors.pop(next(iter(self._anchors)))
        return item


def _decode_render(dec: _PairDecoder, meta: dict, members: dict[str, tuple[str, bytes]], label: str) -> dict:
    rgb, alpha = dec._rgb(_decode_image(f"{label}:rgb", *members["rgb"]))
    item = {"rgb": rgb, "alpha": dec._shape(alpha),
            "mask": dec._shape(_decode_image(f"{label}:mask", *members["mask"]) > 127),
            "depth": dec._shape(_decode_array(f"{label}:depth", *members["depth"], DEPTH_CHANNEL))}
    if "normal" in members:
        n = _decode_array(f"{label}:normal", *members["normal"], NORMAL_CHANNEL)
        item["normal"] = np.ascontiguousarray(np.moveaxis(n, -1, 0)) if dec.layout == "CHW" else n
    item.update({"K": np.asarray(meta["K"], np.float32), "c2w": np.asarray(meta["c2w_opencv"], np.float32),
                 "asset": meta["asset"], "view": meta["view"]})
    return item


def _tar_samples(path: Path):
    """(key, {field: (ext, bytes)}, meta) per sample of a webdataset tar (members KEY.FIELD.EXT, grouped by key)."""
    key: str | None
    members: dict[str, tuple[str, bytes]]
    meta: dict | None
    key, members, meta = None, {}, None
    try:
        # a shard is a plain (seekable) tar: its headers are read as the members are reached, and each member's
        # bytes in one read at its offset (the stream mode "r|" copied them through 10 KiB-1 MiB chunks: a quarter
        # of a sample's time)
        with open(path, "rb") as f, tarfile.open(fileobj=f, mode="r:") as tf:
            for ti in tf:
                if not ti.isfile():
                    continue
                base, name = ti.name.rsplit("/", 1) if "/" in ti.name else ("", ti.name)
                stem, _, rest = name.partition(".")
                k = f"{base}/{stem}" if base else stem
                f.seek(ti.offset_data)
                data = f.read(ti.size)
                if len(data) != ti.size:
                    raise EOFError(f"member {ti.name} cut short ({len(data)} of {ti.size} bytes)")
                if k != key:
                    if key is not None:
                        yield key, members, meta
                    key, members, meta = k, {}, None
                if rest == "json":
                    meta = __import__("json").loads(data)
                else:
                    field, _, ext = rest.rpartition(".")
                    members[field] = (ext, data)
    except (tarfile.TarError, OSError, EOFError) as e:
        raise LayoutError(f"{path}: not a readable tar shard ({e})") from None
    if key is not None:
        yield key, members, meta


def _parquet_samples(path: Path):
    import json

    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
    except Exception as e:  # noqa: BLE001 -- pyarrow raises several types for a damaged file
        raise LayoutError(f"{path}: not a readable parquet shard ({e})") from None
    for batch in pf.iter_batches(batch_size=16):
        for row in batch.to_pylist():
            meta = json.loads(row["json"])
            enc = row["depth_encoding"]
            members = {}
            for k, v in row.items():
                if v is None or k in ("__key__", "asset", "view", "json", "task", "edit", "step", "depth_encoding"):
                    continue
                members[k] = ("png", v["bytes"]) if isinstance(v, dict) else (enc, v)
            yield row["__key__"], members, meta


def _rank_world(rank: int | None, world: int | None) -> tuple[int, int]:
    if rank is not None and world is not None:
        return rank, world
    try:
        import torch.distributed as dist

        if dist.is_available() and dist.is_initialized():
            return dist.get_rank(), dist.get_world_size()
    except ImportError:
        pass
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1))


def _worker_info():
    try:
        from torch.utils.data import get_worker_info
    except ImportError:
        return None
    return get_worker_info()


def _worker() -> tuple[int, int]:
    info = _worker_info()
    return (info.id, info.num_workers) if info is not None else (0, 1)


class ShardStream(_Base):
    """Items of the shards of one split of a ``gcdata export`` folder (see the module docstring)."""

    def __init__(self, shards: str | Path, split: str = "train", shuffle_buffer: int = 256, seed: int = 0,
                 shuffle_shards: bool = True, background: str = "white", layout: str = "HWC",
                 rank: int | None = None, world_size: int | None = None, threads: int = 4):
        self.root = Path(shards)
        doc = read_json(self.root / MANIFEST)
        if split not in doc.get("splits", {}):
            raise LayoutError(f"{self.root / MANIFEST}: no split {split!r} (has {', '.join(doc.get('splits', {}))})")
        self.kind, self.format = doc["kind"], doc["format"]
        rec = doc["splits"][split]
        self.shards = sorted(r["file"] for r in rec["shards"])
        for f in self.shards:  # a manifest names its shards inside its folder, never elsewhere
            confine(self.root, f, f"{self.root / MANIFEST}: shard")
        self.samples = int(rec["samples"])
        missing = [f for f in self.shards if not (self.root / f).is_file()]
        if missing:
            raise LayoutError(f"{self.root / missing[0]}: shard listed in {MANIFEST} not found")
        self.split, self.shuffle_buffer, self.seed, self.shuffle_shards = split, int(shuffle_buffer), int(seed), shuffle_shards
        self.background, self.layout = background, layout
        self.rank, self.world_size, self.threads = rank, world_size, threads
        self.epoch = 0
        _PairDecoder(background, layout)  # checks background and layout now, not in a worker

    def set_epoch(self, epoch: int) -> None:
        """A new shard order and shuffle for each epoch (call it before iterating, as with DistributedSampler)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:  # the whole split; one rank/worker yields its share
        return self.samples

    def assigned_shards(self, rank: int, world: int, worker: int, workers: int) -> list[str]:
        """The shards (relative paths) worker ``worker`` of rank ``rank`` reads this epoch."""
        order = list(self.shards)
        if self.shuffle_shards:
            random.Random(f"{self.seed}/{self.epoch}/shards").shuffle(order)
        return order[rank * workers + worker::world * workers]

    def _samples(self, files: list[str]):
        read = _tar_samples if self.format == "webdataset" else _parquet_samples
        for f in files:
            yield from read(self.root / f)

    def __iter__(self):
        rank, world = _rank_world(self.rank, self.world_size)
        worker, workers = _worker()
        files = self.assigned_shards(rank, world, worker, workers)
        # as PairDataset: a sample's files decode on a few threads in a plain loop, one thread in a DataLoader worker
        in_worker = _worker_info() is not None
        dec = _PairDecoder(self.background, self.layout, threads=1 if in_worker else self.threads)
        decode = dec.decode if self.kind == "pairs" else (lambda m, mem, lab: _decode_render(dec, m, mem, lab))
        samples = self._samples(files)
        if self.shuffle_buffer > 1:
            samples = _shuffled(samples, self.shuffle_buffer,
                                random.Random(f"{self.seed}/{self.epoch}/{rank}/{worker}"))
        for key, members, meta in samples:
            if meta is None:
                raise LayoutError(f"{self.root}: sample {key!r} has no json member")
            yield decode(meta, members, key)


def _shuffled(items, size: int, rng: random.Random):
    """A shuffle buffer: hold ``size`` items, emit a random one as each new one arrives, then the rest in random
    order."""
    buf: list = []
    for x in items:
        if len(buf) < size:
            buf.append(x)
            continue
        i = rng.randrange(size)
        buf[i], x = x, buf[i]
        yield x
    rng.shuffle(buf)
    yield from buf
