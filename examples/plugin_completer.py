"""How to plug a trained model into the reference pipeline: an image completer, step by step.

GarmentCrafter's image completer is a diffusion model f_img(I'_i, I_0, R_i, T_i) -> I_i. To evaluate yours with
the toolkit's progressive pipeline (``gceval run --method ours``), write a class like the one below and name it on
the command line -- nothing in gceval needs editing::

    gceval run --method ours --image-completer examples.plugin_completer:NearestColourCompleter

(the module must be importable: on PYTHONPATH, or installed). To give it a short name, register it in your
package's ``pyproject.toml``::

    [project.entry-points."gceval.image_completers"]
    mydiffusion = "mypkg.completer:MyDiffusion"

and run ``gceval run --method ours --image-completer mydiffusion``. Depth completers (``complete_depth``, group
``gceval.depth_completers``) and initial depth estimators (``estimate``, group ``gceval.depth_estimators``) plug in
the same way; see :mod:`gceval.completers` for the three interfaces.

The "model" here is a stand-in that needs no weights (the toolkit never downloads any): it fills every unknown
pixel inside the garment's silhouette with the colour of the nearest known pixel. Where a real model would run its
network, this one calls scipy. The silhouette of view i comes from the classical shape prior, which a real image
completer would predict itself.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from gceval.completers import ImageCompleter
from gceval.completers.classical import ClassicalImageCompleter


class NearestColourCompleter(ImageCompleter):
    """Example plug-in: unknown pixels take the nearest known pixel's colour (a stand-in for a diffusion model)."""

    def __init__(self, options=None):
        self.options = options
        self.silhouette = ClassicalImageCompleter(options)  # where the garment is in view i (the shape prior)

    def begin(self, anchor):
        # once per asset: the input view I_0, its camera, and its depth D_0 (anchor.depth) are known here;
        # a real model would encode I_0 now
        super().begin(anchor)
        self.silhouette.begin(anchor)

    def complete_image(self, step):
        # step.warped.rgb / .mask: I'_i and its known pixels; step.anchor_rgb: I_0; step.R, step.T: pose pi_0 -> pi_i
        _, mask = self.silhouette.complete_image(step)
        known = step.warped.mask
        mask = mask | known
        if not known.any():
            return np.zeros(known.shape + (3,), np.float32), mask
        _, (rows, cols) = ndimage.distance_transform_edt(~known, return_indices=True)
        rgb = step.warped.rgb[rows, cols]  # nearest known colour everywhere
        return np.where(mask[..., None], rgb, 0.0).astype(np.float32), mask
