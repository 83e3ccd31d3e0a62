"""Classical completers (no learning): a shape prior from the input silhouette, and library routines.

The prior (:class:`ShapeProxy`) is the input view's silhouette *inflated* into a closed front/back solid: at a
pixel at distance d from the silhouette edge, in a region of local half-width R (the largest distance-transform
value nearby), the solid is ``2 * thickness * sqrt(2 R d - d^2)`` pixels deep -- a round cross-section flattened
by ``thickness`` -- centred on the plane through the world origin (where the protocol puts every garment). With
``proxy_front`` d0 (and auto, the default, for any D_0 but the inflation's own front) its front is the input view's
estimated depth D_0 instead, the same thickness behind it, so a learned D_0's shape reaches every view's prior. Its
front is the input view's colours; its back is the same colours seen from behind (the front's mirror image), and a
rim joins the two along the silhouette. Projected into a new view (Mitsuba ray casts, :mod:`gcdata.render.scene`)
it gives that view's silhouette, depth and a colour guess:

* :class:`InflationDepthEstimator` -- D_0 = the proxy's front depth;
* :class:`ClassicalImageCompleter` -- I_i = the warped pixels where known, the proxy's colours elsewhere;
* :class:`ClassicalDepthCompleter` -- D_i = the warped depth where known, the proxy's depth elsewhere, shifted by
  the median offset to the warped depth where both exist.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from gcdata.asset import GarmentAsset, Material, MeshPart
from gcdata.camera import Camera

from . import Anchor, DepthCompleter, DepthEstimator, ImageCompleter


class ShapeProxy:
    """The inflated-silhouette solid of one input view, or its thickness behind a given ``front`` z-depth (D_0)
    (see the module docstring)."""

    def __init__(self, rgb: np.ndarray, mask: np.ndarray, camera: Camera, thickness: float = 0.8, stride: int = 2,
                 front: np.ndarray | None = None):
        self.camera = camera
        self.mask = np.asarray(mask, bool)
        d = ndimage.distance_transform_edt(self.mask)
        rows, cols = np.nonzero(self.mask)
        extent = max(int(np.ptp(rows)) + 1, int(np.ptp(cols)) + 1) if len(rows) else 1
        local = ndimage.maximum_filter(d, size=max(3, int(0.15 * extent)) | 1)
        dd = np.maximum(d - 0.5, 0.0)  # distance to the silhouette edge, which lies between pixel centres
        h = np.sqrt(np.maximum(2.0 * np.maximum(local, d) * dd - dd * dd, 0.0))  # half-depth, pixels
        z0 = float(camera.world_to_camera(np.zeros((1, 3)))[0, 2])  # depth of the plane through the origin
        half = thickness * h * z0 / camera.intrinsics.fx  # pixels -> world units at that depth
        if front is None:
            self.front_depth = np.where(self.mask, z0 - half, 0.0).astype(np.float32)
            self.back_depth = np.where(self.mask, z0 + half, 0.0).astype(np.float32)
        else:  # an estimated D_0 as the front, the inflation's thickness behind it
            f = np.asarray(front, np.float64)
            self.front_depth = np.where(self.mask, f, 0.0).astype(np.float32)
            self.back_depth = np.where(self.mask, f + 2.0 * half, 0.0).astype(np.float32)
        self.vertices, self.faces, self.colors = self._mesh(np.asarray(rgb, np.float64), stride)
        self._renderer = None

    def _mesh(self, rgb: np.ndarray, stride: int):
        """Front and back grids through every ``stride``-th pixel, joined by a rim along the silhouette."""
        h, w = self.mask.shape
        grid = np.zeros_like(self.mask)
        grid[::stride, ::stride] = self.mask[::stride, ::stride]
        rows, cols = np.nonzero(grid)
        n = len(rows)
        index = -np.ones((h, w), np.int64)
        index[rows, cols] = np.arange(n)
        pix = np.stack([cols + 0.5, rows + 0.5], axis=1)
        front = self.camera.unproject(pix, self.front_depth[rows, cols].astype(np.float64))
        back = self.camera.unproject(pix, self.back_depth[rows, cols].astype(np.float64))

        def corner(dr: int, dc: int) -> np.ndarray:
            inside = (rows + dr < h) & (cols + dc < w)
            return np.where(inside, index[np.minimum(rows + dr, h - 1), np.minimum(cols + dc, w - 1)], -1)

        # cells of the stride grid: two triangles where all four corners exist, one where exactly three do;
        # wound so that the front faces the input camera
        a, b, c, d = np.arange(n), corner(0, stride), corner(stride, 0), corner(stride, stride)
        full = (b >= 0) & (c >= 0) & (d >= 0)
        tris = [np.stack([a, d, b], 1)[full], np.stack([a, c, d], 1)[full]]
        tris.append(np.stack([a, c, b], 1)[(b >= 0) & (c >= 0) & (d < 0)])
        tris.append(np.stack([a, d, b], 1)[(b >= 0) & (c < 0) & (d >= 0)])
        tris.append(np.stack([a, c, d], 1)[(b < 0) & (c >= 0) & (d >= 0)])
        f = np.concatenate(tris)
        # rim: every edge used by one front triangle joins front and back
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        key = np.sort(e, axis=1)
        uniq, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        rim = e[counts[inv.reshape(-1)] == 1]
        rim_faces = np.concatenate([np.stack([rim[:, 1], rim[:, 0], rim[:, 0] + n], 1),
                                    np.stack([rim[:, 1], rim[:, 0] + n, rim[:, 1] + n], 1)])
        faces = np.concatenate([f, f[:, ::-1] + n, rim_faces])
        colors = np.concatenate([rgb[rows, cols, :3], rgb[rows, cols, :3]])
        return np.concatenate([front, back]), faces.astype(np.int64), np.clip(colors, 0.0, 1.0)

    @property
    def points(self) -> np.ndarray:
        return self.vertices

    def renderer(self):
        if self._renderer is None:
            from gcdata.render.scene import SceneRenderer

            part = MeshPart("proxy", self.vertices, self.faces, Material("proxy"), vertex_colors=self.colors)
            self._renderer = SceneRenderer(GarmentAsset("proxy", None, "proxy", [part]))
        return self._renderer

    def render(self, camera: Camera, samples_per_axis: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The proxy seen from ``camera``: (rgb stored sRGB (H,W,3), z-depth (H,W), mask (H,W))."""
        from gcdata.imageio import linear_to_srgb

        r = self.renderer()
        rgba = r.render_albedo(camera, samples_per_axis)
        depth, mask, _, _ = r.render_geometry(camera)
        alpha = np.maximum(rgba[..., 3:4], 1e-6)
        rgb = np.where(rgba[..., 3:4] > 0, linear_to_srgb(rgba[..., :3] / alpha), 0.0).astype(np.float32)
        return rgb, depth, mask


def proxy_for(anchor: Anchor, options=None) -> ShapeProxy:
    """The anchor's shape proxy, made once per asset and shared by the classical completers; with ``proxy_front``
    d0 (or auto, where D_0 is not the inflation's own front) and D_0 estimated, the proxy whose front is D_0
    (before D_0 is known, e.g. for a depth estimator's prior: the inflated one)."""
    front, depth, cache = getattr(options, "proxy_front", "inflation"), anchor.depth, anchor.cache
    key = "shape_proxy" if front == "inflation" or depth is None else "shape_proxy_d0"
    if key in cache:  # every step asks (twice): the cached proxy, nothing recomputed
        return cache[key]
    mask = anchor.mask if anchor.mask is not None else anchor.image[..., 3] > 0.5
    thickness, stride = getattr(options, "proxy_thickness", 0.8), getattr(options, "proxy_stride", 2)
    if "shape_proxy" not in cache:
        cache["shape_proxy"] = ShapeProxy(anchor.rgb, mask, anchor.camera, thickness, stride)
    inflated = cache["shape_proxy"]
    if depth is not None and key == "shape_proxy_d0":
        # auto, with the classical D_0 (this proxy's own front): the proxy itself, to the bit
        own = front == "auto" and np.array_equal(depth, inflated.front_depth)  # front_depth is 0 off the mask
        cache[key] = inflated if own else ShapeProxy(anchor.rgb, mask, anchor.camera, thickness, stride, front=depth)
    return cache[key]


def _prior(anchor: Anchor, options, camera: Camera):
    cache = anchor.cache.setdefault("proxy_views", {})
    proxy = proxy_for(anchor, options)
    key = (id(proxy), camera.c2w.tobytes())  # the proxy too: the inflated one before D_0 is known, D_0's after
    if key not in cache:
        cache.clear()  # one view at a time: the image and the depth completer of a step share it
        cache[key] = proxy.render(camera)
    return cache[key]


class InflationDepthEstimator(DepthEstimator):
    """D_0 from the inflated silhouette's front (classical: no learning)."""

    def __init__(self, options=None):
        self.options = options

    def estimate(self, anchor: Anchor) -> tuple[np.ndarray, np.ndarray]:
        proxy = proxy_for(anchor, self.options)
        return proxy.front_depth, proxy.mask


class ClassicalImageCompleter(ImageCompleter):
    """Warped pixels where known; the inflated proxy's colours (the input's, mirrored behind) elsewhere."""

    def __init__(self, options=None):
        self.options = options

    def complete_image(self, step):
        rgb_p, _, mask_p = _prior(self.anchor, self.options, step.view.camera)
        known = step.warped.mask
        mask = known | mask_p
        rgb = np.where(known[..., None], step.warped.rgb, rgb_p)
        return np.where(mask[..., None], rgb, 0.0).astype(np.float32), mask


class ClassicalDepthCompleter(DepthCompleter):
    """Warped depth where known; the proxy's depth elsewhere, shifted onto the warped depth (median offset)."""

    def __init__(self, options=None):
        self.options = options

    def complete_depth(self, step, rgb, mask):
        _, depth_p, mask_p = _prior(self.anchor, self.options, step.view.camera)
        known = step.warped.mask
        both = known & mask_p
        offset = float(np.median(step.warped.depth[both] - depth_p[both])) if both.sum() >= 50 else 0.0
        depth = np.where(known, step.warped.depth, np.where(mask_p, depth_p + offset, 0.0))
        return np.where(mask, depth, 0.0).astype(np.float32)
