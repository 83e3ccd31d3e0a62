"""Image metrics of two folders of same-named images (``gceval image-metrics DIR DIR``)."""
from __future__ import annotations

import math
from pathlib import Path

from gcdata.errors import AssetError, GcdataError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".npy")
METRICS = ("psnr", "ssim", "lpips")


def _images(root: Path) -> dict[str, Path]:
    """Image files under ``root`` by their path relative to it (POSIX), hidden files and folders skipped."""
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*"))
            if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
            and not any(part.startswith(".") for part in p.relative_to(root).parts)}


def image_metrics_folders(dir_a, dir_b, mask=None, background: str = "white", lpips_model=None) -> dict:
    """PSNR, SSIM and LPIPS of every image of ``dir_a`` against the same-named one (same relative path) of
    ``dir_b``; ``mask``: one mask file for all, or a folder of same-named PNG masks. An image that cannot be scored
    fails alone (``failed``: name -> one-line reason), images without a counterpart are listed. ``mean``: the mean of
    each metric over the scored images (PSNR ``inf`` when one pair is identical, as for a single pair)."""
    from . import default_lpips, image_metrics

    dir_a, dir_b = Path(dir_a), Path(dir_b)
    for d in (dir_a, dir_b):
        if not d.is_dir():
            raise AssetError(f"{d}: not a folder")
    a, b = _images(dir_a), _images(dir_b)
    common = sorted(set(a) & set(b))
    if not common:
        raise AssetError(f"{dir_a} and {dir_b}: no image name in common ({len(a)} and {len(b)} images)")
    mask_dir = Path(mask) if mask is not None and Path(mask).is_dir() else None
    model = lpips_model or default_lpips()
    per_image, failed = {}, {}
    for name in common:
        m = mask
        if mask_dir is not None:
            m = mask_dir / Path(name).with_suffix(".png")
            if not m.is_file():
                failed[name] = f"{m}: no mask for {name}"
                continue
        try:
            r = image_metrics(a[name], b[name], mask=m, background=background, lpips_model=model)
        except (GcdataError, ValueError) as e:  # the message names the file (a mask error: named here)
            msg = str(e)
            failed[name] = f"{m}: {msg[len('mask: '):]}" if msg.startswith("mask:") and m is not None else msg
            continue
        per_image[name] = {k: r[k] for k in METRICS}
        options = r["options"]
    mean = {k: (math.fsum(v[k] for v in per_image.values()) / len(per_image) if per_image else None)
            for k in METRICS}
    return {
        "images": per_image, "failed": failed, "count": len(per_image), "mean": mean,
        "missing_in_b": sorted(set(a) - set(b)), "missing_in_a": sorted(set(b) - set(a)),
        "folders": {"a": str(dir_a), "b": str(dir_b), "mask": None if mask is None else str(mask)},
        "options": {k: v for k, v in options.items() if k not in ("mask_pixels", "resolution")} if per_image else None,
    }
