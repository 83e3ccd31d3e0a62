"""The in-memory garment asset every loader returns and every stage consumes.

A :class:`GarmentAsset` is a list of :class:`MeshPart`, one per material, each a triangle mesh with optional
per-vertex UVs and colours. Conventions of the data:

* ``vertices`` are in the file's own coordinates; :attr:`GarmentAsset.to_y_up` is the 4x4 that turns them into a
  right-handed Y-up frame (identity for OBJ/PLY/glTF, which are Y-up by convention; from ``upAxis`` for USD) scaled
  to metres where the file says its units (USD ``metersPerUnit``).
* ``uv`` follows the OBJ convention: v points **up**, row 0 of the texture image is v = 1 (trimesh converts glTF's
  v-down UVs on load; USD ``st`` is v-up like OBJ).
* ``Material.base_color`` is *linear* RGB (MTL Kd, glTF baseColorFactor, UsdPreviewSurface diffuseColor);
  ``Material.texture`` is an 8-bit sRGB-encoded image (H,W,3); ``MeshPart.vertex_colors`` are sRGB-encoded in [0, 1].

Files are read by :mod:`gcdata.exchange`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .camera import transform_points


#: The colour of a part its file gives none (no material, no texture, no vertex colours): a mid grey, linear RGB
#: (sRGB ~188/255). Documented in docs/conventions.md.
DEFAULT_BASE_COLOR = (0.5, 0.5, 0.5)


@dataclass
class Material:
    name: str
    base_color: np.ndarray = field(default_factory=lambda: np.array(DEFAULT_BASE_COLOR))  # linear RGB
    texture: np.ndarray | None = None  # uint8 (H,W,3), sRGB-encoded
    texture_source: str | None = None  # where the texture came from (file path or container member)


@dataclass
class MeshPart:
    name: str
    vertices: np.ndarray  # (N,3) float64
    faces: np.ndarray  # (M,3) int64
    material: Material
    uv: np.ndarray | None = None  # (N,2), OBJ convention (v up)
    vertex_colors: np.ndarray | None = None  # (N,3) sRGB in [0, 1]

    @property
    def textured(self) -> bool:
        return self.material.texture is not None and self.uv is not None


@dataclass
class GarmentAsset:
    asset_id: str
    source: Path
    format: str
    parts: list[MeshPart]
    to_y_up: np.ndarray = field(default_factory=lambda: np.eye(4))
    units: str = "unknown"
    meters_per_unit: float | None = None
    warnings: list[str] = field(default_factory=list)
    texture_problems: list[dict] = field(default_factory=list)  # {file, reason, referenced_by}, lenient policy

    @property
    def face_count(self) -> int:
        return int(sum(len(p.faces) for p in self.parts))

    @property
    def vertex_count(self) -> int:
        return int(sum(len(p.vertices) for p in self.parts))

    def merged(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All parts as one mesh: vertices (N,3), faces (M,3), part index of every face (M,)."""
        verts, faces, part_of_face, offset = [], [], [], 0
        for i, p in enumerate(self.parts):
            verts.append(p.vertices)
            faces.append(p.faces + offset)
            part_of_face.append(np.full(len(p.faces), i, dtype=np.int32))
            offset += len(p.vertices)
        return np.concatenate(verts), np.concatenate(faces), np.concatenate(part_of_face)

    def transformed(self, matrix: np.ndarray) -> "GarmentAsset":
        """A copy with every vertex mapped by the 4x4 ``matrix`` (a similarity: rotation, uniform scale, shift)."""
        parts = [replace(p, vertices=transform_points(matrix, p.vertices)) for p in self.parts]
        return replace(self, parts=parts)
