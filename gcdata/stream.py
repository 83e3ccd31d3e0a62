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

Batches: ``ShardStream(..., batch_size=B)`` yields batches, not items -- the fields torch's default collation of B
items gives (arrays stacked on a first axis, ``step`` an int64 column, strings as lists), each sample written
straight into its slot (no item arrays to stack afterwards), in a DataLoader worker into one shared-memory segment
per batch (handed to the main process as one file descriptor). Use it with ``DataLoader(stream, batch_size=None)``;
in plain iteration the batches are numpy. Every worker's last batch may be short, and a batch holds one resolution.
``benchmarks/export_speed.py`` measures both ways against ``PairDataset``.

A worker that gets no shard (more workers x ranks than shards) yields nothing; give more, smaller shards
(``gcdata export --samples-per-shard``). torch is imported when this module is, never by the rest of the toolkit.
"""
from __future__ import annotations

import io
import itertools
import os
import random
import tarfile
from pathlib import Path

import numpy as np

from .dataset import LAYOUTS, PairDataset
from .errors import ConfigError, LayoutError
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
    """A ``.npy`` member as a read-only array over its bytes (no copy: the item, or its batch slot, copies it once)."""
    try:
        head = bytes(data[:12])  # the header alone is parsed from a copy: its length is at bytes 8-9 (v1) or 8-11
        if len(head) < 10 or head[:6] != b"\x93NUMPY":
            raise ValueError("no .npy magic")
        end = 10 + int.from_bytes(head[8:10], "little") if head[6] == 1 else 12 + int.from_bytes(head[8:12], "little")
        f = io.BytesIO(bytes(data[:end]))
        version = np.lib.format.read_magic(f)
        shape, fortran, dtype = (np.lib.format.read_array_header_1_0(f) if version == (1, 0)
                                 else np.lib.format.read_array_header_2_0(f))
        if dtype.hasobject:
            raise ValueError("object arrays are not stored in shards")
        count = int(np.prod(shape))
        a = np.frombuffer(data, dtype, count, offset=f.tell())
        return a.reshape(shape[::-1]).T if fortran else a.reshape(shape)
    except (ValueError, EOFError, OSError) as e:
        raise LayoutError(f"{name}: not a readable .npy member ({e})") from None


def _writable(a: np.ndarray) -> np.ndarray:
    """An item's own array: a read-only view of a member's bytes is copied."""
    return a if a.flags.writeable else a.copy()


def _decode_array(name: str, ext: str, data, channel: str) -> np.ndarray:
    """A depth or normal member (bytes or a view of a mapped shard): ``.npy`` viewed in place, EXR decoded."""
    return _load_npy(name, data) if ext == "npy" else read_exr_channel(name, channel, bytes(data))


def _decode_image(name: str, ext: str, data) -> np.ndarray:
    """An image member: PNG bytes, or (``gcdata export --images npy``) the decoded 8-bit array."""
    return read_png(name, bytes(data)) if ext == "png" else _load_npy(name, data)


class _PairDecoder(PairDataset):
    """PairDataset's item assembly (compositing, masks, layout, pose arrays) over one sample's bytes instead of a
    folder's files: the sample's ``json`` is its index line, and each path the line names is served from the shard."""

    def __init__(self, background: str, layout: str, threads: int = 1):  # noqa: D107 -- no folder: see decode()
        if background not in BACKGROUNDS:
            raise ConfigError(f"background must be one of {', '.join(BACKGROUNDS)}, got {background!r}")
        if layout not in LAYOUTS:
            raise ConfigError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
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
        if rel not in self._files:
            raise LayoutError(f"{self._label}: its json names {key_rel[0]} {rel!r}, a file the sample does not hold")
        ext, data = self._files[rel]
        name = f"{self._label}:{rel}"
        if rel.endswith(".png"):  # the member's source file: an image (PNG or npy bytes) or a depth
            return _decode_image(name, ext, data)
        return _decode_array(name, ext, data, DEPTH_CHANNEL)

    def _pose(self, l: dict) -> dict:
        return l

    def _rgb(self, a: np.ndarray, out: np.ndarray | None = None, alpha_out: np.ndarray | None = None):
        """PairDataset's compositing; an anchor's result is kept with its decoded anchor (the same for every pair of
        an asset) and handed out as copies (into ``out`` / ``alpha_out`` when given)."""
        hit = self._rgb_memo.get(id(a))
        if hit is None or hit[0] is not a:
            if self._anchor is None or a is not self._anchor.get("anchor_rgb"):
                return super()._rgb(a, out, alpha_out)
            hit = (a, *super()._rgb(a))
            self._rgb_memo[id(a)] = hit
            while len(self._rgb_memo) > 8:
                self._rgb_memo.pop(next(iter(self._rgb_memo)))
        if out is None:
            out = hit[1].copy()
        else:
            np.copyto(out, hit[1])
        if alpha_out is None:
            alpha_out = hit[2].copy()
        else:
            np.copyto(alpha_out, hit[2])
        return out, alpha_out

    def decode(self, meta: dict, members: dict[str, tuple[str, bytes]], label: str, out: dict | None = None) -> dict:
        """One sample's item; ``out``: the batch slot to write its arrays into (see PairDataset._assemble)."""
        self._label = label
        _require(label, meta, PAIR_KEYS)
        self._files = {meta[f]: m for f, m in members.items() if f in meta}
        self.lines = [meta]
        # a shuffled stream interleaves assets: keep the decoded anchors of the last few (PairDataset keeps one)
        key = (meta["asset"], meta["anchor_rgb"])
        self._anchor_key, self._anchor = (key, self._anchors[key]) if key in self._anchors else (None, None)
        raw = self._decoded(meta)
        if out is not None:
            for x in (*raw.values(), *self._anchor.values()):
                _check_slot(label, x.shape[:2], out["target_depth"].shape[-2:])
        item = self._assemble(meta, raw, out)
        self._anchors[key] = self._anchor
        while len(self._anchors) > 8:
            self._anchors.pop(next(iter(self._anchors)))
        return item


def _check_slot(label: str, hw: tuple, want: tuple) -> None:
    """A batch holds one resolution (``want``, H x W): name the sample that has another (numpy would only say 'could
    not broadcast')."""
    if tuple(hw) != tuple(want):
        raise LayoutError(f"{label}: a {hw[0]}x{hw[1]} sample in a batch of {want[0]}x{want[1]} ones; a batch needs "
                          f"one resolution (export each resolution to its own folder, or read without batch_size)")


# what a sample's json and members must hold (a shard written by another tool, or edited, is named, not a KeyError)
PAIR_KEYS = ("asset", "view", "step", "task", "warped_rgb", "warped_depth", "target_rgb", "target_depth",
             "target_mask", "anchor_rgb", "anchor_depth", "anchor_mask", "R", "T", "K", "anchor_c2w_opencv",
             "target_c2w_opencv")
RENDER_KEYS = ("asset", "view", "K", "c2w_opencv")
RENDER_MEMBERS = ("rgb", "mask", "depth")


def _require(label: str, have: dict, keys: tuple, what: str = "its json") -> None:
    missing = [k for k in keys if k not in have]
    if missing:
        raise LayoutError(f"{label}: {what} lacks {', '.join(missing)}")


def _decode_render(dec: _PairDecoder, meta: dict, members: dict[str, tuple[str, bytes]], label: str) -> dict:
    _require(label, meta, RENDER_KEYS)
    _require(label, members, RENDER_MEMBERS, "the sample's members")
    rgb, alpha = dec._rgb(_decode_image(f"{label}:rgb", *members["rgb"]))
    item = {"rgb": rgb, "alpha": dec._shape(alpha),
            "mask": dec._shape(_decode_image(f"{label}:mask", *members["mask"]) > 127),
            "depth": dec._shape(_writable(_decode_array(f"{label}:depth", *members["depth"], DEPTH_CHANNEL)))}
    if "normal" in members:
        n = _decode_array(f"{label}:normal", *members["normal"], NORMAL_CHANNEL)
        item["normal"] = np.ascontiguousarray(np.moveaxis(n, -1, 0)) if dec.layout == "CHW" else _writable(n)
    item.update({"K": np.asarray(meta["K"], np.float32), "c2w": np.asarray(meta["c2w_opencv"], np.float32),
                 "asset": meta["asset"], "view": meta["view"]})
    return item


def _tar_index(path: Path) -> list[tuple[str, int, int]]:
    """(member name, data offset, size) of each file member of a tar shard, in stored order (headers read by
    tarfile)."""
    out = []
    try:
        with tarfile.open(path, mode="r:") as tf:
            for ti in tf:
                if ti.isfile():
                    out.append((ti.name, ti.offset_data, ti.size))
    except (tarfile.TarError, OSError, EOFError) as e:
        raise LayoutError(f"{path}: not a readable tar shard ({e})") from None
    return out


def _tar_samples(path: Path, index_cache: dict | None = None):
    """(key, {field: (ext, bytes-like)}, meta) per sample of a webdataset tar (members KEY.FIELD.EXT, grouped by key).

    The shard is memory-mapped: a member is a view of the mapping, read from the page cache only when decoded (an
    anchor already decoded for its asset is never read again), with no copy for ``.npy`` members. The member index
    is kept in ``index_cache`` (by path, size and mtime), so a later epoch parses no tar header again."""
    import json
    import mmap

    try:
        st = path.stat()
        ident = (str(path), st.st_size, st.st_mtime_ns)
        index = index_cache.get(ident) if index_cache is not None else None
        if index is None:
            index = _tar_index(path)
            if index_cache is not None:
                index_cache[ident] = index
        with open(path, "rb") as f:
            mm = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if st.st_size else b""
    except OSError as e:
        raise LayoutError(f"{path}: not a readable tar shard ({e})") from None
    view = memoryview(mm)
    key: str | None
    members: dict[str, tuple[str, memoryview]]
    meta: dict | None
    key, members, meta = None, {}, None
    for name, offset, size in index:
        if offset + size > len(view):
            raise LayoutError(f"{path}: not a readable tar shard (member {name} cut short)")
        data = view[offset:offset + size]
        base, leaf = name.rsplit("/", 1) if "/" in name else ("", name)
        stem, _, rest = leaf.partition(".")
        k = f"{base}/{stem}" if base else stem
        if k != key:
            if key is not None:
                yield key, members, meta
            key, members, meta = k, {}, None
        if rest == "json":
            try:
                meta = json.loads(bytes(data))
            except ValueError as e:
                raise LayoutError(f"{path}: member {name} is not JSON ({e})") from None
        else:
            field, _, ext = rest.rpartition(".")
            members[field] = (ext, data)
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
                 rank: int | None = None, world_size: int | None = None, threads: int = 4,
                 batch_size: int | None = None):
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
        if batch_size is not None and (isinstance(batch_size, bool) or int(batch_size) != batch_size
                                       or batch_size < 1):
            raise ConfigError(f"batch_size must be a whole number >= 1 or None, got {batch_size!r}")
        self.batch_size = None if batch_size is None else int(batch_size)
        self._tar_indexes: dict = {}  # shard -> its member index, kept across epochs (per process: each worker's own)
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
        for f in files:  # a sample is labelled SHARD[KEY] in errors: the shard file, then the sample in it
            path = self.root / f
            read = _tar_samples(path, self._tar_indexes) if self.format == "webdataset" else _parquet_samples(path)
            for key, members, meta in read:
                yield f"{path}[{key}]", members, meta

    def __iter__(self):
        rank, world = _rank_world(self.rank, self.world_size)
        worker, workers = _worker()
        files = self.assigned_shards(rank, world, worker, workers)
        # as PairDataset: a sample's files decode on a few threads in a plain loop, one thread in a DataLoader worker
        in_worker = _worker_info() is not None
        threads = 1 if in_worker else max(1, int(self.threads))
        samples = self._samples(files)
        if self.shuffle_buffer > 1:
            samples = _shuffled(samples, self.shuffle_buffer,
                                random.Random(f"{self.seed}/{self.epoch}/{rank}/{worker}"))
        samples = (self._checked(x) for x in samples)
        if self.batch_size is None:
            dec = _PairDecoder(self.background, self.layout, threads=threads)
            for key, members, meta in samples:
                yield self._decode(dec, meta, members, key, None)
            return
        yield from self._batches(samples, threads, shared=in_worker)

    def _checked(self, sample):
        if sample[2] is None:
            raise LayoutError(f"{self.root}: sample {sample[0]!r} has no json member")
        return sample

    def _decode(self, dec: _PairDecoder, meta: dict, members: dict, key: str, out: dict | None) -> dict:
        if self.kind == "pairs":
            return dec.decode(meta, members, key, out)
        item = _decode_render(dec, meta, members, key)
        if out is not None:  # a render item is small next to a pair: assembled, then copied into its slot
            _check_slot(key, item["depth"].shape[-2:], out["depth"].shape[-2:])
            for k, v in item.items():
                if isinstance(v, np.ndarray):
                    np.copyto(out[k], v)
                    item[k] = out[k]
        return item

    def _batches(self, samples, threads: int, shared: bool):
        """Batches of ``batch_size`` items, each sample's arrays written straight into its slot of the batch (in a
        DataLoader worker, a batch in one shared-memory segment); the samples of a batch are assembled on up to
        ``threads`` threads, each with its own decoder and anchors. Fields as torch's default collation of the items
        makes them: arrays stacked, ``step`` an int64 column, strings as lists."""
        import threading
        from concurrent.futures import ThreadPoolExecutor

        local = threading.local()

        def decode_into(sample, out):
            dec = getattr(local, "dec", None)
            if dec is None:
                dec = local.dec = _PairDecoder(self.background, self.layout, threads=1)
            key, members, meta = sample
            return self._decode(dec, meta, members, key, out)

        # no more threads than cores or samples: measured on two cores, 4 threads read 13% fewer pairs than 2
        size = self.batch_size
        assert size is not None  # only a stream with a batch size makes batches
        threads = min(threads, size, os.cpu_count() or 1)
        pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None
        spec: dict | None = None  # field -> (shape, dtype) of one item, from the first one decoded
        try:
            while True:
                group = list(itertools.islice(samples, size))
                if not group:
                    return
                items: list[dict | None] = [None] * len(group)
                if spec is None:  # the first item shows the shapes
                    items[0] = head = decode_into(group[0], None)
                    spec = {k: (v.shape, v.dtype) for k, v in head.items() if isinstance(v, np.ndarray)}
                bufs, arrays = _new_batch(spec, len(group), shared)
                slots = [{k: a[j] for k, a in arrays.items()} for j in range(len(group))]
                todo = [j for j in range(len(group)) if items[j] is None]
                if pool is None:
                    for j in todo:
                        items[j] = decode_into(group[j], slots[j])
                else:
                    futures = {j: pool.submit(decode_into, group[j], slots[j]) for j in todo}
                    for j in todo:
                        items[j] = futures[j].result()
                first = items[0]
                assert first is not None and spec is not None
                if 0 not in todo:  # the first batch's shape-finding item, assembled on its own: copied in
                    for k in spec:
                        np.copyto(arrays[k][0], first[k])
                batch: dict = {}
                for k, v in first.items():
                    if k in spec:
                        batch[k] = bufs[k]
                    elif isinstance(v, (int, np.integer)) and not isinstance(v, bool):
                        batch[k] = _int_column([it[k] for it in items], shared)  # type: ignore[index]
                    else:
                        batch[k] = [it[k] for it in items]  # type: ignore[index]
                yield batch
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)


def _new_batch(spec: dict, n: int, shared: bool) -> tuple[dict, dict]:
    """(what the batch holds per field, its numpy view to write into): numpy arrays, or in a DataLoader worker torch
    tensors over one shared-memory segment, which go to the main process without a copy and as one file descriptor
    (torch's own collation makes one segment per field; on a quiet machine the two hand over at about the same rate,
    what costs is writing into fresh shared memory, which both do once)."""
    if not shared:
        arrays = {k: np.empty((n, *shape), dtype) for k, (shape, dtype) in spec.items()}
        return arrays, arrays
    import torch

    align = 64
    sizes = {k: -(-int(np.prod((n, *shape))) * np.dtype(dtype).itemsize // align) * align
             for k, (shape, dtype) in spec.items()}
    try:
        storage = torch.UntypedStorage._new_shared(sum(sizes.values()))
    except (AttributeError, RuntimeError, TypeError):  # the private call moved: plain memory, torch shares it on send
        storage = torch.UntypedStorage(sum(sizes.values()))
    bufs, offset = {}, 0
    for k, (shape, dtype) in spec.items():
        dt = np.dtype(dtype)
        t = torch.from_numpy(np.empty(0, dt))
        dims = (n, *shape)
        strides = tuple(int(np.prod(dims[i + 1:])) for i in range(len(dims)))  # C order, in elements
        bufs[k] = t.new_empty(0).set_(storage, offset // dt.itemsize, dims, strides)
        offset += sizes[k]
    return bufs, {k: v.numpy() for k, v in bufs.items()}


def _int_column(values: list, shared: bool):
    col = np.asarray(values, np.int64)
    if shared:
        import torch

        return torch.from_numpy(col)
    return col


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
