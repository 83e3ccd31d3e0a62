"""Shards against folders, side by side: what exporting costs next to simulating, and how fast a DataLoader reads
the shards (gcdata.stream.ShardStream) against PairDataset over the pairs folder -- same items (the stream's equal
PairDataset's array by array), same batch size, same DataLoader settings, in alternating rounds -- plus the
extrapolation to the paper's 4,300 garments.

Usage (torch, webdataset and pyarrow in the venv: pip install -e '.[stream]'):
    .venv/bin/python benchmarks/export_speed.py [--assets ../shared/assets/garments] [--n 4] [--resolution 512]
        [--rounds 2] [--batch 4]
The first N outfits are rendered (zigzag + 4 random views, 4 spp: the render's cost is not compared), simulated
(reconstruction pairs) and exported four ways (webdataset with EXR depth, with npy depth, with npy depth and npy
images (`--images npy`), Hugging Face Parquet); each is read with the DataLoader batching the stream's items and with the
stream making the batches (`ShardStream(batch_size=...)`, the DataLoader's `batch_size=None`).
Writes benchmarks/results/export_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
PAPER_GARMENTS = 4300


def rate(ds, workers: int, batch: int | None, shuffle: bool = False, epochs: int = 2) -> float:
    """Pairs per second in steady state: worker processes kept across epochs (persistent_workers) and the first
    epoch, which starts them, not timed -- with a few dozen pairs their start-up would otherwise be most of it.
    ``batch=None``: the dataset makes the batches itself (``ShardStream(batch_size=...)``)."""
    import torch
    from torch.utils.data import DataLoader

    torch.set_num_threads(1)
    kw = {"shuffle": True, "generator": torch.Generator().manual_seed(0)} if shuffle else {}
    loader = DataLoader(ds, batch_size=batch, num_workers=workers, persistent_workers=workers > 0, **kw)
    for _ in loader:  # warm-up epoch
        pass
    t0 = time.perf_counter()
    n = 0
    for _ in range(epochs):
        for b in loader:
            n += len(b["step"])
    return n / (time.perf_counter() - t0)


class _FilledBatches:
    """An IterableDataset of fresh batches with a stream's fields, each filled once and nothing read: what making a
    batch and handing it to the main process costs (in a worker: one shared-memory segment, as ShardStream's)."""

    def __init__(self, spec: dict, batches: int, batch: int):
        self.spec, self.batches, self.batch = spec, batches, batch

    def __iter__(self):
        from torch.utils.data import get_worker_info

        from gcdata.stream import _new_batch

        info = get_worker_info()
        share = range(self.batches) if info is None else range(info.id, self.batches, info.num_workers)
        for _ in share:
            bufs, arrays = _new_batch(self.spec, self.batch, info is not None)
            for a in arrays.values():
                a.fill(1)
            bufs["step"] = np.zeros(self.batch, np.int64)
            yield bufs


def hand_over_rate(shards: Path, workers: int, batch: int) -> float:
    from torch.utils.data import IterableDataset

    from gcdata.stream import ShardStream

    item = next(iter(ShardStream(shards, "train", shuffle_buffer=0)))
    spec = {k: (v.shape, v.dtype) for k, v in item.items() if isinstance(v, np.ndarray)}
    ds = type("FilledBatches", (_FilledBatches, IterableDataset), {})(spec, 24, batch)
    return rate(ds, workers, None)


def tree_size(root: Path, pattern: str = "*") -> tuple[int, int]:
    files = [p for p in root.rglob(pattern) if p.is_file()]
    return len(files), sum(p.stat().st_size for p in files)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--assets", type=Path, default=HERE.parent / ".." / "shared" / "assets" / "garments")
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--batch", type=int, default=4)
    args = ap.parse_args()
    import torch

    from gcdata.dataset import PairDataset
    from gcdata.export import ExportConfig, export_dataset
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset
    from gcdata.stream import ShardStream

    tmp = Path(tempfile.mkdtemp(prefix="export_speed_"))
    outfits = sorted(p for p in args.assets.iterdir() if p.is_dir())[:args.n]
    t0 = time.perf_counter()
    s = render_dataset(outfits, tmp / "render", load_render_config(None, {"resolution": args.resolution, "spp": 4}),
                       show_progress=False)
    render_s = time.perf_counter() - t0
    assert s.ok, s.text()
    t0 = time.perf_counter()
    s = simulate_dataset(tmp / "render", tmp / "pairs", load_simulate_config(None, {}), show_progress=False)
    simulate_s = time.perf_counter() - t0
    assert s.ok, s.text()
    n_assets = len(s.done)
    res = {"assets": n_assets, "resolution": args.resolution, "torch": torch.__version__, "batch": args.batch,
           "cpus": os.cpu_count(), "render_s": render_s, "simulate_s": simulate_s,
           "pairs": len(PairDataset(tmp / "pairs")), "folder": dict(zip(("files", "bytes"), tree_size(tmp / "pairs")))}
    # shards small enough that both DataLoader workers get several
    per = max(1, res["pairs"] // 8)
    exports = {"webdataset-npy": ExportConfig(format="webdataset", depth="npy", samples_per_shard=per),
               "webdataset-exr": ExportConfig(format="webdataset", depth="exr", samples_per_shard=per),
               "hf-npy": ExportConfig(format="hf", depth="npy", samples_per_shard=per),
               # images as decoded arrays too: nothing to decode when read
               "webdataset-raw": ExportConfig(format="webdataset", depth="npy", images="npy", samples_per_shard=per)}
    res["export"] = {}
    for name, cfg in exports.items():
        t0 = time.perf_counter()
        e = export_dataset(tmp / "pairs", tmp / name, cfg, show_progress=False)
        sec = time.perf_counter() - t0
        assert e.ok, e.text()
        files, size = tree_size(tmp / name, "*.tar" if cfg.format == "webdataset" else "*.parquet")
        res["export"][name] = {"seconds": sec, "per_asset_s": sec / n_assets, "of_simulate": sec / simulate_s,
                               "shards": files, "bytes": size, "bytes_per_pair": size / res["pairs"]}
        print(f"export {name}: {sec:.2f} s for {n_assets} assets = {100 * sec / simulate_s:.1f}% of simulating them "
              f"({simulate_s:.1f} s); {files} shards, {size / 2**20:.1f} MiB ({size / res['pairs'] / 2**10:.0f} KiB "
              f"per pair; the folder: {res['folder']['bytes'] / res['pairs'] / 2**10:.0f} KiB per pair in "
              f"{res['folder']['files'] / n_assets:.0f} files per asset)")
    # the same items, batched by the DataLoader (its collation) or by the stream (ShardStream(batch_size=...): each
    # item written straight into its slot of the batch, in shared memory when in a worker)
    readers = [(k, False) for k in exports] + [(k, True) for k in exports]
    name = {r: f"{r[0]}{' batched' if r[1] else ''}" for r in readers}
    res["read"] = {}
    for workers in (0, 2):
        for shuffle in (False, True):
            rounds: dict[str, list[float]] = {"folder": [], **{name[r]: [] for r in readers}}
            for _ in range(args.rounds):
                rounds["folder"].append(rate(PairDataset(tmp / "pairs"), workers, args.batch, shuffle))
                for r in readers:
                    stream = ShardStream(tmp / r[0], "train", shuffle_buffer=64 if shuffle else 0,
                                         shuffle_shards=shuffle, batch_size=args.batch if r[1] else None)
                    rounds[name[r]].append(rate(stream, workers, None if r[1] else args.batch))
            med = {k: float(np.median(v)) for k, v in rounds.items()}
            key = f"workers{workers}{'-shuffled' if shuffle else ''}"
            res["read"][key] = {"rounds": rounds, "median": med,
                                "ratio": {k: med[k] / med["folder"] for k in rounds if k != "folder"}}
            print(f"DataLoader workers={workers} batch={args.batch} {'shuffled' if shuffle else 'in order'}: "
                  f"PairDataset over the folder {med['folder']:.1f} pairs/s; " +
                  "; ".join(f"{k} {med[k]:.1f} ({med[k] / med['folder']:.2f}x)" for k in rounds if k != "folder"))
    # the ceiling the DataLoader itself sets: batches of the same fields made and filled with no reading at all
    res["handover"] = {}
    for workers in (0, 2):
        res["handover"][f"workers{workers}"] = hand_over_rate(tmp / "webdataset-npy", workers, args.batch)
        print(f"DataLoader workers={workers}: batches of the same fields, filled, no reading: "
              f"{res['handover'][f'workers{workers}']:.0f} pairs/s")
    # the paper's scale, from the measured per-asset figures (pairs per asset as here)
    per_asset = {k: v["per_asset_s"] for k, v in res["export"].items()}
    bytes_asset = {k: v["bytes"] / n_assets for k, v in res["export"].items()}
    res["extrapolation"] = {k: {"cpu_hours": per_asset[k] * PAPER_GARMENTS / 3600,
                                "hours_on_64_cores": per_asset[k] * PAPER_GARMENTS / 64 / 3600,
                                "gib": bytes_asset[k] * PAPER_GARMENTS / 2**30,
                                "shards_of_256": int(np.ceil(res["pairs"] / n_assets * PAPER_GARMENTS / 256))}
                            for k in per_asset}
    for k, v in res["extrapolation"].items():
        print(f"{PAPER_GARMENTS} garments -> {k}: {v['cpu_hours']:.2f} CPU hours ({60 * v['hours_on_64_cores']:.1f} "
              f"min on 64 cores), {v['gib']:.0f} GiB in {v['shards_of_256']} shards of 256 pairs")
    out = HERE / "results" / "export_speed.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(out)


if __name__ == "__main__":
    main()
