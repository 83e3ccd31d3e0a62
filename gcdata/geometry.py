"""Geometry kernels shared by the simulator's reports and the evaluator's metrics: exact point-to-mesh distance,
uniform surface sampling, and the distances behind a bi-directional Chamfer comparison.

:mod:`gceval.metrics.chamfer` presents :func:`surface_distances` as the Chamfer / F-score metric with its
conventions; the simulator uses the same distances for its cloud report. Distances are unsigned Euclidean, float64,
in the units of the inputs (normalised units in the toolkit's frame).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


def check_points(points, name: str = "points") -> np.ndarray:
    """``points`` as a finite, non-empty (N,3) float64 array, else ValueError saying what is wrong."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    if len(p) == 0:
        raise ValueError(f"{name}: contains no points")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: contains NaN or infinite coordinates")
    return p


def check_mesh(mesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices float64 (V,3), faces int64 (F,3)) from a trimesh.Trimesh or a (vertices, faces) pair; ValueError
    saying what is wrong."""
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


def is_mesh(obj) -> bool:
    """Whether ``obj`` is a mesh (a trimesh-like object or a (vertices, faces) pair) rather than points."""
    return hasattr(obj, "faces") or (isinstance(obj, tuple) and len(obj) == 2)


def _seg_dist2(p, a, b):
    ab = b - a
    ap = p - a
    den = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", ap, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(np.where(den > 0, t, 0.0), 0.0, 1.0)
    d = ap - t[:, None] * ab
    return np.einsum("ij,ij->i", d, d)


def point_triangle_distance2(p, a, b, c):
    """Exact squared distance of points p (M,3) to triangles (a, b, c) (each (M,3)), row by row: the brute-force
    reference the tests check :class:`MeshDistance` against.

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


def morton_order(points: np.ndarray) -> np.ndarray:
    """A permutation that sorts points along a Z-order (Morton) curve of a 1024^3 grid over their bounding box.

    Written here (a dozen vectorised lines, no library offers it for numpy arrays): queries in this order walk the
    AABB tree coherently, which makes libigl's exact queries ~1.6x faster than in arbitrary order."""

    def spread(x):  # the 10 low bits of x moved to every third bit
        x = x & np.uint32(0x3FF)
        x = (x | (x << np.uint32(16))) & np.uint32(0x030000FF)
        x = (x | (x << np.uint32(8))) & np.uint32(0x0300F00F)
        x = (x | (x << np.uint32(4))) & np.uint32(0x030C30C3)
        return (x | (x << np.uint32(2))) & np.uint32(0x09249249)

    lo, hi = points.min(axis=0), points.max(axis=0)
    q = ((points - lo) * (1023.0 / np.maximum(hi - lo, 1e-300))).astype(np.uint32)
    return np.argsort(spread(q[:, 0]) | (spread(q[:, 1]) << np.uint32(1)) | (spread(q[:, 2]) << np.uint32(2)))


class MeshDistance:
    """Exact unsigned distance (float64) from points to a triangle mesh surface; build once, query many times.

    libigl's AABB tree (``igl.AABB.squared_distance``, compiled and multi-threaded, exact closest point on each
    candidate triangle), queried in Morton order (:func:`morton_order`)."""

    def __init__(self, vertices, faces):
        import igl

        self.vertices, self.faces = check_mesh((vertices, faces))
        self._v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        self._f = np.ascontiguousarray(self.faces, dtype=np.int64)
        self._tree = igl.AABB()
        self._tree.init(self._v, self._f)

    def __call__(self, points) -> np.ndarray:
        p = check_points(points)
        order = morton_order(p)
        d2, _, _ = self._tree.squared_distance(self._v, self._f, np.ascontiguousarray(p[order], dtype=np.float64))
        out = np.empty(len(p))
        out[order] = np.sqrt(np.maximum(np.asarray(d2, dtype=np.float64).reshape(-1), 0.0))
        return out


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
    v, f = check_mesh(mesh)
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


@dataclass
class SurfaceDistances:
    """The two directions of a prediction-vs-ground-truth comparison.

    ``pred_to_gt``: per predicted point (or surface sample of a predicted mesh), the distance to the GT surface;
    ``gt_to_pred``: per uniform GT surface sample, the distance to the prediction (its surface if a mesh, else its
    nearest point)."""

    pred_to_gt: np.ndarray
    gt_to_pred: np.ndarray
    pred_kind: str  # 'mesh' or 'points'
    samples: int

    @property
    def chamfer(self) -> float:
        """Mean of the two mean distances."""
        return 0.5 * (float(self.pred_to_gt.mean()) + float(self.gt_to_pred.mean()))

    def within(self, threshold: float) -> tuple[float, float]:
        """(precision, recall): the fractions of each direction strictly closer than ``threshold``."""
        return float(np.mean(self.pred_to_gt < threshold)), float(np.mean(self.gt_to_pred < threshold))


def surface_distances(pred, gt_mesh, samples: int, rng: np.random.Generator) -> SurfaceDistances:
    """Distances both ways between a prediction (points (N,3), or a mesh) and a ground-truth mesh; ``samples``
    surface samples are drawn from ``rng`` on the GT (first) and on a predicted mesh (second)."""
    gv, gf = check_mesh(gt_mesh)
    gt_samples = sample_surface((gv, gf), samples, rng)
    if is_mesh(pred):
        pv, pf = check_mesh(pred)
        pred_points = sample_surface((pv, pf), samples, rng)
        d_gt = MeshDistance(pv, pf)(gt_samples)
        kind = "mesh"
    else:
        pred_points = check_points(pred, "predicted points")
        d_gt = cKDTree(pred_points).query(gt_samples)[0]
        kind = "points"
    d_pred = MeshDistance(gv, gf)(pred_points)
    return SurfaceDistances(d_pred, d_gt, kind, int(samples))
