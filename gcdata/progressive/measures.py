"""The error-reduction measures of the progressive loop (GarmentCrafter Sec. 3.3 and this toolkit's free-space
check): depth alignment, free-space occlusion, open-hole detection. Pure functions of arrays and cameras."""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..camera import Camera


def fit_scale_shift(src: np.ndarray, dst: np.ndarray) -> tuple[float, float]:
    """Least-squares s, t with s * src + t ~ dst (one trimmed re-fit drops the worst 10%)."""
    a = np.stack([src, np.ones_like(src)], axis=1).astype(np.float64)
    s, t = np.linalg.lstsq(a, dst.astype(np.float64), rcond=None)[0]
    res = np.abs(s * src + t - dst)
    keep = res <= np.quantile(res, 0.9)
    if keep.sum() >= 10:
        s, t = np.linalg.lstsq(a[keep], dst[keep].astype(np.float64), rcond=None)[0]
    return float(s), float(t)


def unseen_occlusion(camera: Camera, depth: np.ndarray, known: np.ndarray, history: list[tuple[Camera, np.ndarray, np.ndarray]],
                     samples: int, margin: float, tolerance: float, reach: float = 0.6) -> np.ndarray:
    """Known pixels whose ray, on its way to the warped surface, passes through space that no earlier view saw
    to be empty: a surface nobody has observed yet may hide the warped point there (e.g. the back of a near leg
    in front of the far leg at a +-120 degree step). Returns the pixels to drop from the known mask.

    A 3D point is seen empty by an earlier view when it projects outside that view's mask, or lies in front of
    its observed depth by more than ``tolerance``. Samples run from ``reach`` in front of the surface to
    ``margin`` in front of it (normalised units)."""
    rows, cols = np.nonzero(known)
    if len(rows) == 0 or not history:
        return np.zeros_like(known)
    pix = np.stack([cols + 0.5, rows + 0.5], axis=1)
    z = depth[rows, cols].astype(np.float64)
    t = np.linspace(0.0, 1.0, samples)
    zs = np.maximum(z[:, None] - reach, 1e-3) * (1 - t[None, :]) + (z[:, None] - margin) * t[None, :]  # (N,S)
    pts = camera.unproject(np.repeat(pix[:, None, :], samples, axis=1), zs).reshape(-1, 3)
    free = seen_empty(pts, history, tolerance)
    blocked = ~free.reshape(len(rows), samples).all(axis=1)
    out = np.zeros_like(known)
    out[rows[blocked], cols[blocked]] = True
    return out


def seen_empty(points: np.ndarray, history: list[tuple[Camera, np.ndarray, np.ndarray]], tolerance: float) -> np.ndarray:
    """For each world point (N,3): whether a view of ``history`` [(camera, depth, mask)] saw its place empty -- it
    projects outside that view's frame or mask, or lies more than ``tolerance`` in front of the depth observed there
    (normalised units). The free-space test of :func:`unseen_occlusion` and of the new points' check."""
    free = np.zeros(len(points), dtype=bool)
    pending = np.arange(len(points))
    for cam, d, m in reversed(history):  # the latest views are the likeliest to clear a point: test them first
        if len(pending) == 0:
            break
        uv, zc = cam.project(points[pending])
        c = np.floor(uv[:, 0]).astype(np.int64)
        r = np.floor(uv[:, 1]).astype(np.int64)
        inside = (c >= 0) & (c < cam.width) & (r >= 0) & (r < cam.height) & (zc > 0)
        ci, ri = np.clip(c, 0, cam.width - 1), np.clip(r, 0, cam.height - 1)
        empty = ~inside | ~m[ri, ci] | (zc < d[ri, ci] - tolerance)
        free[pending[empty]] = True
        pending = pending[~empty]
    return free


def carving_view(camera: Camera, depth: np.ndarray, mask: np.ndarray, border_px: int) -> tuple[Camera, np.ndarray, np.ndarray]:
    """A view as the new points' free-space check uses it: its mask grown by ``border_px`` and each pixel's depth
    the nearest observed within ``border_px`` (0 where none), so that a true point at a silhouette rim or a depth
    edge, which may project onto a pixel just outside the mask or onto the farther side of the edge, is not taken
    for one in empty space."""
    if border_px <= 0:
        return camera, depth, mask
    size = 2 * border_px + 1
    near = ndimage.minimum_filter(np.where(mask, depth, np.inf), size=size, mode="constant", cval=np.inf)
    grown = ndimage.binary_dilation(mask, iterations=border_px)
    return camera, np.where(np.isfinite(near), near, 0.0), grown


def open_holes(depth: np.ndarray, mask: np.ndarray, candidate: np.ndarray, epsilon: float, edge_threshold: float,
               min_px: int) -> np.ndarray:
    """Pixels of ``candidate`` that belong to open holes: connected regions (cut by depth edges) of which more than
    ``epsilon`` of the boundary pixels are nearer than the region's mean depth -- the inside of a garment seen
    through an opening (neck, sleeve, hem)."""
    d = np.where(mask, depth, 1e6)  # background: far away, so every silhouette is an edge
    # an edge pixel is the *nearer* side of a depth jump (the occluding rim); the far side stays with its region
    edge = np.zeros_like(mask)
    for axis in (0, 1):
        a = d[:-1] if axis == 0 else d[:, :-1]
        b = d[1:] if axis == 0 else d[:, 1:]
        jump = np.abs(b - a) > edge_threshold
        if axis == 0:
            edge[:-1] |= jump & (a < b)
            edge[1:] |= jump & (b < a)
        else:
            edge[:, :-1] |= jump & (a < b)
            edge[:, 1:] |= jump & (b < a)
    regions, n = ndimage.label(candidate & ~edge)
    holes = np.zeros_like(mask)
    if n == 0:
        return holes
    objects = ndimage.find_objects(regions)
    for lab, sl in enumerate(objects, start=1):
        if sl is None:
            continue
        sl = tuple(slice(max(s.start - 2, 0), s.stop + 2) for s in sl)
        reg = regions[sl] == lab
        if reg.sum() < min_px:
            continue
        ring = ndimage.binary_dilation(reg, iterations=2) & ~reg & mask[sl]
        if ring.sum() == 0:
            continue
        mean_depth = depth[sl][reg].mean()
        nearer = np.mean(depth[sl][ring] < mean_depth)
        if nearer > epsilon:
            holes[sl] |= reg
    return holes
