"""Coloured, oriented point clouds made from views (depth map + image), as the progressive loop accumulates them.

Every point keeps its colour (stored sRGB in [0, 1]), a unit normal estimated from the depth map it came from
(facing that camera), a surfel radius (world units, about one pixel of its source view) and the step that added it.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.spatial import cKDTree

from ..camera import Camera


@dataclass
class PointCloud:
    xyz: np.ndarray  # (N,3) float32 world
    rgb: np.ndarray  # (N,3) float32 stored sRGB in [0, 1]
    normal: np.ndarray  # (N,3) float32 unit, world
    radius: np.ndarray  # (N,) float32 world units
    step: np.ndarray  # (N,) int16

    def __len__(self) -> int:
        return len(self.xyz)

    @classmethod
    def empty(cls) -> "PointCloud":
        return cls(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
                   np.zeros(0, np.float32), np.zeros(0, np.int16))

    def select(self, keep: np.ndarray) -> "PointCloud":
        return PointCloud(*[getattr(self, f.name)[keep] for f in fields(self)])

    def concat(self, other: "PointCloud") -> "PointCloud":
        return PointCloud(*[np.concatenate([getattr(self, f.name), getattr(other, f.name)]) for f in fields(self)])


def depth_normals(camera: Camera, depth: np.ndarray, mask: np.ndarray, max_jump: float = 0.02) -> np.ndarray:
    """World-space unit normals (H,W,3) from a z-depth map by central differences of the unprojected points
    (one-sided where a neighbour is missing or across a depth jump > ``max_jump``), facing the camera."""
    full_mask = mask.astype(bool)
    out = np.zeros(depth.shape + (3,), dtype=np.float32)
    rows, cols = np.nonzero(full_mask)
    if len(rows) == 0:
        return out
    # work on the mask's bounding box (plus one pixel): the garment covers a small part of the frame
    r0, r1 = max(rows.min() - 1, 0), min(rows.max() + 2, depth.shape[0])
    c0, c1 = max(cols.min() - 1, 0), min(cols.max() + 2, depth.shape[1])
    depth = depth[r0:r1, c0:c1]
    valid = full_mask[r0:r1, c0:c1]
    h, w = depth.shape
    pts = camera.unproject(camera.pixel_centers()[r0:r1, c0:c1], depth.astype(np.float64))  # (h,w,3) world

    def diff(axis: int) -> tuple[np.ndarray, np.ndarray]:
        fwd = np.zeros_like(pts)
        bwd = np.zeros_like(pts)
        okf = np.zeros((h, w), bool)
        okb = np.zeros((h, w), bool)
        if axis == 1:
            fwd[:, :-1] = pts[:, 1:] - pts[:, :-1]
            okf[:, :-1] = valid[:, 1:] & valid[:, :-1] & (np.abs(depth[:, 1:] - depth[:, :-1]) < max_jump)
            bwd[:, 1:] = fwd[:, :-1]
            okb[:, 1:] = okf[:, :-1]
        else:
            fwd[:-1] = pts[1:] - pts[:-1]
            okf[:-1] = valid[1:] & valid[:-1] & (np.abs(depth[1:] - depth[:-1]) < max_jump)
            bwd[1:] = fwd[:-1]
            okb[1:] = okf[:-1]
        both = okf & okb
        d = np.where(both[..., None], fwd + bwd, np.where(okf[..., None], fwd, np.where(okb[..., None], bwd, 0.0)))
        return d, okf | okb

    du, oku = diff(1)
    dv, okv = diff(0)
    n = np.cross(du, dv)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    good = oku & okv & (norm[..., 0] > 1e-12)
    view = pts - camera.center  # camera -> point
    fallback = -view / np.maximum(np.linalg.norm(view, axis=-1, keepdims=True), 1e-12)
    n = np.where(good[..., None], n / np.maximum(norm, 1e-12), fallback)
    flip = np.sum(n * view, axis=-1) > 0
    n[flip] *= -1.0
    n[~valid] = 0.0
    out[r0:r1, c0:c1] = n
    return out


def from_view(camera: Camera, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, step: int,
              normals: np.ndarray | None = None, grazing_cos_min: float = 0.5) -> PointCloud:
    """Unproject the masked pixels of one view into a point cloud (surfel radius = one pixel's footprint,
    widened where the surface is seen at a grazing angle)."""
    if normals is None:
        normals = depth_normals(camera, depth, mask)
    xyz, rc = camera.unproject_depth_map(depth.astype(np.float64), mask)
    r, c = rc[:, 0], rc[:, 1]
    n = normals[r, c]
    ray = xyz - camera.center
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-12)
    cos = np.abs(np.sum(n * ray, axis=1))
    pixel = depth[r, c] / camera.intrinsics.fx  # world size of one pixel at that depth
    radius = pixel / np.clip(cos, grazing_cos_min, 1.0)  # at most 1/grazing_cos_min pixels
    return PointCloud(xyz.astype(np.float32), rgb[r, c, :3].astype(np.float32), n.astype(np.float32),
                      radius.astype(np.float32), np.full(len(xyz), step, np.int16))


def statistical_outliers(candidates: np.ndarray, reference: np.ndarray, k: int = 8, std_ratio: float = 2.0) -> np.ndarray:
    """Boolean mask of candidate points whose mean distance to their ``k`` nearest neighbours (in ``reference`` plus
    the candidates themselves) exceeds mean + ``std_ratio`` * std of that statistic over the candidates
    (statistical outlier removal, as in PCL/Open3D)."""
    if len(candidates) <= k:
        return np.zeros(len(candidates), bool)
    if len(reference):
        # only reference points near the candidates can be their neighbours: keep those in the candidates'
        # bounding box grown by a margin (the tree then need not hold the whole cloud)
        lo, hi = candidates.min(axis=0), candidates.max(axis=0)
        margin = 0.05 * float(np.max(hi - lo)) + 1e-6
        near = np.all((reference >= lo - margin) & (reference <= hi + margin), axis=1)
        cloud = np.concatenate([reference[near], candidates])
    else:
        cloud = candidates
    tree = cKDTree(cloud, balanced_tree=False, compact_nodes=False)
    d, _ = tree.query(candidates, k=k + 1, workers=-1)  # first neighbour is the point itself
    mean_d = d[:, 1:].mean(axis=1)
    return mean_d > mean_d.mean() + std_ratio * mean_d.std()
