"""Contact sheets of simulated pairs: one row per step -- warped image, known mask, warped depth, anchor, ground truth."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .imageio import read_exr_channel, read_png, write_png
from .layout.pairs import PairAssetDir
from .layout.render import DEPTH_CHANNEL

TILE = 192


def _tile(a: np.ndarray) -> Image.Image:
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a * 255), 0, 255).astype(np.uint8)
    im = Image.fromarray(a)
    im.thumbnail((TILE, TILE))
    return im.convert("RGB")


def _on_white(rgba: np.ndarray) -> np.ndarray:
    if rgba.ndim == 2:
        return np.repeat(rgba[..., None], 3, -1)
    if rgba.shape[2] == 3:
        return rgba
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    return (rgba[..., :3] * a + 255 * (1 - a)).astype(np.uint8)


def _depth_vis(d: np.ndarray) -> np.ndarray:
    fg = d > 0
    out = np.ones(d.shape + (3,), np.float32)
    if fg.any():
        lo, hi = np.quantile(d[fg], [0.01, 0.99])
        g = 1.0 - np.clip((d - lo) / max(hi - lo, 1e-6), 0, 1) * 0.85
        out[fg] = np.stack([g[fg] * 0.35, g[fg] * 0.6, g[fg]], -1)
    return out


def contact_sheet(pair_asset_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write a PNG contact sheet of every step of one simulated asset; returns its path."""
    d = Path(pair_asset_dir)
    adir = PairAssetDir(d.parent, d.name)
    lines = adir.pairs()
    root = d.parent
    cols = ["warped", "known mask", "warped depth", "anchor", "ground truth", "gt depth"]
    head = 18
    sheet = Image.new("RGB", (TILE * len(cols), head + (TILE + head) * len(lines)), "white")
    draw = ImageDraw.Draw(sheet)
    for j, c in enumerate(cols):
        draw.text((j * TILE + 4, 3), c, fill="black")
    for i, l in enumerate(lines):
        y = head + i * (TILE + head)
        cv = l.get("cvcs")
        draw.text((4, y + 2), f"step {l['step']}  {l['view']}  known {l.get('known_pixels', 0)} px"
                               + (f"  CVCS {cv:.4f}" if cv is not None else ""), fill="black")
        tiles = [
            _on_white(read_png(root / l["warped_rgb"])),
            read_png(root / l["known_mask"]),
            _depth_vis(read_exr_channel(root / l["warped_depth"], DEPTH_CHANNEL)),
            _on_white(read_png(root / l["anchor_rgb"])),
            _on_white(read_png(root / l["target_rgb"])),
            _depth_vis(read_exr_channel(root / l["target_depth"], DEPTH_CHANNEL)),
        ]
        for j, t in enumerate(tiles):
            sheet.paste(_tile(t), (j * TILE, y + head))
    out = Path(out) if out is not None else d / "preview.png"
    write_png(out, np.asarray(sheet))
    return out
