"""Drawing helpers of the contact sheets (``gcdata preview``, ``gceval run``'s sheet.png, the leaderboard's
figures): a font readable at 100% (matplotlib's DejaVu Sans, which it ships, instead of PIL's 11-px bitmap default),
crops to the garment, colour maps with their colour bars, and labelled tiles with visible boundaries."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

GAP = 6  # pixels between tiles
FRAME = (150, 150, 150)


@lru_cache(maxsize=8)
def font(size: int = 14, bold: bool = False) -> ImageFont.FreeTypeFont:
    """DejaVu Sans at ``size`` px (the copy matplotlib ships, found through its font manager)."""
    from matplotlib import font_manager

    path = font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans",
                                                             weight="bold" if bold else "normal"))
    return ImageFont.truetype(path, size)


def crop_box(alphas, margin: float = 0.06) -> tuple[int, int, int, int]:
    """A square box (top, left, bottom, right) around every pixel with alpha > 0 in ``alphas`` (arrays of one
    shape), ``margin`` of its edge added on each side, clipped to the frame; the whole frame when nothing is
    covered."""
    alphas = list(alphas)
    h, w = alphas[0].shape[:2]
    cover = np.zeros((h, w), bool)
    for a in alphas:
        cover |= np.asarray(a) > 0
    if not cover.any():
        return 0, 0, h, w
    ys, xs = np.nonzero(cover)
    cy, cx = (ys.min() + ys.max() + 1) / 2, (xs.min() + xs.max() + 1) / 2
    side = max(ys.max() + 1 - ys.min(), xs.max() + 1 - xs.min()) * (1 + 2 * margin)
    side = int(min(max(side, 16), h, w))
    top = int(np.clip(round(cy - side / 2), 0, h - side))
    left = int(np.clip(round(cx - side / 2), 0, w - side))
    return top, left, top + side, left + side


def crop(img: np.ndarray, box) -> np.ndarray:
    t, l, b, r = box
    return img[t:b, l:r]


def to_rgb8(img: np.ndarray, background: float = 1.0) -> np.ndarray:
    """uint8 RGB of a grey, RGB or RGBA image (uint8, or float in [0, 1]); alpha composited over ``background``."""
    a = np.asarray(img)
    a = a.astype(np.float64) / 255.0 if a.dtype == np.uint8 else a.astype(np.float64)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, -1)
    if a.shape[2] == 4:
        a = a[..., :3] * a[..., 3:4] + background * (1.0 - a[..., 3:4])
    return np.clip(np.rint(a * 255), 0, 255).astype(np.uint8)


def colormap(values: np.ndarray, lo: float, hi: float, valid: np.ndarray | None = None, cmap: str = "viridis",
             blank=(255, 255, 255)) -> np.ndarray:
    """uint8 RGB of ``values`` through matplotlib's ``cmap`` over [lo, hi]; pixels not ``valid`` are ``blank``."""
    from matplotlib import colormaps

    t = np.clip((np.asarray(values, np.float64) - lo) / max(hi - lo, 1e-12), 0, 1)
    rgb = (colormaps[cmap](t)[..., :3] * 255).round().astype(np.uint8)
    if valid is not None:
        rgb[~valid] = blank
    return rgb


def colour_bar(height: int, lo: float, hi: float, label: str, cmap: str = "viridis", width: int = 16,
               fmt: str = "{:.3g}") -> Image.Image:
    """A vertical colour bar (high values on top) with its range and ``label``, as an RGB image."""
    f = font(12)
    bar = colormap(np.linspace(hi, lo, height)[:, None].repeat(width, 1), lo, hi, cmap=cmap)
    text_w = max(40, int(max(f.getlength(fmt.format(hi)), f.getlength(fmt.format(lo)))) + 6)  # one width for any range
    im = Image.new("RGB", (width + text_w + 18, height), "white")
    im.paste(Image.fromarray(bar), (0, 0))
    d = ImageDraw.Draw(im)
    d.rectangle((0, 0, width - 1, height - 1), outline=FRAME)
    d.text((width + 4, 0), fmt.format(hi), fill="black", font=f)
    d.text((width + 4, height - 15), fmt.format(lo), fill="black", font=f)
    vertical = Image.new("RGB", (height, 16), "white")
    ImageDraw.Draw(vertical).text((height // 2, 8), label, fill="black", font=font(11), anchor="mm")
    im.paste(vertical.rotate(90, expand=True), (width + text_w + 2, 0))
    return im


def tile(img: np.ndarray, size: int) -> Image.Image:
    """An RGB uint8 image resized to ``size`` x ``size`` (Lanczos), framed by a thin grey line."""
    im = Image.fromarray(to_rgb8(img)).resize((size, size), Image.Resampling.LANCZOS)
    ImageDraw.Draw(im).rectangle((0, 0, size - 1, size - 1), outline=FRAME)
    return im


def text(draw: ImageDraw.ImageDraw, xy, s: str, size: int = 13, bold: bool = False, fill="black", **kw) -> None:
    draw.text(xy, s, fill=fill, font=font(size, bold), **kw)
