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

The distances are :func:`gcdata.geometry.surface_distances` (exact, float64, libigl's AABB tree).
"""
from __future__ import annotations

import numpy as np

from gcdata.geometry import (MeshDistance, check_mesh, check_points, is_mesh, point_to_mesh_distance,
                             point_triangle_distance2, sample_surface, surface_distances)

__all__ = ["CHAMFER_CONVENTION", "chamfer", "fscore", "MeshDistance", "point_to_mesh_distance",
           "point_triangle_distance2", "sample_surface"]

CHAMFER_CONVENTION = (
    "bi-directional point-to-mesh Chamfer: pred_to_gt = mean unsquared L2 distance of predicted points (or surface "
    "samples of a predicted mesh) to the GT mesh surface; gt_to_pred = mean distance of uniform GT surface samples to "
    "the prediction (its surface if a mesh, else nearest point); chamfer = mean of both; F-score with strict < threshold"
)


def fscore(precision: float, recall: float) -> float:
    return 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)


def chamfer(pred, gt_mesh, samples: int = 100_000, rng: np.random.Generator | None = None, threshold: float = 0.01,
            seed: int | None = None, check_frames: bool | None = None) -> dict:
    """Chamfer distance and F-score of a prediction (points (N,3), or a mesh) against a ground-truth mesh.

    Either may be a path (:mod:`gceval.metrics.inputs`: a point cloud or mesh file, a results or pairs folder for
    the prediction, a rendered asset folder for the ground truth in the normalised frame). With ``check_frames``
    (default: when a path is given) inputs whose bounding boxes cannot share a frame raise
    :class:`~gceval.metrics.inputs.FrameMismatch`. ``rng`` (a numpy Generator) draws the surface samples; if None,
    ``np.random.default_rng(seed)`` with ``seed`` (default 0) is used. The seed, when known, is recorded."""
    from .inputs import check_not_normalised, check_same_frame, is_path, load_ground_truth, load_prediction

    if check_frames is None:
        check_frames = is_path(pred) or is_path(gt_mesh)
    names = (str(pred) if is_path(pred) else "prediction", str(gt_mesh) if is_path(gt_mesh) else "ground truth")
    if is_path(pred):
        pred = load_prediction(pred)
    source = None
    if is_path(gt_mesh):
        gv, gf, source = load_ground_truth(gt_mesh)
        gt_mesh = (gv, gf)
    if check_frames:
        gv, _ = check_mesh(gt_mesh)
        pv = check_mesh(pred)[0] if is_mesh(pred) else check_points(pred, "predicted points")
        check_same_frame(pv, gv, names)
        if source is not None:
            check_not_normalised(pv, source, names)
    if rng is None:
        seed = 0 if seed is None else int(seed)
        rng = np.random.default_rng(seed)
    if not (np.isfinite(threshold) and threshold > 0):
        raise ValueError(f"threshold must be a positive number, got {threshold}")
    d = surface_distances(pred, gt_mesh, samples, rng)
    precision, recall = d.within(threshold)
    return {
        "chamfer": d.chamfer,
        "pred_to_gt": float(d.pred_to_gt.mean()),
        "gt_to_pred": float(d.gt_to_pred.mean()),
        "fscore": fscore(precision, recall),
        "precision": precision,
        "recall": recall,
        "threshold": float(threshold),
        "samples": int(samples),
        "seed": seed,
        "pred_kind": d.pred_kind,
        "n_pred_points": int(len(d.pred_to_gt)),
        "convention": CHAMFER_CONVENTION,
    }
