"""Bringing a foreign method's outputs into the toolkit's normalised frame before they are scored.

Systems compared against (InstantMesh, CRM, TRELLIS, Zero123++ ...) write their meshes in their own canonical frames,
axes and scales. Two ways in (``gceval run --align`` / ``--frame``):

* ``--frame FILE``: a known 4x4 (a documented canonical frame), one for every asset or one per asset, applied as
  given. The protocol is unchanged: the method still solved the whole task.
* ``--align similarity``: scale, rotation and translation estimated against the *ground truth*: the 24 axis-aligned
  orientations (so a Z-up or -Z-front output is found), each refined by scaled ICP (``trimesh.registration.icp``
  with ``procrustes(scale=True)``: Umeyama's closed form); ties between orientations whose geometric fit is near the
  best (a symmetric garment fits its 180-degree turn as well) are broken by the input view, which a method's output
  must reproduce from the input camera. The run is a protocol variant, "aligned to the ground truth": it is recorded
  in ``summary.json`` and never ranked beside unaligned runs.

Only the glue is written here: the orientation search, the seeding and the tie-break.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcdata.camera import Camera, transform_points
from gcdata.errors import ConfigError, GcdataError

ALIGN_MODES = ("none", "similarity")
ALIGNED_LABEL = "aligned to the ground truth"
# orientations whose symmetric fit is within this factor of the best are told apart by the input view
TIE_FACTOR = 1.25
FIT_POINTS = 1500  # predicted points the search uses (seeded subsample)
REFINED = 3  # best starts refined on both directions
GT_POINTS = 3000  # ground-truth surface samples the search aligns to


class FrameError(GcdataError):
    """A prediction that is not in the toolkit's frame (the message says what to pass), or a bad --frame file."""


def axis_rotations() -> list[np.ndarray]:
    """The 24 proper rotations that map coordinate axes onto coordinate axes (signed permutations, det +1)."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            r = np.zeros((3, 3))
            r[range(3), perm] = signs
            if np.linalg.det(r) > 0:
                out.append(r)
    return out


def similarity_parts(m: np.ndarray) -> dict:
    """A 4x4 similarity as {scale, rotation (3x3), translation}, for the record."""
    a = np.asarray(m, dtype=np.float64)[:3, :3]
    s = float(np.cbrt(np.linalg.det(a)))
    return {"scale": s, "rotation": (a / s).tolist(), "translation": np.asarray(m)[:3, 3].tolist()}


def _symmetric_fit(p: np.ndarray, g: np.ndarray, gtree) -> float:
    """Mean of the two one-sided mean nearest-neighbour distances (a shrunken or partial fit scores badly)."""
    from scipy.spatial import cKDTree

    d_pg = gtree.query(p, 1)[0]
    d_gp = cKDTree(p).query(g, 1)[0]
    return float(0.5 * (d_pg.mean() + d_gp.mean()))


def view_camera_for(camera: Camera, m: np.ndarray) -> Camera:
    """The camera that sees the *untransformed* object as ``camera`` sees it moved by the similarity ``m``
    (projection ignores a common scale: centre R^T (c - t) / s, orientation R^T R_c)."""
    parts = similarity_parts(m)
    s, r, t = parts["scale"], np.array(parts["rotation"]), np.array(parts["translation"])
    c2w = np.eye(4)
    c2w[:3, :3] = r.T @ camera.c2w[:3, :3]
    c2w[:3, 3] = r.T @ (camera.c2w[:3, 3] - t) / s
    return Camera(camera.intrinsics, c2w)


@dataclass
class Alignment:
    matrix: np.ndarray  # 4x4: x_gt_frame = matrix @ [x_pred, 1]
    fit_before: float  # symmetric mean distance as given (normalised units)
    fit_after: float  # the same after alignment
    orientation: int  # index into axis_rotations()
    candidates: list[dict]  # every orientation's fit (and input-view error where compared)

    def to_dict(self) -> dict:
        return {"mode": "similarity", "label": ALIGNED_LABEL, "matrix": np.asarray(self.matrix).tolist(),
                **similarity_parts(self.matrix), "fit_before": self.fit_before, "fit_after": self.fit_after,
                "start": self.orientation, "candidates": self.candidates,
                "method": "48 starts (the 24 axis-aligned orientations in the files' axes and in both principal "
                          "frames, from the centroids and RMS radii), each refined by scaled ICP "
                          "(trimesh.registration.icp, scale=True) to ground-truth surface samples, the best "
                          f"{REFINED} again on both directions; the best symmetric mean distance wins, those within "
                          f"{TIE_FACTOR}x of it are told apart by the input view rendered from the input camera"}


def _principal_axes(p: np.ndarray) -> np.ndarray:
    """Columns: the principal axes of ``p`` by decreasing variance, made right-handed."""
    w, u = np.linalg.eigh(np.cov((p - p.mean(0)).T))
    u = u[:, np.argsort(w)[::-1]]
    if np.linalg.det(u) < 0:
        u[:, 2] *= -1
    return u


def _symmetric_icp(p: np.ndarray, g: np.ndarray, gtree, m: np.ndarray, iterations: int) -> np.ndarray:
    """Scaled ICP on both directions' correspondences (predicted point -> nearest sample, sample -> nearest predicted
    point) at once, so that shrinking onto part of the surface does not pay; each step Umeyama's closed form
    (trimesh.registration.procrustes with scale)."""
    import trimesh
    from scipy.spatial import cKDTree

    for _ in range(iterations):
        q = transform_points(m, p)
        near_g = g[gtree.query(q, 1)[1]]
        near_p = cKDTree(q).query(g, 1)[1]
        src = np.concatenate([p, p[near_p]])
        dst = np.concatenate([near_g, g])
        m_new = trimesh.registration.procrustes(src, dst, reflection=False, translation=True, scale=True,
                                                return_cost=False)
        if np.abs(m_new - m).max() < 1e-7:
            return m_new
        m = m_new
    return m


def estimate_similarity(pred_points: np.ndarray, gt_mesh: tuple, rng: np.random.Generator,
                        view_error=None, refined: int = REFINED) -> Alignment:
    """The similarity taking ``pred_points`` (N,3) onto the ground-truth mesh ``(vertices, faces)``.

    Starts: the 24 axis-aligned orientations in the files' own axes (a Z-up or -Z-front frame) and the 24 in the
    principal axes of both (an arbitrary rotation), each from the centroids and RMS radii; each refined by scaled
    ICP; the best few refined again on both directions. ``view_error(matrix) -> float``, if given, breaks near-ties
    (lower is better)."""
    import trimesh
    from scipy.spatial import cKDTree

    from gcdata.geometry import sample_surface

    pts = np.asarray(pred_points, dtype=np.float64)
    if len(pts) < 4:
        raise FrameError(f"{len(pts)} points cannot be aligned (4 or more are needed)")
    if len(pts) > FIT_POINTS:
        pts = pts[np.sort(rng.choice(len(pts), FIT_POINTS, replace=False))]
    g = sample_surface(gt_mesh, GT_POINTS, rng)
    gtree = cKDTree(g)
    cp, cg = pts.mean(0), g.mean(0)
    rp = float(np.sqrt(((pts - cp) ** 2).sum(1).mean()))
    rg = float(np.sqrt(((g - cg) ** 2).sum(1).mean()))
    if not rp > 0:
        raise FrameError("the prediction's points all lie at one place; nothing to align")
    s0 = rg / rp
    fit_before = _symmetric_fit(pts, g, gtree)
    up, ug = _principal_axes(pts), _principal_axes(g)
    starts = [("axes", r) for r in axis_rotations()] + [("principal", ug @ r @ up.T) for r in axis_rotations()]
    cands = []
    for i, (kind, r) in enumerate(starts):
        init = np.eye(4)
        init[:3, :3] = s0 * r
        init[:3, 3] = cg - s0 * r @ cp
        m, moved, _ = trimesh.registration.icp(pts, g, initial=init, threshold=1e-6, max_iterations=10,
                                               scale=True, reflection=False)
        cands.append({"start": i, "kind": kind, "matrix": m, "fit": _symmetric_fit(moved, g, gtree)})
    cands.sort(key=lambda c: c["fit"])
    for c in cands[:refined]:
        c["matrix"] = _symmetric_icp(pts, g, gtree, c["matrix"], 30)
        c["fit"] = _symmetric_fit(transform_points(c["matrix"], pts), g, gtree)
        c["refined"] = True
    top = sorted(cands[:refined], key=lambda c: c["fit"])
    near = [c for c in top if c["fit"] <= TIE_FACTOR * top[0]["fit"]]
    if view_error is not None and len(near) > 1:
        for c in near:
            c["view_error"] = float(view_error(c["matrix"]))
        pick = min(near, key=lambda c: (c["view_error"], c["fit"]))
    else:
        pick = top[0]
    record = [{k: v for k, v in c.items() if k != "matrix"} for c in cands]
    return Alignment(np.asarray(pick["matrix"]), fit_before, pick["fit"], pick["start"], record)


# -- --frame FILE ------------------------------------------------------------------------------------------------
def _matrix(value, where: str) -> np.ndarray:
    try:
        m = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FrameError(f"{where}: not a 4x4 matrix of numbers") from None
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise FrameError(f"{where}: a 4x4 matrix of finite numbers is needed, got shape {m.shape}")
    if not np.allclose(m[3], [0, 0, 0, 1]):
        raise FrameError(f"{where}: the last row must be 0 0 0 1 (an affine map)")
    if abs(np.linalg.det(m[:3, :3])) < 1e-12:
        raise FrameError(f"{where}: singular matrix")
    return m


def read_frame_file(path: str | Path) -> dict:
    """A --frame FILE: JSON ``{"matrix": 4x4}`` for every asset, and/or ``{"assets": {ASSET: 4x4}}`` per asset (an
    asset without an entry takes ``matrix``, else fails). Returns {file, sha256, matrix, assets}."""
    from gcdata.manifest import read_hashed_json

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"key 'frame': {p}: file not found")
    doc, sha = read_hashed_json(p, FrameError)
    if not isinstance(doc, dict) or not ({"matrix", "assets"} & set(doc)):
        raise FrameError(f"{p}: expected an object with 'matrix' (4x4) and/or 'assets' ({{ASSET: 4x4}})")
    glob = _matrix(doc["matrix"], f"{p}: 'matrix'") if doc.get("matrix") is not None else None
    per = doc.get("assets") or {}
    if not isinstance(per, dict):
        raise FrameError(f"{p}: 'assets' must map asset ids to 4x4 matrices")
    per = {str(k): _matrix(v, f"{p}: assets.{k}") for k, v in per.items()}
    return {"file": str(p.resolve()), "sha256": sha, "matrix": glob, "assets": per}


def frame_for(frame: dict, asset_id: str) -> np.ndarray:
    m = frame["assets"].get(asset_id, frame["matrix"])
    if m is None:
        raise FrameError(f"{frame['file']}: no matrix for asset {asset_id!r} and no global 'matrix'")
    return m


def check_in_frame(pred_points: np.ndarray, gt_mesh: tuple, rng: np.random.Generator, view_error=None) -> dict:
    """Refuse outputs that are evidently in another frame: boxes that cannot share one (the metric's frame check),
    or a fit that a similarity would make 3x better while it is poor as given (> 0.02 normalised units). Returns
    the figures of the check."""
    from .metrics.inputs import FrameMismatch, check_same_frame

    hint = ("pass --align similarity (a protocol variant: aligned to the ground truth) or --frame FILE (a known "
            "4x4, docs/baselines.md)")
    try:
        check_same_frame(pred_points, gt_mesh[0], ("the prediction", "the ground truth"))
    except FrameMismatch as e:
        raise FrameError(f"not in the toolkit's normalised frame: {str(e).split('; compare in one frame')[0]}; "
                         f"{hint}") from None
    a = estimate_similarity(pred_points, gt_mesh, rng, view_error, refined=1)  # a check: the best start will do
    if a.fit_before > 0.02 and a.fit_before > 3.0 * a.fit_after:
        s = similarity_parts(a.matrix)["scale"]
        raise FrameError(f"not in the toolkit's normalised frame: a similarity (scale {s:.3g}) fits the ground truth "
                         f"{a.fit_before / max(a.fit_after, 1e-12):.1f}x better (mean distance {a.fit_after:.4g} "
                         f"against {a.fit_before:.4g} as given); {hint}")
    return {"fit_as_given": a.fit_before, "fit_if_aligned": a.fit_after}


def transform_normals(m: np.ndarray, normals: np.ndarray | None) -> np.ndarray | None:
    if normals is None:
        return None
    n = transform_points(np.linalg.inv(m[:3, :3]).T, normals)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def camera_moved_by(camera: Camera, m: np.ndarray) -> Camera:
    """A camera of the prediction's frame moved into the ground truth's by the similarity ``m`` (centre m(c),
    orientation R R_c: the view of the moved object is the same picture)."""
    parts = similarity_parts(m)
    c2w = np.eye(4)
    c2w[:3, :3] = np.array(parts["rotation"]) @ camera.c2w[:3, :3]
    c2w[:3, 3] = transform_points(m, camera.c2w[:3, 3][None])[0]
    return Camera(camera.intrinsics, c2w)


def place_outputs(cfg, method, asset_id: str, input_rgba: np.ndarray, input_camera: Camera, mesh_asset,
                  points_path: Path | None, gt_mesh: tuple, rng: np.random.Generator):
    """The similarity that brings a method's outputs into the ground truth's frame, per ``cfg.align`` and
    ``cfg.frame``, or the frame check of outputs made elsewhere (``method.reads_outputs``). Returns (matrix or None,
    the record for metrics.json or None). FrameError when outputs made elsewhere are evidently in another frame."""
    from gcdata.exchange import load_point_cloud
    from gcdata.geometry import sample_surface

    foreign = bool(getattr(method, "reads_outputs", False))
    if cfg.align == "none" and not cfg.frame and not foreign:
        return None, None
    record: dict = {"mode": cfg.align, "label": ALIGNED_LABEL if cfg.align != "none" else None}
    m = np.eye(4)
    if cfg.frame:
        doc = read_frame_file(cfg.frame)
        m = frame_for(doc, asset_id)
        record["frame"] = {"file": doc["file"], "sha256": doc["sha256"], "matrix": m.tolist()}
    if points_path is not None:
        pts = load_point_cloud(points_path)
    else:
        pts = sample_surface(mesh_asset.merged()[:2], 5000, rng)
    pts = transform_points(m, pts)
    renderer = {}

    def view_error(a: np.ndarray) -> float:
        """Mean absolute difference of the input view and the output, moved by ``a``, seen from the input camera."""
        from gcdata.imageio import composite_over
        from gcdata.layout.render import encode_rgba
        from gcdata.render.scene import SceneRenderer

        if "r" not in renderer:
            renderer["r"] = SceneRenderer(mesh_asset.transformed(m) if cfg.frame else mesh_asset)
        img = encode_rgba(renderer["r"].render_albedo(view_camera_for(input_camera, a), 1)).astype(np.float64)
        bg = cfg.protocol.background
        return float(np.abs(composite_over(img / 255.0, bg) - composite_over(input_rgba.astype(np.float64), bg))
                     .mean())

    if cfg.align == "similarity":
        a = estimate_similarity(pts, gt_mesh, rng, view_error)
        record.update(a.to_dict())
        m = a.matrix @ m
    elif foreign:
        record["frame_check"] = check_in_frame(pts, gt_mesh, rng)
    record.update({"matrix": m.tolist(), **similarity_parts(m)})
    return (None if np.allclose(m, np.eye(4), atol=0) else m), record
