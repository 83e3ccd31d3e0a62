"""CVCS, cross-view consistency: CVCS = 1 - sum(|I - I'| * m') / sum(m').

I is the synthesized image at view pi, I' the partial image projected from an observed view pi_0 with its known
depth, m' the projection (known) mask. |I - I'| is the per-pixel absolute difference averaged over the RGB channels,
images in [0, 1] as stored (sRGB). The projection uses the toolkit's one camera model and splatting routine
(:mod:`gcdata.camera`, :func:`gcdata.splat.splat`), the same code as the simulator's warps.
"""
from __future__ import annotations

import numpy as np

from gcdata.camera import Camera
from gcdata.pointcloud import from_view
from gcdata.splat import SplatSettings, splat

CVCS_CONVENTION = ("CVCS = 1 - sum(|I - I'| m') / sum(m'), |.| the per-pixel mean absolute difference over RGB in "
                   "[0, 1] (stored sRGB), m' the known mask of the splatted projection of the observed view")


def cvcs(image: np.ndarray, projected: np.ndarray, mask: np.ndarray) -> float:
    """CVCS of a synthesized ``image`` against a ``projected`` partial image over its known ``mask``."""
    image = np.asarray(image, dtype=np.float64)
    projected = np.asarray(projected, dtype=np.float64)
    mask = np.asarray(mask, dtype=bool)
    if image.shape != projected.shape or image.shape[:2] != mask.shape:
        raise ValueError(f"CVCS needs equal shapes: image {image.shape}, projected {projected.shape}, mask {mask.shape}")
    if not mask.any():
        raise ValueError("CVCS is undefined for an empty projection mask (no pixel of the observed view lands here)")
    if not (np.isfinite(image[mask]).all() and np.isfinite(projected[mask]).all()):
        raise ValueError("CVCS input has NaN or infinite values inside the mask")
    diff = np.abs(image - projected).mean(axis=-1) if image.ndim == 3 else np.abs(image - projected)
    return float(1.0 - diff[mask].sum() / mask.sum())


def cross_view_consistency(image: np.ndarray, camera: Camera, observed_rgb: np.ndarray, observed_depth: np.ndarray,
                           observed_mask: np.ndarray, observed_camera: Camera,
                           settings: SplatSettings = SplatSettings()) -> dict:
    """Project the observed view (rgb, z-depth, mask at ``observed_camera``) into ``camera`` and score ``image``."""
    cloud = from_view(observed_camera, observed_rgb, observed_depth, observed_mask, 0)
    warped = splat(cloud.xyz, cloud.rgb, cloud.normal, cloud.radius, camera, settings)
    return {"cvcs": cvcs(image[..., :3], warped.rgb, warped.mask), "known_pixels": int(warped.mask.sum()),
            "convention": CVCS_CONVENTION}
