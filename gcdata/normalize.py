"""Asset normalisation: file coordinates -> the normalised world frame every output lives in.

``x_world = R_random @ (s * (F @ (Y @ x_file)) - c)`` as one 4x4 similarity, where ``Y`` is the asset's own
Y-up/units conversion (:attr:`GarmentAsset.to_y_up`), ``F`` turns the garment front to +Z (a rotation about Y,
from config ``front_axis``), ``c`` is the bounding-box centre and ``s`` scales the largest extent to
``target_extent``; ``R_random`` is a small random rotation about the origin, drawn from a generator the caller
passes (:func:`gcdata.seeding.asset_rng`). The matrix is recorded in
``meta.json`` so results can be mapped back to the asset's own units (invert it).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .asset import GarmentAsset
from .camera import transform_points

FRONT_AXES = {"+z": 0.0, "-z": 180.0, "+x": -90.0, "-x": 90.0}  # yaw (degrees about +Y) that turns it to +Z


def random_rotation(rng: np.random.Generator, max_deg: float) -> tuple[np.ndarray, list[float]]:
    """Rotation from Euler angles (x, y, z; extrinsic, degrees) each uniform in [-max_deg, max_deg]."""
    angles = rng.uniform(-max_deg, max_deg, size=3) if max_deg > 0 else np.zeros(3)
    return Rotation.from_euler("xyz", angles, degrees=True).as_matrix(), [float(a) for a in angles]


def normalization_matrix(asset: GarmentAsset, target_extent: float = 1.0, front_axis: str = "+z",
                         rotation: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
    """The 4x4 from file coordinates to the normalised frame, and a record of its pieces."""
    if front_axis not in FRONT_AXES:
        raise ValueError(f"front_axis must be one of {', '.join(FRONT_AXES)}, got {front_axis!r}")
    yaw = np.eye(4)
    yaw[:3, :3] = Rotation.from_euler("y", FRONT_AXES[front_axis], degrees=True).as_matrix()
    pre = yaw @ asset.to_y_up
    v, f, _ = asset.merged()
    used = transform_points(pre, v[np.unique(f)])
    lo, hi = used.min(axis=0), used.max(axis=0)
    centre = 0.5 * (lo + hi)
    extent = float((hi - lo).max())
    scale = target_extent / extent
    norm = np.eye(4)
    norm[:3, :3] *= scale
    norm[:3, 3] = -scale * centre
    rot = np.eye(4)
    if rotation is not None:
        rot[:3, :3] = rotation
    matrix = rot @ norm @ pre
    record = {
        "matrix": matrix.tolist(),
        "convention": "x_world = matrix @ [x_file, 1]; world is Y up, garment front towards +Z",
        "to_y_up": asset.to_y_up.tolist(),
        "front_axis": front_axis,
        "bbox_center_y_up": centre.tolist(),
        "bbox_extent_y_up": (hi - lo).tolist(),
        "scale": scale,
        "target_extent": target_extent,
        "random_rotation": rot[:3, :3].tolist(),
        "units": asset.units,
        "meters_per_unit": asset.meters_per_unit,
    }
    return matrix, record
