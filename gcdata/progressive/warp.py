"""Warping one observed view into another camera, and how well an image agrees with such a warp.

:func:`warp_view` is what the progressive loop does to its cloud at every step, for a single view: unproject the
observed view into surfels (:func:`gcdata.progressive.surfels.from_view`) and splat them into the target camera.
:func:`consistency` is the agreement score of an image with a warp over its known mask -- the formula behind the
CVCS metric (:mod:`gceval.metrics.cvcs` presents it) and the simulator's per-step check of its warps.
"""
from __future__ import annotations

import numpy as np

from ..camera import Camera
from .splat import SplatResult, SplatSettings, splat
from .surfels import from_view

CONSISTENCY_CONVENTION = ("CVCS = 1 - sum(|I - I'| m') / sum(m'), |.| the per-pixel mean absolute difference over RGB "
                          "in [0, 1] (stored sRGB), m' the known mask of the splatted projection of the observed view")


def warp_view(observed_camera: Camera, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, camera: Camera,
              settings: SplatSettings = SplatSettings()) -> SplatResult:
    """The observed view (rgb, z-depth, mask at ``observed_camera``) warped into ``camera``."""
    cloud = from_view(observed_camera, rgb, depth, mask, 0)
    return splat(cloud.xyz, cloud.rgb, cloud.normal, cloud.radius, camera, settings)


def consistency(image: np.ndarray, projected: np.ndarray, mask: np.ndarray) -> float:
    """1 - mean absolute difference of ``image`` and a ``projected`` (warped) image over its known ``mask``."""
    image, projected, mask = np.asarray(image), np.asarray(projected), np.asarray(mask, dtype=bool)
    if image.shape != projected.shape or image.shape[:2] != mask.shape:
        raise ValueError(f"CVCS needs equal shapes: image {image.shape}, projected {projected.shape}, mask {mask.shape}")
    if not mask.any():
        raise ValueError("CVCS is undefined for an empty projection mask (no pixel of the observed view lands here)")
    a, b = image[mask].astype(np.float64), projected[mask].astype(np.float64)  # only the masked pixels, in order
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("CVCS input has NaN or infinite values inside the mask")
    diff = np.abs(a - b).mean(axis=-1) if image.ndim == 3 else np.abs(a - b)
    return float(1.0 - diff.sum() / mask.sum())
