"""Bi-directional point-to-mesh Chamfer distance and F-score (GarmentCrafter protocol).

Conventions (written into every result):

* ``pred_to_gt``: mean over the predicted points of the unsquared Euclidean distance to the ground-truth mesh
  *surface* (closest point on any triangle). A predicted mesh is first sampled uniformly on its surface (``samples``
  points, same seeded generator).
* ``gt_to_pred``: mean over ``samples`` points sampled uniformly (area-weighted) on the ground-truth surface of the
  distance to the prediction: its mesh surface if it has faces, else its nearest point.
* ``chamfer`` = (pred_to_gt + gt_to_pred) / 2, in the units of the inputs (normalised units).
* F-score at ``threshold`` (default 0.01): precision = fraction of predicted points with distance < threshold,
  recall = fraction of GT samples with distance < threshold, F = 2PR / (P + R) (0 when both are 0).

Point-to-mesh distances are exact (float64), from libigl's AABB tree (see MeshDistance).
:func:`point_triangle_distance2` is a plain vectorised point-triangle distance kept as the brute-force reference the
tests check the tree against.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

CHAMFER_CONVENTION = (
    "bi-directional point-to-mesh Chamfer: pred_to_gt = mean unsquared L2 distance of predicted points (or surface "
    "samples of a predicted mesh) to the GT mesh surface; gt_to_pred = mean distance of uniform GT surface samples to "
    "the prediction (its surface if a mesh, else nearest point); chamfer = mean of both; F-score with strict < threshold"
)


def _as_mesh(mesh):
    """(vertices float64 (V,3), faces int64 (F,3)) from a trimesh.Trimesh or a (vertices, faces) pair."""
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        v, f = mesh.vertices, mesh.faces
    else:
        v, f = mesh
    v = np.asarray(v, dtype=np.float64)
    f = np.asarray(f)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"mesh vertices must have shape (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or f.shape[0] == 0:
        raise ValueError(f"mesh faces must have shape (F, 3) with F > 0, got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"mesh faces must be integer indices, got dtype {f.dtype}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"mesh faces index vertices out of range [0, {len(v)})")
    if not np.all(np.isfinite(v)):
        raise ValueError("mesh vertices contain NaN or infinite values")
    return v, f.astype(np.int64)


def _as_points(points, name="points"):
    from gcdata.assets import check_points

    return check_points(points, name)


def _seg_dist2(p, a, b):
    ab = b - a
    ap = p - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", ap, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
    d = ap - t[:, None] * ab
    return np.einsum("ij,ij->i", d, d)


def point_triangle_distance2(p, a, b, c):
    """Exact squared distance of points p (M,3) to triangles (a, b, c) (each (M,3)), row by row.

    The closest point is the orthogonal projection when it falls inside the triangle, otherwise it lies on an edge;
    degenerate (zero-area) triangles reduce to their edges."""
    ab, ac = b - a, c - a
    n = np.cross(ab, ac)
    nn = np.einsum("ij,ij->i", n, n)
    ap = p - a
    # barycentric coordinates of the projection (Cramer's rule on the normal equations)
    d00 = np.einsum("ij,ij->i", ab, ab)
    d01 = np.einsum("ij,ij->i", ab, ac)
    d11 = np.einsum("ij,ij->i", ac, ac)
    d20 = np.einsum("ij,ij->i", ap, ab)
    d21 = np.einsum("ij,ij->i", ap, ac)
    den = d00 * d11 - d01 * d01
    ok = den > 1e-300
    sden = np.where(ok, den, 1.0)
    v = (d11 * d20 - d01 * d21) / sden
    w = (d00 * d21 - d01 * d20) / sden
    inside = ok & (v >= 0) & (w >= 0) & (v + w <= 1)
    plane = np.einsum("ij,ij->i", ap, n) ** 2 / np.where(nn > 0, nn, 1.0)
    edge = np.minimum(np.minimum(_seg_dist2(p, a, b), _seg_dist2(p, b, c)), _seg_dist2(p, c, a))
    return np.where(inside, np.minimum(plane, edge), edge)


class MeshDistance:
    """Exact unsigned distance (float64) from points to a triangle mesh surface; build once, query many times.

    libigl's AABB tree (``igl.AABB.squared_distance``, compiled, exact closest point on each candidate triangle):
    a library for the per-point closest-triangle search, as the protocol asks, instead of a Python loop."""

    def __init__(self, vertices, faces, workers: int = -1):
        import igl

        self.vertices, self.faces = _as_mesh((vertices, faces))
        self._v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self._f = np.ascontiguousarray(self.faces, dtype=np.int64)
        self._tree = igl.AABB()
        self._tree.init(self._v, self._f)

    def __call__(self, points) -> np.ndarray:
        p = np.ascontiguousarray(_as_points(points), dtype=np.float64)
        d2, _, _ = self._tree.squared_distance(self._v, self._f, p)
        return np.sqrt(np.maximum(np.asarray(d2, dtype=np.float64).reshape(-1), 0.0))


def point_to_mesh_distance(points, vertices, faces) -> np.ndarray:
    """Exact unsigned Euclidean distance of each point (N,3) to the surface of the mesh (vertices, faces)."""
    return MeshDistance(vertices, faces)(points)


def sample_surface(mesh, n: int, rng: np.random.Generator, return_faces: bool = False):
    """``n`` points uniformly distributed (area-weighted) on a mesh surface, drawn from the generator ``rng``
    (with ``return_faces``, also the index of the face each point lies on)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (pass np.random.default_rng(seed))")
    if n <= 0:
        raise ValueError(f"number of samples must be positive, got {n}")
    v, f = _as_mesh(mesh)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = area.sum()
    if not total > 0:
        raise ValueError("mesh has zero surface area")
    fi = rng.choice(len(f), size=n, p=area / total)
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    t = tri[fi]
    pts = (1 - r1)[:, None] * t[:, 0] + (r1 * (1 - r2))[:, None] * t[:, 1] + (r1 * r2)[:, None] * t[:, 2]
    return (pts, fi) if return_faces else pts


def _fscore(d_pred, d_gt, threshold):
    precision = float(np.mean(d_pred < threshold))
    recall = float(np.mean(d_gt < threshold))
    f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return precision, recall, f


def chamfer(pred, gt_mesh, samples: int = 100_000, rng: np.random.Generator | None = None, threshold: float = 0.01,
            seed: int | None = None) -> dict:
    """Chamfer distance and F-score of a prediction (points (N,3), or a mesh) against a ground-truth mesh.

    ``rng`` (a numpy Generator) draws the surface samples; if None, ``np.random.default_rng(seed)`` with ``seed``
    (default 0) is used. The seed, when known, is recorded in the result."""
    if rng is None:
        seed = 0 if seed is None else int(seed)
        rng = np.random.default_rng(seed)
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be a positive number, got {threshold}")
    gv, gf = _as_mesh(gt_mesh)
    pred_is_mesh = hasattr(pred, "faces") or (isinstance(pred, tuple) and len(pred) == 2)
    gt_samples = sample_surface((gv, gf), samples, rng)
    if pred_is_mesh:
        pv, pf = _as_mesh(pred)
        pred_points = sample_surface((pv, pf), samples, rng)
        d_gt = MeshDistance(pv, pf)(gt_samples)
    else:
        pred_points = _as_points(pred, "predicted points")
        d_gt = cKDTree(pred_points).query(gt_samples)[0]
    d_pred = MeshDistance(gv, gf)(pred_points)
    p2g, g2p = float(d_pred.mean()), float(d_gt.mean())
    precision, recall, f = _fscore(d_pred, d_gt, threshold)
    return {
        "chamfer": 0.5 * (p2g + g2p),
        "pred_to_gt": p2g,
        "gt_to_pred": g2p,
        "fscore": f,
        "precision": precision,
        "recall": recall,
        "threshold": float(threshold),
        "samples": int(samples),
        "seed": seed,
        "pred_kind": "mesh" if pred_is_mesh else "points",
        "n_pred_points": int(len(pred_points)),
        "convention": CHAMFER_CONVENTION,
    }
