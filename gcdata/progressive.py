"""The progressive novel-view-synthesis engine of GarmentCrafter, with the completion step behind an interface.

Per asset, along the trajectory pi_0 -> pi_1 ... pi_N (then any extra views):

* P_0 is the anchor view's foreground unprojected (colour, depth-map normal, step 0);
* step i splats P_(i-1) into pi_i (:func:`gcdata.splat.splat`) -> warped image I'_i, warped depth D'_i, known mask;
* a :class:`Completion` turns (I'_i, I_0, R_i, T_i) into I_i and (D'_i, I_i) into D_i -- the ground truth in the
  simulator (:class:`GroundTruthCompletion`), a model in a method's pipeline;
* pixels of I_i, D_i outside the known region (its border eroded by ``merge_border_px`` to include overlap) are
  unprojected and merged into P_(i-1) -> P_i, after the error-reduction measures of the paper: depth aligned to
  D'_i by a scale/shift fit on the overlap, open holes left out, far depth clipped at the +-120 degree steps, and
  statistical outlier removal of floating points.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Protocol

import numpy as np
from scipy import ndimage

from .camera import Camera, relative_pose
from .pointcloud import PointCloud, depth_normals, from_view, statistical_outliers
from .splat import SplatResult, SplatSettings, splat


@dataclass
class ProgressiveConfig:
    """Keys of the ``progressive`` section of ``configs/simulate.yaml``."""

    splat_radius_scale: float = 1.0  # 0 = nearest-pixel splat (no gap closing)
    grazing_cos_min: float = 0.5  # surfel radius grows as 1/cos(view angle) down to this cosine
    depth_tolerance: float = 0.004  # normalised units; surfels this close behind the front one blend
    cull_backfaces: bool = True
    coverage_test: bool = True
    merge_border_px: int = 3  # known region eroded by this many pixels before merging (overlap)
    align_depth: bool = True  # scale/shift fit of new depth to the warped depth on the overlap
    min_overlap_px: int = 200
    outlier_removal: bool = True
    outlier_k: int = 20
    outlier_std_ratio: float = 1.5
    open_hole_detection: bool = True
    open_hole_epsilon: float = 0.85  # fraction of boundary pixels nearer than the region's mean depth
    depth_edge_threshold: float = 0.03  # depth jump (normalised units) between neighbours that makes an edge
    min_hole_px: int = 20
    free_space_check: bool = True  # known only where the ray to the pixel crosses space earlier views saw empty
    free_space_samples: int = 16
    free_space_margin: float = 0.02  # normalised units in front of the surface left unchecked
    free_space_reach: float = 0.6  # how far in front of the surface the ray is checked (normalised units)
    free_space_tolerance: float = 0.005
    clip_far_depth: bool = True
    clip_far_azimuths_deg: list[float] = field(default_factory=lambda: [120.0, -120.0])

    def splat_settings(self) -> SplatSettings:
        return SplatSettings(radius_scale=self.splat_radius_scale, depth_tolerance=self.depth_tolerance,
                             cull_backfaces=self.cull_backfaces, coverage_test=self.coverage_test)


@dataclass
class View:
    """One view of the loop: its name, camera and azimuth (degrees) as rendered."""

    name: str
    camera: Camera
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    trajectory: str = ""


@dataclass
class StepInput:
    """What a completion model is given at step i (images are stored sRGB in [0, 1], depth z-depth)."""

    index: int
    view: View
    warped: SplatResult  # I'_i (rgb), D'_i (depth), known mask
    anchor_rgb: np.ndarray  # I_0, (H,W,3)
    R: np.ndarray  # rotation pi_0 -> pi_i (OpenCV camera axes)
    T: np.ndarray  # translation pi_0 -> pi_i


@dataclass
class Completion:
    """What a completion model returns for one step."""

    rgb: np.ndarray  # (H,W,3) in [0, 1]
    depth: np.ndarray  # (H,W) z-depth
    mask: np.ndarray  # (H,W) bool foreground


class CompletionModel(Protocol):
    """Image + depth completion behind one interface (ground truth in the simulator, a model in a pipeline)."""

    def complete(self, step: StepInput) -> Completion: ...


@dataclass
class StepRecord:
    index: int
    view: View
    warped: SplatResult
    R: np.ndarray
    T: np.ndarray
    target: Completion
    merged_mask: np.ndarray  # pixels whose points were added to the cloud
    depth_scale: float = 1.0
    depth_shift: float = 0.0
    open_hole_px: int = 0
    clipped_px: int = 0
    outliers_removed: int = 0
    points_after: int = 0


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
    free = np.zeros(len(pts), dtype=bool)
    pending = np.arange(len(pts))
    for cam, d, m in reversed(history):  # the latest views are the likeliest to clear a sample: test them first
        if len(pending) == 0:
            break
        uv, zc = cam.project(pts[pending])
        c = np.floor(uv[:, 0]).astype(np.int64)
        r = np.floor(uv[:, 1]).astype(np.int64)
        inside = (c >= 0) & (c < cam.width) & (r >= 0) & (r < cam.height) & (zc > 0)
        ci, ri = np.clip(c, 0, cam.width - 1), np.clip(r, 0, cam.height - 1)
        seen_empty = ~inside | ~m[ri, ci] | (zc < d[ri, ci] - tolerance)
        free[pending[seen_empty]] = True
        pending = pending[~seen_empty]
    blocked = ~free.reshape(len(rows), samples).all(axis=1)
    out = np.zeros_like(known)
    out[rows[blocked], cols[blocked]] = True
    return out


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


class ProgressiveEngine:
    """Runs the loop; ``cloud`` holds P_i after each step."""

    def __init__(self, completion: CompletionModel, config: ProgressiveConfig = ProgressiveConfig()):
        self.completion = completion
        self.config = config
        self.cloud = PointCloud.empty()

    def start(self, anchor: View, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> None:
        self.anchor = anchor
        self.anchor_rgb = rgb
        self.cloud = from_view(anchor.camera, rgb, depth, mask, 0, grazing_cos_min=self.config.grazing_cos_min)
        self.history = [(anchor.camera, depth, mask)]

    def step(self, index: int, view: View) -> StepRecord:
        cfg = self.config
        c = self.cloud
        warped = splat(c.xyz, c.rgb, c.normal, c.radius, view.camera, cfg.splat_settings())
        if cfg.free_space_check:
            drop = unseen_occlusion(view.camera, warped.depth, warped.mask, self.history, cfg.free_space_samples,
                                    cfg.free_space_margin, cfg.free_space_tolerance, cfg.free_space_reach)
            warped.mask &= ~drop
            warped.depth[drop] = 0.0
            warped.rgb[drop] = 0.0
        R, T = relative_pose(self.anchor.camera, view.camera)
        target = self.completion.complete(StepInput(index, view, warped, self.anchor_rgb, R, T))
        rec = StepRecord(index, view, warped, R, T, target, np.zeros_like(target.mask))
        depth = target.depth.astype(np.float64)
        known = warped.mask
        core = ndimage.binary_erosion(known, iterations=cfg.merge_border_px) if cfg.merge_border_px > 0 else known
        new = target.mask & ~core
        overlap = target.mask & known
        if cfg.align_depth and overlap.sum() >= cfg.min_overlap_px:
            rec.depth_scale, rec.depth_shift = fit_scale_shift(depth[overlap], warped.depth[overlap])
            depth = rec.depth_scale * depth + rec.depth_shift
        if cfg.open_hole_detection:
            holes = open_holes(depth, target.mask, new & ~known, cfg.open_hole_epsilon, cfg.depth_edge_threshold,
                               cfg.min_hole_px)
            rec.open_hole_px = int(holes.sum())
            new &= ~holes
        if cfg.clip_far_depth and any(abs(_wrap(view.azimuth_deg - a)) < 1e-6 for a in cfg.clip_far_azimuths_deg):
            # only the nearer part: in front of the plane through the world origin facing the camera
            z_origin = float(view.camera.world_to_camera(np.zeros((1, 3)))[0, 2])
            far = new & (depth > z_origin)
            rec.clipped_px = int(far.sum())
            new &= ~far
        if new.any():
            normals = depth_normals(view.camera, depth, target.mask)
            added = from_view(view.camera, target.rgb, depth, new, index, normals, cfg.grazing_cos_min)
            if cfg.outlier_removal and len(added):
                out = statistical_outliers(added.xyz, c.xyz, cfg.outlier_k, cfg.outlier_std_ratio)
                rec.outliers_removed = int(out.sum())
                added = added.select(~out)
            self.cloud = c.concat(added)
        rec.merged_mask = new
        self.history.append((view.camera, depth, target.mask))
        rec.points_after = len(self.cloud)
        return rec

    def run(self, anchor: View, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, views: list[View]) -> Iterator[StepRecord]:
        self.start(anchor, rgb, depth, mask)
        for i, view in enumerate(views, start=1):
            yield self.step(i, view)


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0
