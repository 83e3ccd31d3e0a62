"""Plug-in parts the tests name on the command line (``--method plugin_parts:...``): nothing in gceval knows them."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from gcdata.config import Config, key
from gceval.completers import DepthCompleter
from gceval.methods import ColoredMesh, Method, Reconstruction


class Ellipsoid(Method):
    """A plug-in method: an ellipsoid filling the input silhouette's bounding box, in the mean input colour."""

    def reconstruct(self, inp):
        import trimesh

        alpha = inp.image[..., 3] > 0.5
        colour = inp.image[alpha, :3].mean(axis=0)
        s = trimesh.creation.icosphere(subdivisions=3)
        v = s.vertices * np.array([0.35, 0.5, 0.15])
        return Reconstruction(points=v, colors=np.tile(colour, (len(v), 1)),
                              mesh=ColoredMesh(v, s.faces, np.tile(colour, (len(v), 1))), info={"plugin": True})


@dataclass
class EllipsoidOptions(Config):
    """The options ScaledEllipsoid declares of its own."""

    half_height: float = key(0.5, help="half the ellipsoid's height, normalised units", gt=0, le=1)
    colour: str = key("mean", help="mean: the input's mean colour; white", choices=("mean", "white"))


class ScaledEllipsoid(Ellipsoid):
    """A plug-in method with options of its own (--method-option half_height=0.3 colour=white)."""

    Options = EllipsoidOptions

    def reconstruct(self, inp):
        import trimesh

        o = self.method_options
        alpha = inp.image[..., 3] > 0.5
        colour = inp.image[alpha, :3].mean(axis=0) if o.colour == "mean" else np.ones(3)
        s = trimesh.creation.icosphere(subdivisions=3)
        v = s.vertices * np.array([0.35, o.half_height, 0.15])
        return Reconstruction(points=v, colors=np.tile(colour, (len(v), 1)),
                              mesh=ColoredMesh(v, s.faces, np.tile(colour, (len(v), 1))), info={"plugin": True})


class FlatDepth(DepthCompleter):
    """A plug-in depth completer: the warped depth where known, the median known depth elsewhere."""

    def __init__(self, options=None):
        self.options = options

    def complete_depth(self, step, rgb, mask):
        known = step.warped.mask
        fill = float(np.median(step.warped.depth[known])) if known.any() else 2.0
        return np.where(known, step.warped.depth, fill).astype(np.float32)


class _Bad(Method):
    def reconstruct(self, inp):
        return Reconstruction(points=np.zeros((10, 3)), colors=np.zeros((10, 3)))


class EmptyCloud(_Bad):
    def reconstruct(self, inp):
        return Reconstruction(points=np.zeros((0, 3)))


class NaNPoints(_Bad):
    def reconstruct(self, inp):
        p = np.random.default_rng(inp.seed).normal(size=(100, 3))
        p[7, 1] = np.nan
        return Reconstruction(points=p)


class WrongImageSize(_Bad):
    synthesizes = True

    def synthesize(self, inp, cameras):
        return [np.zeros((8, 8, 4)) for _ in cameras]


class Raises(_Bad):
    def reconstruct(self, inp):
        raise RuntimeError("model weights missing")


class Hangs(_Bad):
    def reconstruct(self, inp):
        while True:
            time.sleep(0.05)


class CopiesTruth(Ellipsoid):
    """Synthesizes the ground truth's own eval6 images (read from its render folder): must score PSNR inf (null)."""

    uses_ground_truth = True
    synthesizes = True

    def synthesize(self, inp, cameras):
        gt = inp.ground_truth.asset_dir
        views = sorted((v for v in gt.views() if v.trajectory == "eval6"), key=lambda v: v.index)
        return [gt.read_rgba(v.files) for v in views]


class Hostile(_Bad):
    """A method that misbehaves by asset: exits (``*_exits``), segfaults (``*_segv``), or returns one point."""

    def reconstruct(self, inp):
        if inp.asset_id.endswith("exits"):
            raise SystemExit(4)
        if inp.asset_id.endswith("segv"):
            import ctypes

            ctypes.string_at(0)  # reads address 0: SIGSEGV
        return Reconstruction(points=np.zeros((1, 3)), colors=np.full((1, 3), 0.5))
