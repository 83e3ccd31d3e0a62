"""CVCS, cross-view consistency: CVCS = 1 - sum(|I - I'| * m') / sum(m').

I is the synthesized image at view pi, I' the partial image projected from an observed view pi_0 with its known
depth, m' the projection (known) mask. |I - I'| is the per-pixel absolute difference averaged over the RGB channels,
images in [0, 1] as stored (sRGB). The projection is the toolkit's one forward warp
(:func:`gcdata.progressive.warp.warp_view`, the same code as the simulator's warps) and the score its
:func:`gcdata.progressive.warp.consistency`.
"""
from __future__ import annotations

import numpy as np

from gcdata.camera import Camera
from gcdata.progressive.splat import SplatSettings
from gcdata.progressive.warp import CONSISTENCY_CONVENTION, consistency, warp_view

CVCS_CONVENTION = CONSISTENCY_CONVENTION
cvcs = consistency


def cross_view_consistency(image: np.ndarray, camera: Camera, observed_rgb: np.ndarray, observed_depth: np.ndarray,
                           observed_mask: np.ndarray, observed_camera: Camera,
                           settings: SplatSettings = SplatSettings()) -> dict:
    """Project the observed view (rgb, z-depth, mask at ``observed_camera``) into ``camera`` and score ``image``."""
    warped = warp_view(observed_camera, observed_rgb, observed_depth, observed_mask, camera, settings)
    return {"cvcs": cvcs(image[..., :3], warped.rgb, warped.mask), "known_pixels": int(warped.mask.sum()),
            "convention": CVCS_CONVENTION}
