"""Oracle completers: the ground truth itself, rendered at whatever view the pipeline asks for. They isolate the
pipeline's own error (merging, meshing) from the completers'; a method that uses them saw the ground truth, and its
results say so."""
from __future__ import annotations

import numpy as np

from gcdata.camera import Camera

from . import Anchor, DepthCompleter, DepthEstimator, ImageCompleter


class GroundTruthRenderer:
    """Renders the ground-truth mesh of a protocol render folder at any camera, with the protocol's settings; the
    colour is 8-bit quantised as the stored ground-truth images are."""

    def __init__(self, asset_dir, spp: int, seed: int):
        from gcdata.render.scene import SceneRenderer, settings_of_render

        self.asset_dir = asset_dir
        # the lighting and sampler the ground truth was made with, at the protocol's count
        self.renderer = SceneRenderer(asset_dir.load_mesh(), settings_of_render(asset_dir.meta(), spp,
                                                                                   str(asset_dir.meta_path)))
        self.seed = int(seed)
        self._cache: dict[bytes, tuple] = {}

    def render(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rgb stored sRGB (H,W,3), z-depth (H,W), mask (H,W)) of the ground truth at ``camera``."""
        from gcdata.layout.render import encode_rgba

        key = camera.c2w.tobytes()
        if key not in self._cache:
            if len(self._cache) > 4:
                self._cache.clear()
            r = self.renderer.render_view(camera, self.seed)
            rgb = encode_rgba(r.rgba)[..., :3].astype(np.float32) / 255.0
            self._cache[key] = (rgb, r.depth, r.mask)
        return self._cache[key]


def _truth(anchor: Anchor) -> GroundTruthRenderer:
    """The ground truth's renderer, made once per asset from what the method was given
    (:class:`gceval.methods.GroundTruth`) and shared by the oracle completers."""
    if anchor.ground_truth is None:
        raise RuntimeError("an oracle completer needs the ground truth; only a method that declares "
                           "uses_ground_truth gets it")
    if "ground_truth_renderer" not in anchor.cache:
        g = anchor.ground_truth
        anchor.cache["ground_truth_renderer"] = GroundTruthRenderer(g.asset_dir, g.spp, g.seed)
    return anchor.cache["ground_truth_renderer"]


class GroundTruthDepthEstimator(DepthEstimator):
    """D_0 = the ground-truth depth of the input view."""

    uses_ground_truth = True

    def __init__(self, options=None):
        self.options = options

    def estimate(self, anchor: Anchor):
        _, depth, mask = _truth(anchor).render(anchor.camera)
        return depth, mask


class GroundTruthImageCompleter(ImageCompleter):
    """I_i = the ground-truth render of view i."""

    uses_ground_truth = True

    def __init__(self, options=None):
        self.options = options

    def complete_image(self, step):
        rgb, _, mask = _truth(self.anchor).render(step.view.camera)
        return rgb, mask


class GroundTruthDepthCompleter(DepthCompleter):
    """D_i = the ground-truth depth of view i."""

    uses_ground_truth = True

    def __init__(self, options=None):
        self.options = options

    def complete_depth(self, step, rgb, mask):
        return _truth(self.anchor).render(step.view.camera)[1]
