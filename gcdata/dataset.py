"""Read training pairs written by `gcdata simulate`, one pair at a time, as a dict of numpy arrays.

``PairDataset(PAIRS)`` is a map-style dataset (``len`` and integer indexing), usable as-is by a PyTorch
``DataLoader`` (its default collate turns the arrays into tensors); the toolkit itself never imports torch.

An item holds everything a training step needs, so a script never opens ``pose.json``:

* ``warped_rgb``, ``anchor_rgb``, ``target_rgb``: float32 in [0, 1] (stored sRGB values), composited over
  ``background`` (default white, as ``gceval`` scores: :data:`gcdata.imageio.BACKGROUNDS`); the warped view's alpha is
  its known mask, so unknown pixels show the background;
* ``anchor_alpha``, ``target_alpha``: float32 pixel coverage; ``known_mask``, ``anchor_mask``, ``target_mask``: bool
  (pixel-centre hits);
* ``warped_depth``, ``anchor_depth``, ``target_depth``: float32 z-depth in normalised units, 0 = unknown/background;
* ``R`` (3,3), ``T`` (3,): anchor-camera to target-camera coordinates, ``x_t = R x_a + T``; ``K`` (3,3) intrinsics
  (pixels, centres at +0.5); ``anchor_c2w``, ``target_c2w`` (4,4) camera-to-world, OpenCV axes (all float32);
* ``asset``, ``view``, ``step``, ``task`` (``recon`` or ``edit``; ``PairDataset(task="edit")`` keeps one kind);
  ``edit`` (the edit id, ``""`` on reconstruction pairs) and ``edit_mask`` (bool: pixels where the full garment
  shows removed surface; all false on reconstruction pairs). On an edit pair ``warped_*`` are the merged conditions
  I''_i, D''_i.

``layout="HWC"`` (default) gives images (H,W,3) and single channels (H,W); ``"CHW"`` gives (3,H,W) and (1,H,W).
``split="train"`` keeps the assets of that split in the dataset's ``splits.json`` (:mod:`gcdata.splits`).

Speed (``benchmarks/dataset_speed.py``): the anchor view is the same for every pair of an asset, so its decoded
files are kept for the last asset read; the known mask is the warped PNG's alpha (written from the same array), not
a second file; the remaining files are decoded on a small thread pool (PNG and EXR decoding release the GIL).
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError
from .imageio import BACKGROUNDS, read_exr_channel, read_png
from .layout import read_json
from .layout.pairs import PairsDir
from .layout.render import DEPTH_CHANNEL

LAYOUTS = ("HWC", "CHW")


class PairDataset:
    def __init__(self, pairs_root: str | Path, task: str | None = None, assets: list[str] | None = None,
                 split: str | None = None, background: str = "white", layout: str = "HWC", threads: int = 4):
        if background not in BACKGROUNDS:
            raise ConfigError(f"background must be one of {', '.join(BACKGROUNDS)}, got {background!r}")
        if layout not in LAYOUTS:
            raise ConfigError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
        self.root = Path(pairs_root)
        self.background = background
        self.layout = layout
        self.threads = max(1, int(threads))
        lines = PairsDir(self.root).read_index()
        if task is not None:
            lines = [l for l in lines if l["task"] == task]
        if assets is not None:
            keep = set(assets)
            lines = [l for l in lines if l["asset"] in keep]
        if split is not None:
            from .splits import split_assets

            keep = set(split_assets(self.root, split))
            lines = [l for l in lines if l["asset"] in keep]
        self.lines = lines
        self._bg = np.asarray(BACKGROUNDS[background], np.float32)
        self._anchor_key: tuple | None = None
        self._anchor: Any = None  # {anchor_rgb, anchor_depth, anchor_mask} of _anchor_key, once read
        self._pool: ThreadPoolExecutor | None = None
        self._pid = os.getpid()

    def __len__(self) -> int:
        return len(self.lines)

    def __getstate__(self):  # a DataLoader worker gets its own pool and cache
        return {**self.__dict__, "_pool": None, "_anchor_key": None, "_anchor": None}

    # -- decoding --------------------------------------------------------------------------------------------------
    def _path(self, rel, key: str = "path") -> Path:
        """A path of ``index.jsonl``, resolved inside the pairs folder (else OutsideRootError naming it)."""
        from .paths import confine

        return confine(self.root, rel, f"{self.root / 'index.jsonl'}: {key}")

    def _read(self, key_rel: tuple[str, str]):
        p = self._path(key_rel[1], key_rel[0])
        return read_png(p) if p.suffix == ".png" else read_exr_channel(p, DEPTH_CHANNEL)

    def _read_all(self, rels: list[tuple[str, str]]) -> list:
        # threads only in the process that made the dataset: DataLoader workers (forked or spawned) are the
        # parallelism there, and more threads per worker only compete for the same cores
        if self.threads == 1 or len(rels) == 1 or os.getpid() != self._pid:
            return [self._read(r) for r in rels]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=self.threads)
        return list(self._pool.map(self._read, rels))

    def _rgb(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stored 8-bit image -> (float RGB over the background, in this dataset's layout; float alpha (H,W)).

        Exactly ``c * a + bg * (1 - a)`` per pixel, computed channel by channel on contiguous float32 buffers and only
        inside the box where alpha > 0 (the rest is the background): numpy's loops over a trailing axis of 3 made
        this arithmetic, not the decoding, most of a pair's time."""
        h, w = a.shape[:2]
        chw = self.layout == "CHW"
        out = np.empty((3, h, w) if chw else (h, w, 3), np.float32)
        if a.ndim == 2:
            a = a[..., None]
        if a.shape[2] < 4:  # no alpha: the stored colours
            for c in range(3):
                (out[c] if chw else out[..., c])[...] = a[..., min(c, a.shape[2] - 1)] * np.float32(1.0 / 255.0)
            return out, np.ones((h, w), np.float32)
        alpha8 = a[..., 3]
        for c in range(3):
            (out[c] if chw else out[..., c])[...] = self._bg[c]
        rows, cols = np.flatnonzero(alpha8.any(1)), np.flatnonzero(alpha8.any(0))
        alpha = np.zeros((h, w), np.float32)
        if len(rows):
            box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            al = alpha8[box].astype(np.float32)
            bg_term = (np.float32(255.0) - al) * np.float32(255.0)
            for c in range(3):
                x = a[box + (c,)].astype(np.float32)
                x *= al                                  # c * a, in 255^2 units
                if self._bg[c]:
                    x += bg_term * self._bg[c]           # + bg * (1 - a)
                x *= np.float32(1.0 / (255.0 * 255.0))
                (out[(c,) + box] if chw else out[box + (c,)])[...] = x
            al *= np.float32(1.0 / 255.0)
            alpha[box] = al
        return out, alpha

    def _shape(self, x: np.ndarray) -> np.ndarray:
        """Single-channel (H,W) arrays as (1,H,W) under CHW (RGB is made in its layout by :meth:`_rgb`)."""
        return x[None] if self.layout == "CHW" and x.ndim == 2 else x

    def _pose(self, l: dict) -> dict:
        if "K" in l:
            return l
        return read_json(self._path(l["pose"], "pose"))  # pairs written before the index carried the cameras

    def __getitem__(self, i: int) -> dict:
        if not (-len(self) <= i < len(self)):
            raise IndexError(f"pair {i} out of range ({len(self)} pairs)")
        l = self.lines[i]
        names = ["warped_rgb", "warped_depth", "target_rgb", "target_depth", "target_mask"]
        if l.get("edit_mask"):
            names.append("edit_mask")
        anchor_key = (l["asset"], l["anchor_rgb"])
        if anchor_key != self._anchor_key:
            names += ["anchor_rgb", "anchor_depth", "anchor_mask"]
        raw = dict(zip(names, self._read_all([(n, l[n]) for n in names])))
        if anchor_key != self._anchor_key:
            self._anchor = {n: raw.pop(n) for n in ("anchor_rgb", "anchor_depth", "anchor_mask")}
            self._anchor_key = anchor_key
        warped = raw["warped_rgb"]
        if warped.ndim != 3 or warped.shape[2] != 4:
            from .errors import ImageReadError

            raise ImageReadError(f"{self.root / l['warped_rgb']}: expected RGBA (alpha = known mask), got shape "
                                 f"{warped.shape}")
        warped_rgb, _ = self._rgb(warped)
        anchor_rgb, anchor_alpha = self._rgb(self._anchor["anchor_rgb"])
        target_rgb, target_alpha = self._rgb(raw["target_rgb"])
        pose = self._pose(l)
        item = {
            "warped_rgb": warped_rgb, "warped_depth": raw["warped_depth"], "known_mask": warped[..., 3] > 127,
            "anchor_rgb": anchor_rgb, "anchor_alpha": anchor_alpha, "anchor_depth": self._anchor["anchor_depth"].copy(),
            "anchor_mask": self._anchor["anchor_mask"] > 127,
            "target_rgb": target_rgb, "target_alpha": target_alpha, "target_depth": raw["target_depth"],
            "target_mask": raw["target_mask"] > 127,
            # every item has the same keys (a DataLoader batch may mix tasks): no edit region on a recon pair
            "edit_mask": raw["edit_mask"] > 127 if "edit_mask" in raw else np.zeros(raw["target_mask"].shape, bool),
        }
        item = {k: self._shape(v) for k, v in item.items()}
        item.update({
            "R": np.asarray(pose["R"], dtype=np.float32), "T": np.asarray(pose["T"], dtype=np.float32),
            "K": np.asarray(pose["K"], dtype=np.float32),
            "anchor_c2w": np.asarray(pose["anchor_c2w_opencv"], dtype=np.float32),
            "target_c2w": np.asarray(pose["target_c2w_opencv"], dtype=np.float32),
            "asset": l["asset"], "view": l["view"], "step": int(l["step"]), "task": l["task"],
            "edit": l.get("edit", ""),
        })
        return item

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]
