"""Data types shared by gceval's layers without a direction between them: the methods' interface
(:mod:`gceval.methods`) and the meshing of point clouds (:mod:`gceval.meshing`) both use them."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ColoredMesh:
    """A triangle mesh with optional per-vertex colours, in the normalised world frame."""

    vertices: np.ndarray  # (V,3) world
    faces: np.ndarray  # (F,3) int
    colors: np.ndarray | None = None  # (V,3) stored sRGB in [0, 1]


__all__ = ["ColoredMesh"]
