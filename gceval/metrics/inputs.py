"""Metric inputs given as files: images, masks, predictions and ground-truth meshes read from paths, and the check
that a prediction and a ground truth can both be in the same frame. The metric functions accept arrays or paths;
the CLI and library calls share these readers."""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from gcdata.errors import AssetError, GcdataError, PointCloudWithoutFaces


class FrameMismatch(GcdataError, ValueError):
    """A prediction and a ground truth whose bounding boxes say they cannot be in the same coordinate frame."""


def is_path(x) -> bool:
    return isinstance(x, (str, os.PathLike))


def read_image(path, background=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Float RGB (H, W, 3) in [0, 1] from a PNG/JPEG (alpha composited over ``background``, stored sRGB values) or
    an .npy float array."""
    from gcdata.imageio import read_rgb_float

    p = Path(path)
    if not p.is_file():
        raise AssetError(f"{p}: file not found")
    if p.suffix.lower() == ".npy":
        try:
            return np.load(p, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise AssetError(f"{p}: not a readable .npy array ({e})") from None
    return read_rgb_float(p, background=background)


def read_mask(path) -> np.ndarray:
    """A boolean (H, W) mask from a PNG: white = selected; the alpha channel if the file is RGBA."""
    from gcdata.imageio import read_png

    p = Path(path)
    if not p.is_file():
        raise AssetError(f"{p}: file not found")
    m = read_png(p)
    if m.ndim == 3:
        m = m[..., 3] if m.shape[2] == 4 else m.mean(axis=2)
    return m.astype(np.float64) / 255.0 > 0.5


def load_prediction(path):
    """A prediction from a file or folder: a mesh ``(vertices, faces)`` from any format the asset loader reads, or
    points (N, 3) (PLY without faces, NPY, XYZ). A ``gceval run`` asset folder gives its ``points.ply`` (what the
    protocol scores), a pairs asset folder its ``pointcloud.ply``."""
    from gcdata.exchange import SUPPORTED_SUFFIXES, load_asset, load_point_cloud

    p = Path(path)
    if p.is_dir():
        for name in ("points.ply", "pointcloud.ply", "mesh.ply"):
            if (p / name).is_file():
                p = p / name
                break
        else:
            raise AssetError(f"{p}: a folder without points.ply, pointcloud.ply or mesh.ply (give the file itself)")
    if p.suffix.lower() in SUPPORTED_SUFFIXES:
        try:
            v, f, _ = load_asset(p).merged()
            return v, f
        except PointCloudWithoutFaces:
            pass
    return load_point_cloud(p)


def load_ground_truth(path):
    """The ground-truth mesh ``(vertices, faces, source)``. A rendered asset folder (``gcdata render`` or a protocol
    render) gives its ``mesh.glb``, which is in the normalised frame every toolkit output uses, and ``source`` None;
    a plain asset file is in its file's own frame, and ``source`` is the loaded asset (for
    :func:`check_not_normalised`)."""
    from gcdata.exchange import SUPPORTED_SUFFIXES, load_asset
    from gcdata.layout.render import MESH_FILE

    p = Path(path)
    if p.is_dir():
        if not (p / MESH_FILE).is_file():
            raise AssetError(f"{p}: a folder without {MESH_FILE} (give a rendered asset folder or a mesh file)")
        p = p / MESH_FILE
    if p.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise AssetError(f"{p}: the ground truth must be a mesh ({', '.join(SUPPORTED_SUFFIXES)}) or a rendered "
                         "asset folder")
    try:
        asset = load_asset(p)
        v, f, _ = asset.merged()
    except PointCloudWithoutFaces:
        raise AssetError(f"{p}: the ground truth must be a mesh with faces, got a point cloud") from None
    rendered = p.name == MESH_FILE and (p.parent / "meta.json").is_file()
    return v, f, None if rendered else asset


def check_same_frame(pred_points: np.ndarray, gt_vertices: np.ndarray, names=("prediction", "ground truth")) -> None:
    """Refuse inputs whose axis-aligned bounding boxes cannot belong to one frame: boxes that do not intersect, or
    whose diagonals differ by more than 4x (a normalised cloud against a file in centimetres, say). Warn when the
    boxes overlap by less than half of the smaller one. A prediction may be partial or a little off; these bounds
    only catch the frame mistakes, which give Chamfer figures 10-100x too large."""
    lo_p, hi_p = pred_points.min(0), pred_points.max(0)
    lo_g, hi_g = gt_vertices.min(0), gt_vertices.max(0)
    diag_p, diag_g = float(np.linalg.norm(hi_p - lo_p)), float(np.linalg.norm(hi_g - lo_g))
    box = lambda lo, hi: f"[{', '.join(f'{x:.3g}' for x in lo)}]..[{', '.join(f'{x:.3g}' for x in hi)}]"
    where = f"{names[0]} box {box(lo_p, hi_p)}, {names[1]} box {box(lo_g, hi_g)}"
    hint = ("compare in one frame: give the rendered asset folder (its mesh.glb is in the normalised frame the "
            "toolkit's outputs use) instead of the source file")
    # a little slack so that flat or exactly touching boxes count as overlapping
    pad = 1e-3 * max(diag_p, diag_g)
    inter = np.minimum(hi_p, hi_g) - np.maximum(lo_p, lo_g) + pad
    if np.any(inter <= 0):
        raise FrameMismatch(f"{names[0]} and {names[1]} do not overlap ({where}); {hint}")
    ratio = max(diag_p, diag_g) / max(min(diag_p, diag_g), 1e-12)
    if ratio > 4.0:
        raise FrameMismatch(f"{names[0]} and {names[1]} differ {ratio:.1f}x in size ({where}); {hint}")
    vol = lambda e: float(np.prod(np.maximum(e, pad)))
    overlap = vol(inter) / min(vol(hi_p - lo_p + pad), vol(hi_g - lo_g + pad))
    if overlap < 0.5:
        warnings.warn(f"{names[0]} and {names[1]} overlap by only {overlap:.0%} of the smaller box ({where}); "
                      "check that they are in one frame", stacklevel=3)


def check_not_normalised(pred_points: np.ndarray, source, names=("prediction", "ground truth")) -> None:
    """Refuse a prediction that fits the toolkit's normalised frame of a ground-truth *file* (``source``, the loaded
    asset) much better than the file's own frame: the toolkit's outputs (pairs clouds, `gceval run` results) are
    normalised, the source file is not, and their boxes may overlap well (a file in metres, Y up, 1.3x the
    normalised size) while the Chamfer figure comes out dozens of times too large. Both frames get the same chance:
    the prediction is rigidly aligned to each by ICP (trimesh.registration.icp, no scaling; the render's small random
    rotation is not known here) and refused when the normalised frame fits 3x better."""
    import trimesh

    from gcdata.normalize import normalization_matrix

    v, f, _ = source.merged()
    m, _ = normalization_matrix(source)
    nv, nf, _ = source.transformed(m).merged()
    pts = pred_points[:: max(1, len(pred_points) // 20000)]
    fit = {}
    for frame, (fv, ff) in (("file", (v, f)), ("normalised", (nv, nf))):
        _, _, cost = trimesh.registration.icp(pts, trimesh.Trimesh(fv, ff, process=False), max_iterations=20,
                                              scale=False)
        fit[frame] = float(cost) ** 0.5  # icp's cost: mean squared distance to the closest surface point
    diag = float(np.linalg.norm(v.max(0) - v.min(0)))
    if fit["file"] > 0.005 * diag and fit["normalised"] < fit["file"] / 3.0:
        raise FrameMismatch(
            f"{names[0]} fits the toolkit's normalised frame of {names[1]} far better than the file's own frame "
            f"(RMS distance after rigid alignment {fit['normalised']:.4g} against {fit['file']:.4g}): give the "
            "rendered asset folder (its mesh.glb is normalised) instead of the source file")
