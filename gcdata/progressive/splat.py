"""Z-buffered surfel splatting of a coloured, oriented point cloud into a camera.

The one forward-warping routine of the toolkit: the simulator's warped partial views, the reference pipeline's
conditions and the CVCS metric all call :func:`splat`.

Each point is a small disc (surfel) with a world-space radius (about one source pixel), a normal and a colour.
Two passes over the (point, pixel) pairs whose pixel centre lies inside the point's projected disc:

1. **visibility** -- per pixel the nearest depth of any covering surfel (a z-buffer); surfels that face away from
   the camera are never drawn (``cull_backfaces``) but still occlude what lies behind them;
2. **resampling** -- the surfels within ``depth_tolerance`` of that nearest depth are blended with tent (bilinear) weights
   of their offset from the pixel centre (a resampling filter, which anti-aliases high-frequency
   fabric instead of picking one point per pixel); depth comes from each surfel's tangent plane intersected with
   the pixel's ray, so it stays exact on slanted surfaces.

A pixel is *known* only where front-layer surfels surround its centre on all four sides (``coverage_test``): the
splat closes gaps between points but never grows the silhouette onto background.
Colours are returned as given (the toolkit passes stored sRGB values in [0, 1]); depth is z-depth, 0 where unknown.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera, transform_points


@dataclass(frozen=True)
class SplatSettings:
    radius_scale: float = 1.0  # multiplies each surfel's radius; <= 0 draws each point into its own pixel only
    min_radius_px: float = 0.75
    max_radius_px: float = 4.0
    depth_tolerance: float = 0.004  # normalised units: surfels this far behind the front one still blend
    cull_backfaces: bool = True
    backface_cos: float = 0.0  # a surfel is culled when cos(normal, direction camera->point) > this
    coverage_test: bool = True
    coverage_radius_px: float = 4.0  # the four surrounding surfels must lie within this offset (L-inf, pixels)
    near: float = 1e-3


@dataclass
class SplatResult:
    rgb: np.ndarray  # (H,W,3) float32
    depth: np.ndarray  # (H,W) float32 z-depth, 0 where not known
    mask: np.ndarray  # (H,W) bool, known pixels
    weight: np.ndarray  # (H,W) float32, sum of resampling weights


def splat(points: np.ndarray, colors: np.ndarray, normals: np.ndarray | None, radii: np.ndarray | None,
          camera: Camera, settings: SplatSettings = SplatSettings()) -> SplatResult:
    """Splat N points (world xyz, colours (N,C), unit normals, world radii) into ``camera``."""
    h, w = camera.height, camera.width
    n_pix = h * w
    k = camera.intrinsics
    pts = np.asarray(points, dtype=np.float32)
    cols = np.asarray(colors, dtype=np.float32)
    if cols.ndim == 1:
        cols = cols[:, None]
    w2c = camera.w2c.astype(np.float32)
    pc = transform_points(w2c, pts)
    keep = pc[:, 2] > settings.near
    nc = None
    if normals is not None:
        nc = transform_points(w2c[:3, :3], np.asarray(normals, dtype=np.float32))  # camera-space normals
    facing = np.ones(len(pts), dtype=bool)
    if nc is not None and settings.cull_backfaces:
        # camera-space direction camera->point is pc itself; facing away when the normal points along it.
        # Back-facing surfels are never drawn, but they still occlude what lies behind them: the far side of a
        # closed or two-sided surface hides whatever is behind it even before that side has been observed.
        cosang = np.einsum("ij,ij->i", nc, pc) / np.maximum(np.linalg.norm(pc, axis=1), 1e-12)
        facing = cosang <= settings.backface_cos
    idx = np.nonzero(keep)[0]
    pc = pc[idx]
    z = pc[:, 2]
    u = k.fx * pc[:, 0] / z + k.cx
    v = k.fy * pc[:, 1] / z + k.cy
    if settings.radius_scale > 0 and radii is not None:
        r_px = np.clip(settings.radius_scale * np.asarray(radii, dtype=np.float32)[idx] * k.fx / z,
                       settings.min_radius_px, settings.max_radius_px)
    else:
        r_px = np.full(len(idx), 0.5, dtype=np.float32)
    inside = (u > -settings.max_radius_px) & (u < w + settings.max_radius_px) & (v > -settings.max_radius_px) & (v < h + settings.max_radius_px)
    sel = np.nonzero(inside)[0]
    idx, pc, z, u, v, r_px = idx[sel], pc[sel], z[sel], u[sel], v[sel], r_px[sel]
    if nc is not None:
        nc = nc[idx]

    # -- (point, pixel) pairs: the pixels whose centres lie within the support s of a point (|dx|, |dy| < s) start at
    # column ceil(u - s - 0.5) and number at most ceil(2 s) per axis; grouping points by that count keeps every
    # group one dense array with few wasted candidates (2 x 2 for s <= 1)
    pair_pt, pair_pix, pair_dx, pair_dy = [], [], [], []
    if settings.radius_scale > 0:
        supp = np.maximum(r_px, 1.0)
        width = np.ceil(2.0 * supp).astype(np.int32)
        bu = np.ceil(u - supp - 0.5).astype(np.int32)
        bv = np.ceil(v - supp - 0.5).astype(np.int32)
    else:  # nearest pixel only: the pixel that contains the point
        supp = np.full(len(u), np.inf, np.float32)
        width = np.ones(len(u), np.int32)
        bu, bv = np.floor(u).astype(np.int32), np.floor(v).astype(np.int32)
    for n_w in np.unique(width):
        g = np.nonzero(width == n_w)[0]
        offs = np.arange(n_w, dtype=np.int32)
        ox, oy = np.meshgrid(offs, offs)
        px = bu[g, None] + ox.ravel()[None, :]
        py = bv[g, None] + oy.ravel()[None, :]
        dx = (px + 0.5 - u[g, None]).astype(np.float32)  # pixel centre minus point, pixels
        dy = (py + 0.5 - v[g, None]).astype(np.float32)
        sg = supp[g, None]
        ok = (np.abs(dx) < sg) & (np.abs(dy) < sg) & (px >= 0) & (px < w) & (py >= 0) & (py < h)
        pair_pt.append(np.broadcast_to(g[:, None], ok.shape)[ok])
        pair_pix.append((py * w + px)[ok])
        pair_dx.append(dx[ok])
        pair_dy.append(dy[ok])
    empty = SplatResult(np.zeros((h, w, cols.shape[1]), np.float32), np.zeros((h, w), np.float32),
                        np.zeros((h, w), bool), np.zeros((h, w), np.float32))
    if not pair_pt or sum(len(p) for p in pair_pt) == 0:
        return empty
    pp = np.concatenate(pair_pt)
    pix = np.concatenate(pair_pix).astype(np.intp)  # once, instead of inside every bincount
    dx = np.concatenate(pair_dx).astype(np.float32)
    dy = np.concatenate(pair_dy).astype(np.float32)

    # depth of each pair: the surfel's tangent plane along the pixel's ray. With the pixel's ray (rx, ry, 1) =
    # the point's own ray + (dx/fx, dy/fy, 0), the plane depth is z / (1 + gx dx + gy dy), with per-point
    # gx = n_x / (fx n.ray), gy = n_y / (fy n.ray); grazing surfels and implausible extrapolations keep z
    zp = z[pp]
    zbuf = zp  # what the z-buffer compares: an extrapolated surfel never claims to be nearer than its own centre
    if nc is not None and settings.radius_scale > 0:
        ray = pc / z[:, None]
        nd = np.einsum("ij,ij->i", nc, ray)
        ok = np.abs(nd) > 0.25 * np.linalg.norm(ray, axis=1)
        safe = np.where(ok, nd, 1.0)
        gx = np.where(ok, nc[:, 0] / (k.fx * safe), 0.0).astype(np.float32)
        gy = np.where(ok, nc[:, 1] / (k.fy * safe), 0.0).astype(np.float32)
        t = gx[pp] * dx + gy[pp] * dy
        t = np.where(np.abs(t) < 2.0 * r_px[pp] / k.fx, t, 0.0)
        zp = (zp / (1.0 + t)).astype(np.float32)
        zbuf = np.maximum(zp, zbuf)

    # pass 1: z-buffer
    zmin = np.full(n_pix, np.inf, dtype=np.float32)
    np.minimum.at(zmin, pix, zbuf)
    front = (zbuf <= zmin[pix] + settings.depth_tolerance) & facing[idx][pp]
    pp, pix, dx, dy, zp = pp[front], pix[front], dx[front], dy[front], zp[front]

    # pass 2: resampling of the front layer with a one-pixel tent (bilinear) kernel: on a regular grid of points
    # this is exactly bilinear interpolation, and a point at a pixel centre reproduces itself (no blur on an
    # identity warp, so a view's CVCS against itself is 1)
    tent = lambda sup: np.maximum(0.0, 1.0 - np.abs(dx) / sup) * np.maximum(0.0, 1.0 - np.abs(dy) / sup)
    # + a tiny floor: pixels that no point reaches within one pixel (magnified regions, reached only by the wider
    # support of their surfels) still get the plain mean of those surfels; anywhere else the floor is negligible
    wgt = tent(1.0).astype(np.float64) + 1e-9
    wsum = np.bincount(pix, weights=wgt, minlength=n_pix)
    acc_z = np.bincount(pix, weights=wgt * zp, minlength=n_pix)
    src_cols = cols[idx][pp]
    acc_c = np.stack([np.bincount(pix, weights=wgt * src_cols[:, c], minlength=n_pix) for c in range(cols.shape[1])], 1)
    known = wsum > 0
    if settings.coverage_test and settings.radius_scale > 0:
        # each front pair votes for the quadrant (of the pixel centre) its point lies in; a pixel is surrounded when
        # all four quadrants have a vote. A point exactly at the centre (the identity warp) votes for all four.
        near = (np.abs(dx) < settings.coverage_radius_px) & (np.abs(dy) < settings.coverage_radius_px)
        quad = (dx <= 0).astype(np.int64) + 2 * (dy <= 0).astype(np.int64)  # point right of / below the centre
        votes = pix[near].astype(np.int64) * 4 + quad[near]
        centre = pix[(dx * dx + dy * dy) < 1e-4].astype(np.int64) * 4
        votes = np.concatenate([votes, centre, centre + 1, centre + 2, centre + 3])
        quadrants = np.bincount(votes, minlength=4 * n_pix).reshape(n_pix, 4) > 0
        known &= quadrants.all(axis=1)
        # one pixel of margin towards pixels no surfel reaches at all (background): a silhouette seen from a new
        # angle ends somewhere between two rows of surfels, so the outermost row of pixels is not trusted
        uncovered = (wsum == 0).reshape(h, w)
        margin = np.zeros((h, w), bool)
        margin[1:, :] |= uncovered[:-1, :]
        margin[:-1, :] |= uncovered[1:, :]
        margin[:, 1:] |= uncovered[:, :-1]
        margin[:, :-1] |= uncovered[:, 1:]
        known &= ~margin.reshape(-1)
    safe = np.where(known, wsum, 1.0)
    rgb = np.where(known[:, None], acc_c / safe[:, None], 0.0).astype(np.float32)
    depth = np.where(known, acc_z / safe, 0.0).astype(np.float32)
    return SplatResult(rgb.reshape(h, w, -1), depth.reshape(h, w), known.reshape(h, w),
                       wsum.reshape(h, w).astype(np.float32))
