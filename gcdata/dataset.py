"""Read training pairs written by `gcdata simulate`, one pair at a time, as a dict of numpy arrays.

``PairDataset(PAIRS)`` is a map-style dataset (``len`` and integer indexing), usable as-is by a PyTorch
``DataLoader`` (its default collate turns the arrays into tensors); the toolkit itself never imports torch.
Images are float32 in [0, 1] (stored sRGB), depth float32 z-depth in normalised units (0 = unknown/background),
masks bool, ``R`` (3,3) and ``T`` (3,) float32 map anchor-camera to target-camera coordinates (OpenCV axes).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .imageio import read_exr_channel, read_png
from .layout.pairs import PairsDir
from .layout.render import DEPTH_CHANNEL


class PairDataset:
    def __init__(self, pairs_root: str | Path, task: str | None = None, assets: list[str] | None = None):
        self.root = Path(pairs_root)
        lines = PairsDir(self.root).read_index()
        if task is not None:
            lines = [l for l in lines if l["task"] == task]
        if assets is not None:
            keep = set(assets)
            lines = [l for l in lines if l["asset"] in keep]
        self.lines = lines

    def __len__(self) -> int:
        return len(self.lines)

    def _rgb(self, rel: str) -> np.ndarray:
        a = read_png(self.root / rel)
        return (a[..., :3].astype(np.float32) / 255.0) if a.ndim == 3 else np.repeat(a[..., None], 3, -1).astype(np.float32) / 255.0

    def __getitem__(self, i: int) -> dict:
        if not (-len(self) <= i < len(self)):
            raise IndexError(f"pair {i} out of range ({len(self)} pairs)")
        l = self.lines[i]
        return {
            "warped_rgb": self._rgb(l["warped_rgb"]),
            "warped_depth": read_exr_channel(self.root / l["warped_depth"], DEPTH_CHANNEL),
            "known_mask": read_png(self.root / l["known_mask"]) > 127,
            "anchor_rgb": self._rgb(l["anchor_rgb"]),
            "target_rgb": self._rgb(l["target_rgb"]),
            "target_depth": read_exr_channel(self.root / l["target_depth"], DEPTH_CHANNEL),
            "target_mask": read_png(self.root / l["target_mask"]) > 127,
            "R": np.asarray(l["R"], dtype=np.float32),
            "T": np.asarray(l["T"], dtype=np.float32),
            "asset": l["asset"],
            "view": l["view"],
            "step": int(l["step"]),
        }

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]
