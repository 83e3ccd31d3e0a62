"""The progressive novel-view-synthesis engine of GarmentCrafter, with the completion step behind an interface.

Per asset, along the trajectory pi_0 -> pi_1 ... pi_N (then any extra views):

* P_0 is the anchor view's foreground unprojected (colour, depth-map normal, step 0);
* step i splats P_(i-1) into pi_i (:func:`gcdata.progressive.splat.splat`) -> warped image I'_i, warped depth D'_i,
  known mask;
* a :class:`CompletionModel` turns (I'_i, I_0, R_i, T_i) into I_i and (D'_i, I_i) into D_i -- the ground truth in
  the simulator (:class:`gcdata.simulate.recon.GroundTruthCompletion`), a model in a method's pipeline;
* pixels of I_i, D_i outside the known region (its border eroded by ``merge_border_px`` to include overlap) are
  unprojected and merged into P_(i-1) -> P_i, after the error-reduction measures (:mod:`.measures`): depth aligned
  to D'_i by a scale/shift fit on the overlap, open holes left out, far depth clipped at the +-120 degree steps, and
  statistical outlier removal of floating points.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterator, Literal, Protocol

import numpy as np
from scipy import ndimage

from ..camera import relative_pose
from ..config import Config, key
from ..views import View
from .measures import carving_view, fit_scale_shift, open_holes, seen_empty, unseen_occlusion
from .splat import SplatResult, SplatSettings, splat
from .surfels import PointCloud, depth_normals, from_view, statistical_outliers


@dataclass
class ProgressiveConfig(Config):
    """Keys of the ``progressive`` section of ``configs/simulate.yaml`` (lengths in normalised units)."""

    splat_radius_scale: float = key(1.0, help="surfel radius multiplier; 0 = nearest-pixel splat (no gap closing)",
                                    ge=0)
    grazing_cos_min: float = key(0.5, help="surfel radius grows as 1/cos(view angle) down to this cosine", gt=0, le=1)
    depth_tolerance: float = key(0.004, help="surfels this close behind the front one blend", ge=0)
    cull_backfaces: bool = key(True, help="points facing away from the camera are not drawn (they still occlude)")
    coverage_test: bool = key(True, help="known only where surfels surround the pixel centre (no silhouette growth)")
    merge_border_px: int = key(3, help="known region eroded by this many pixels before merging (overlap)", ge=0)
    align_depth: bool = key(True, help="scale/shift fit of new depth to the warped depth on the overlap")
    min_overlap_px: int = key(200, help="fewest overlap pixels for the depth fit", ge=1)
    outlier_removal: bool = key(True, help="statistical outlier removal of new points")
    outlier_k: int = key(20, help="neighbours of the outlier statistic", ge=1)
    outlier_std_ratio: float = key(1.5, help="outlier threshold: mean + this many standard deviations", gt=0)
    open_hole_detection: bool = key(True, help="regions seen through openings are not merged")
    open_hole_epsilon: float = key(0.85, help="fraction of boundary pixels nearer than the region's mean depth",
                                   ge=0, le=1)
    depth_edge_threshold: float = key(0.03, help="depth jump between neighbours that makes an edge", gt=0)
    min_hole_px: int = key(20, help="smallest open hole, pixels", ge=0)
    free_space_check: bool = key(True, help="known only where the pixel's ray crosses space earlier views saw empty")
    free_space_samples: int = key(16, help="samples along each ray of the free-space check", ge=1)
    free_space_margin: float = key(0.02, help="distance in front of the surface left unchecked", ge=0)
    free_space_reach: float = key(0.6, help="how far in front of the surface the ray is checked", gt=0)
    free_space_tolerance: float = key(0.005, help="a sample is seen empty this far in front of an observed depth",
                                      ge=0)
    carve_new_points: bool = key(False, help="new points are not merged where an earlier view saw empty space "
                                             "(outside its silhouette, or in front of its depth by more than "
                                             "carve_tolerance); `gceval run` turns it on")
    carve_views: Literal["input", "all"] = key("input", help="the views whose empty space carves new points: the "
                                                             "input view only, or every earlier step too")
    carve_tolerance: float = key(0.01, help="a new point is carved this far in front of a view's depth", ge=0)
    carve_border_px: int = key(2, help="a carving view's silhouette grown, and its depth taken as the nearest within, "
                                       "this many pixels (rims and depth edges carve nothing)", ge=0)
    clip_far_depth: bool = key(True, help="at the steps below, merge only depth nearer than the origin")
    clip_far_azimuths_deg: list[float] = key(help="azimuths (degrees) of the far-depth clipping",
                                             factory=lambda: [120.0, -120.0])

    def splat_settings(self) -> SplatSettings:
        return SplatSettings(radius_scale=self.splat_radius_scale, depth_tolerance=self.depth_tolerance,
                             cull_backfaces=self.cull_backfaces, coverage_test=self.coverage_test)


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
    carved_px: int = 0
    points_after: int = 0


class ProgressiveEngine:
    """Runs the loop; ``cloud`` holds P_i after each step."""

    def __init__(self, completion: CompletionModel, config: ProgressiveConfig = ProgressiveConfig(),
                 conditions: Callable[[int, View, SplatResult], SplatResult] | None = None,
                 merge_region: Callable[[int, View], np.ndarray] | None = None):
        """``conditions``: turns the warped view into what the completion model is given (editing: merged with the
        known partial garment); ``merge_region``: the only pixels of a step that may join the cloud (editing: the
        edit region). Both default to the reconstruction loop's (the warped view; every pixel)."""
        self.completion = completion
        self.config = config
        self.conditions = conditions
        self.merge_region = merge_region
        self.cloud = PointCloud.empty()

    def start(self, anchor: View, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray) -> None:
        self.anchor = anchor
        self.anchor_rgb = rgb
        self.cloud = from_view(anchor.camera, rgb, depth, mask, 0, grazing_cos_min=self.config.grazing_cos_min)
        self.history = [(anchor.camera, depth, mask)]
        self.carving: list = []  # the history's views as the new points' check uses them, each made once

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
        if self.conditions is not None:
            warped = self.conditions(index, view, warped)
        R, T = relative_pose(self.anchor.camera, view.camera)
        target = self.completion.complete(StepInput(index, view, warped, self.anchor_rgb, R, T))
        rec = StepRecord(index, view, warped, R, T, target, np.zeros_like(target.mask))
        depth = target.depth.astype(np.float64)
        known = warped.mask
        core = ndimage.binary_erosion(known, iterations=cfg.merge_border_px) if cfg.merge_border_px > 0 else known
        new = target.mask & ~core
        if self.merge_region is not None:
            new &= self.merge_region(index, view)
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
        if cfg.carve_new_points and new.any():
            pts, pix = view.camera.unproject_depth_map(depth, new)
            wanted = len(self.history) if cfg.carve_views == "all" else 1
            self.carving += [carving_view(*h, cfg.carve_border_px) for h in self.history[len(self.carving):wanted]]
            carved = seen_empty(pts, self.carving[:wanted], cfg.carve_tolerance)
            rec.carved_px = int(carved.sum())
            new[pix[carved, 0], pix[carved, 1]] = False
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
