"""Image and geometry metrics. Every result dict carries the options and conventions it was computed with."""
from __future__ import annotations

from typing import Any

from gcdata.imageio import BACKGROUNDS  # one background convention for training data and scoring

from .chamfer import CHAMFER_CONVENTION, MeshDistance, chamfer, point_to_mesh_distance, sample_surface
from .image import PSNR_CONVENTION, SSIM_CONVENTION, check_mask, check_pair, psnr, ssim
from .cvcs import CVCS_CONVENTION, cross_view_consistency, cvcs
from .lpips import LPIPS, LPIPS_CONVENTION, LPIPSWeightsError
from .inputs import FrameMismatch, is_path, read_image, read_mask

_LPIPS = None


def default_lpips() -> LPIPS:
    """A process-wide LPIPS model (weights loaded once)."""
    global _LPIPS
    if _LPIPS is None:
        _LPIPS = LPIPS()
    return _LPIPS


def image_metrics(a, b, mask=None, background: str = "white", metrics=("psnr", "ssim", "lpips"),
                  lpips_model: LPIPS | None = None, names=("a", "b")) -> dict:
    """PSNR, SSIM and LPIPS of one image pair (float (H, W, 3) in [0, 1], already composited over ``background``,
    which is recorded), optionally over a boolean mask (H, W). Each of ``a``, ``b`` and ``mask`` may also be a path
    (PNG/JPEG composited over ``background``, or .npy; a mask PNG). Returns the values and the options used."""
    if background not in BACKGROUNDS:
        raise ValueError(f"background must be one of {sorted(BACKGROUNDS)}, got {background!r}")
    if is_path(a) or is_path(b):
        names = (str(a) if is_path(a) else names[0], str(b) if is_path(b) else names[1])
    a = read_image(a, BACKGROUNDS[background]) if is_path(a) else a
    b = read_image(b, BACKGROUNDS[background]) if is_path(b) else b
    mask = read_mask(mask) if is_path(mask) else mask
    a, b = check_pair(a, b, names)
    m = None if mask is None else check_mask(mask, a.shape)
    out: dict[str, Any] = {}
    if "psnr" in metrics:
        out["psnr"] = psnr(a, b, m)
    if "ssim" in metrics:
        out["ssim"] = ssim(a, b, m)
    if "lpips" in metrics:
        out["lpips"] = (lpips_model or default_lpips())(a, b, m)
    extra = [k for k in metrics if k not in ("psnr", "ssim", "lpips")]
    if extra:  # any other image metric of the metric table: computed by the function its spec names
        from .table import metric_function, spec

        for k in extra:
            if spec(k).kind != "image":
                raise ValueError(f"metric {k!r} is not an image metric (kind {spec(k).kind!r})")
            out[k] = float(metric_function(k)(a, b, m))
    out["options"] = {
        "background": background,
        "region": "mask" if m is not None else "full_frame",
        "mask_pixels": int(m.sum()) if m is not None else None,
        "resolution": [int(a.shape[0]), int(a.shape[1])],
        "resampling": "none (inputs must have the same resolution)",
        "color": "sRGB values as stored, in [0, 1]",
    }
    out["conventions"] = {"psnr": PSNR_CONVENTION, "ssim": SSIM_CONVENTION, "lpips": LPIPS_CONVENTION}
    return out


from .folders import image_metrics_folders  # noqa: E402  (uses image_metrics above)

__all__ = [
    "psnr", "ssim", "LPIPS", "LPIPSWeightsError", "default_lpips", "image_metrics", "image_metrics_folders", "chamfer",
    "point_to_mesh_distance", "sample_surface", "MeshDistance", "BACKGROUNDS", "CHAMFER_CONVENTION",
    "cvcs", "cross_view_consistency", "CVCS_CONVENTION", "FrameMismatch",
]
