"""``mirror``: a floor baseline that needs no learning -- the input view's surface (its depth from the classical
inflation estimator) closed by its mirror image behind it (:class:`gceval.completers.classical.ShapeProxy`)."""
from __future__ import annotations

from ..completers import Anchor
from ..completers.classical import proxy_for
from ..config import MethodOptions, ShapePriorOptions
from . import ColoredMesh, Method, MethodInput, Reconstruction


class Mirror(Method):
    """The frontal surface closed by its mirror image behind it (no learning; a floor)."""

    option_sections = (ShapePriorOptions,)

    def __init__(self, options: MethodOptions | None = None):
        super().__init__(options or MethodOptions())

    def describe(self) -> dict:
        return {"proxy_thickness": self.options.proxy_thickness, "proxy_stride": self.options.proxy_stride}

    def reconstruct(self, inp: MethodInput) -> Reconstruction:
        anchor = Anchor(inp.image, inp.camera, inp.seed)
        proxy = proxy_for(anchor, self.options)
        return Reconstruction(proxy.vertices, proxy.colors, None, ColoredMesh(proxy.vertices, proxy.faces, proxy.colors),
                              info=self.describe())
