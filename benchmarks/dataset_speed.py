"""Training-pair throughput: pairs per second through a torch DataLoader (0 and 2 workers), PairDataset against a
straightforward reader of the same files (every file decoded, arrays converted by broadcasting, as PairDataset did
before), run side by side in alternating rounds. Also where one pair's time goes (decode vs arithmetic).

Usage (torch lives in a separate venv: benchmarks/peers/setup_torch.sh):
    benchmarks/.venv-torch/bin/python benchmarks/dataset_speed.py [--pairs PAIRS] [--rounds 3] [--batch 4]
Without --pairs the embedded samples are rendered (512 px, 4 spp) and simulated into a temporary folder.
Without torch it measures plain iteration only. Writes benchmarks/results/dataset_speed.json.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from gcdata.dataset import PairDataset
from gcdata.imageio import read_exr_channel, read_png
from gcdata.layout import read_json

HERE = Path(__file__).resolve().parent


class StraightforwardReader:
    """The peer: the same item as PairDataset (white background, HWC), each file read on its own, no cache."""

    def __init__(self, root):
        self.root = Path(root)
        self.lines = PairDataset(root).lines

    def __len__(self):
        return len(self.lines)

    def _rgb(self, rel):
        a = read_png(self.root / rel).astype(np.float32) / 255.0
        alpha = a[..., 3]
        return a[..., :3] * alpha[..., None] + (1.0 - alpha[..., None]), alpha

    def __getitem__(self, i):
        l = self.lines[i]
        z = lambda k: read_exr_channel(self.root / l[k], "Z")
        m = lambda k: read_png(self.root / l[k]) > 127
        pose = read_json(self.root / l["pose"])
        w, _ = self._rgb(l["warped_rgb"])
        a, aa = self._rgb(l["anchor_rgb"])
        t, ta = self._rgb(l["target_rgb"])
        return {"warped_rgb": w, "warped_depth": z("warped_depth"), "known_mask": m("known_mask"),
                "anchor_rgb": a, "anchor_alpha": aa, "anchor_depth": z("anchor_depth"), "anchor_mask": m("anchor_mask"),
                "target_rgb": t, "target_alpha": ta, "target_depth": z("target_depth"), "target_mask": m("target_mask"),
                **{k: np.asarray(pose[s], np.float32) for k, s in (("R", "R"), ("T", "T"), ("K", "K"),
                                                                     ("anchor_c2w", "anchor_c2w_opencv"),
                                                                     ("target_c2w", "target_c2w_opencv"))},
                "asset": l["asset"], "view": l["view"], "step": int(l["step"]), "task": l["task"]}


def make_pairs(tmp: Path) -> Path:
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset

    write_samples(tmp / "assets", seed=0)
    render_dataset([tmp / "assets"], tmp / "render", load_render_config(None, {"spp": 4}), show_progress=False)
    simulate_dataset(tmp / "render", tmp / "pairs", load_simulate_config(None, {"report_samples": 0}),
                     show_progress=False)
    return tmp / "pairs"


def pairs_per_second(ds, workers: int, batch: int) -> float:
    try:
        import torch
        from torch.utils.data import DataLoader
    except ImportError:
        t0 = time.perf_counter()
        for i in range(len(ds)):
            ds[i]
        return len(ds) / (time.perf_counter() - t0)
    torch.set_num_threads(1)
    loader = DataLoader(ds, batch_size=batch, shuffle=False, num_workers=workers,
                        persistent_workers=False)
    t0 = time.perf_counter()
    n = 0
    for b in loader:
        n += len(b["step"])
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=Path)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=4)
    args = ap.parse_args()
    tmp = tempfile.TemporaryDirectory()
    root = args.pairs or make_pairs(Path(tmp.name))
    try:
        import torch
        torch_version = torch.__version__
    except ImportError:
        torch_version = None
    ours, peer = PairDataset(root), StraightforwardReader(root)
    # the two give the same arrays
    a, b = ours[3], peer[3]
    diff = max(float(np.max(np.abs(np.asarray(a[k], np.float64) - np.asarray(b[k], np.float64))))
               for k in b if isinstance(b[k], np.ndarray))
    res = {"pairs": len(ours), "resolution": list(a["target_rgb"].shape[:2]), "torch": torch_version,
           "batch": args.batch, "max_abs_diff": diff, "rounds": {}}
    for workers in ((0, 2) if torch_version else (0,)):
        r_ours, r_peer = [], []
        for _ in range(args.rounds):
            r_peer.append(pairs_per_second(peer, workers, args.batch))
            r_ours.append(pairs_per_second(PairDataset(root), workers, args.batch))
        ratio = float(np.median(np.array(r_ours) / np.array(r_peer)))
        res["rounds"][f"workers{workers}"] = {"ours": r_ours, "peer": r_peer, "ratio_median": ratio}
        print(f"DataLoader workers={workers}: PairDataset {np.median(r_ours):.1f} pairs/s, straightforward reader "
              f"{np.median(r_peer):.1f} pairs/s -> {ratio:.2f}x (rounds: "
              f"{', '.join(f'{o / p:.2f}' for o, p in zip(r_ours, r_peer))})")
    # where one pair's time goes (PairDataset, one thread)
    ds = PairDataset(root, threads=1)
    l = ds.lines[len(ds) // 2]
    t = {}
    for kind, fn in (("png_decode", lambda: [read_png(root / l[k]) for k in ("warped_rgb", "target_rgb",
                                                                              "target_mask")]),
                     ("exr_decode", lambda: [read_exr_channel(root / l[k], "Z") for k in ("warped_depth",
                                                                                          "target_depth")]),
                     ("cold_item_threads1", lambda: PairDataset(root, threads=1)[len(ds) // 2]),
                     ("cold_item_threads4", lambda: PairDataset(root, threads=4)[len(ds) // 2])):
        fn()
        t0 = time.perf_counter()
        for _ in range(10):
            fn()
        t[kind] = (time.perf_counter() - t0) / 10
    res["seconds"] = t
    print("one pair: " + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in t.items()) +
          f" (PNG decodes: 3, EXR: 2; max |diff| vs the straightforward reader {diff:.1e})")
    out = HERE / "results" / "dataset_speed.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(out)


if __name__ == "__main__":
    main()
