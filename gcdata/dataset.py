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
_INV_255_SQ = np.float32(1.0 / (255.0 * 255.0))


def _alpha_box(alpha8: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows and columns of an (H,W) uint8 alpha (often a strided view of RGBA) that hold a nonzero pixel: on one
    contiguous copy, rows tested 8 bytes at a time, columns by an OR down the rows (2.5x faster than any())."""
    al = np.ascontiguousarray(alpha8)
    rows = al.view(np.uint64).any(1) if al.shape[1] % 8 == 0 else al.any(1)
    return np.flatnonzero(rows), np.flatnonzero(np.bitwise_or.reduce(al, axis=0))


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

    def _rgb(self, a: np.ndarray, out: np.ndarray | None = None,
             alpha_out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Stored 8-bit image -> (float RGB over the background, in this dataset's layout; float alpha (H,W)), written
        into ``out`` / ``alpha_out`` when given (a batch's slots: :mod:`gcdata.stream`), else into new arrays.

        Exactly ``c * a + bg * (1 - a)`` per pixel, computed channel by channel on contiguous float32 buffers and only
        inside the box where alpha > 0 (the rest is the background): numpy's loops over a trailing axis of 3 made
        this arithmetic, not the decoding, most of a pair's time."""
        h, w = a.shape[:2]
        chw = self.layout == "CHW"
        if out is None:
            out = np.empty((3, h, w) if chw else (h, w, 3), np.float32)
        alpha = np.empty((h, w), np.float32) if alpha_out is None else alpha_out
        if a.ndim == 2:
            a = a[..., None]
        if a.shape[2] < 4:  # no alpha: the stored colours
            for c in range(3):
                (out[c] if chw else out[..., c])[...] = a[..., min(c, a.shape[2] - 1)] * np.float32(1.0 / 255.0)
            alpha[...] = 1.0
            return out, alpha
        alpha8 = a[..., 3]
        if self._bg[0] == self._bg[1] == self._bg[2]:
            out.fill(self._bg[0])  # one contiguous pass, not three strided ones
        else:
            for c in range(3):
                (out[c] if chw else out[..., c])[...] = self._bg[c]
        rows, cols = _alpha_box(alpha8)
        alpha[...] = 0.0
        if len(rows):
            box = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
            al = alpha8[box].astype(np.uint16)
            bg_term = None
            for c in range(3):
                x = a[box + (c,)].astype(np.uint16)
                x *= al                                  # c * a, in 255^2 units: at most 65025, exact in uint16
                if self._bg[c] == 1.0:
                    if bg_term is None:
                        bg_term = (np.uint16(255) - al) * np.uint16(255)
                    x += bg_term                         # + bg * (1 - a), exact while bg is 0 or 1
                elif self._bg[c]:                        # another grey: in float32, as the rule reads
                    x = x.astype(np.float32) + (np.float32(255.0) - al) * np.float32(255.0) * self._bg[c]
                # one rounding, into the output: float32(integer) * float32(1/255^2), as the float path gave
                np.multiply(x, _INV_255_SQ, out=out[(c,) + box] if chw else out[box + (c,)])
            np.multiply(al, np.float32(1.0 / 255.0), out=alpha[box])
        return out, alpha

    def _shape(self, x: np.ndarray) -> np.ndarray:
        """Single-channel (H,W) arrays as (1,H,W) under CHW (RGB is made in its layout by :meth:`_rgb`)."""
        return x[None] if self.layout == "CHW" and x.ndim == 2 else x

    def _pose(self, l: dict) -> dict:
        if "K" in l:
            return l
        return read_json(self._path(l["pose"], "pose"))  # pairs written before the index carried the cameras

    def _decoded(self, l: dict) -> dict:
        """The decoded files of one pair (the anchor's kept in ``self._anchor``, read once per asset)."""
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
        return raw

    def __getitem__(self, i: int) -> dict:
        if not (-len(self) <= i < len(self)):
            raise IndexError(f"pair {i} out of range ({len(self)} pairs)")
        l = self.lines[i]
        return self._assemble(l, self._decoded(l))

    def _assemble(self, l: dict, raw: dict, out: dict | None = None) -> dict:
        """One pair's item from its decoded files (and ``self._anchor``). ``out``: arrays of the item's shapes to
        write each array field into (one slot of a batch, :class:`gcdata.stream.ShardStream`); the item's arrays are
        then those, with the same values as without."""
        warped = raw["warped_rgb"]
        if warped.ndim != 3 or warped.shape[2] != 4:
            from .errors import ImageReadError

            raise ImageReadError(f"{self.root / l['warped_rgb']}: expected RGBA (alpha = known mask), got shape "
                                 f"{warped.shape}")

        def plane(name: str):  # the (H,W) destination of a single-channel field ((H,W) or (1,H,W)), or None
            if out is None:
                return None
            return out[name][0] if out[name].ndim == 3 else out[name]

        def mask(name: str, x: np.ndarray) -> np.ndarray:
            return x > 127 if out is None else np.greater(x, 127, out=plane(name))

        def copy(name: str, x: np.ndarray, fresh: bool) -> np.ndarray:
            if out is None:  # a decoded file is the item's own; a kept anchor, or a view of a shard's bytes, is not
                return x if fresh and x.flags.writeable else x.copy()
            np.copyto(plane(name), x)
            return out[name]

        def rgb(name: str, a: np.ndarray, alpha_name: str | None):
            return self._rgb(a, None if out is None else out[name], None if alpha_name is None else plane(alpha_name))

        warped_rgb, _ = rgb("warped_rgb", warped, None)
        anchor_rgb, anchor_alpha = rgb("anchor_rgb", self._anchor["anchor_rgb"], "anchor_alpha")
        target_rgb, target_alpha = rgb("target_rgb", raw["target_rgb"], "target_alpha")
        # every item has the same keys (a DataLoader batch may mix tasks): no edit region on a recon pair
        if "edit_mask" in raw:
            edit_mask = mask("edit_mask", raw["edit_mask"])
        elif out is None:
            edit_mask = np.zeros(raw["target_mask"].shape, bool)
        else:
            out["edit_mask"][...] = False
            edit_mask = out["edit_mask"]
        item = {
            "warped_rgb": warped_rgb, "warped_depth": copy("warped_depth", raw["warped_depth"], True),
            "known_mask": mask("known_mask", warped[..., 3]),
            "anchor_rgb": anchor_rgb, "anchor_alpha": anchor_alpha,
            "anchor_depth": copy("anchor_depth", self._anchor["anchor_depth"], False),
            "anchor_mask": mask("anchor_mask", self._anchor["anchor_mask"]),
            "target_rgb": target_rgb, "target_alpha": target_alpha,
            "target_depth": copy("target_depth", raw["target_depth"], True),
            "target_mask": mask("target_mask", raw["target_mask"]), "edit_mask": edit_mask,
        }
        if out is None:
            item = {k: self._shape(v) for k, v in item.items()}
        else:  # the slots themselves (a plane() write went into a (1,H,W) slot's view)
            item = {k: out[k] for k in item}
        pose = self._pose(l)
        for k, src in (("R", "R"), ("T", "T"), ("K", "K"), ("anchor_c2w", "anchor_c2w_opencv"),
                       ("target_c2w", "target_c2w_opencv")):
            v = np.asarray(pose[src], dtype=np.float32)
            if out is None:
                item[k] = v
            else:
                out[k][...] = v
                item[k] = out[k]
        item.update({"asset": l["asset"], "view": l["view"], "step": int(l["step"]), "task": l["task"],
                     "edit": l.get("edit", "")})
        return item

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]
