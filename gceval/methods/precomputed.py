"""``precomputed --pred DIR``: score another system's saved outputs (InstantMesh, CRM, Hunyuan3D, Garment3DGen,
... run elsewhere) exactly as the built-in methods are scored.

Layout of ``DIR`` (the same names ``gceval run`` writes per asset, so a run's own results read back)::

    DIR/ASSET/points.ply        optional: the predicted point cloud (vertices; colours and normals used if there)
    DIR/ASSET/mesh.{ply,glb,obj}    optional: the predicted mesh (vertex colours or texture), rendered as is
    DIR/ASSET/nvs/eval6_NNN.png optional: the 6 novel views at the protocol's eval6 cameras (RGBA or RGB)

Everything is in the toolkit's normalised frame (``docs/conventions.md``: Y up, front +Z, the garment's bounding
box centred at the origin with largest extent 1), as the input view's camera implies. At least a point cloud or a
mesh is needed; Chamfer uses the points when given, else the mesh. Without ``nvs/`` the novel views are renders of
the mesh.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gcdata.errors import AssetError, ConfigError
from gcdata.exchange.ply import read_point_cloud_attributes
from gcdata.geometry import check_points
from gcdata.imageio import read_png

from ..config import MethodOptions
from . import Method, MethodInput, Reconstruction

MESH_NAMES = ("mesh.ply", "mesh.glb", "mesh.obj")


class Precomputed(Method):
    """Another system's saved outputs, read from --pred DIR (points, mesh, novel views per asset)."""

    def __init__(self, options: MethodOptions | None = None):
        super().__init__(options or MethodOptions())
        if not self.options.pred:
            raise ConfigError("method 'precomputed' needs --pred DIR (key: options.pred)")
        self.root = Path(self.options.pred)
        if not self.root.is_dir():
            raise ConfigError(f"{self.root}: no such folder (key: options.pred)")

    def describe(self) -> dict:
        return {"pred": str(self.root.resolve())}

    def _folder(self, inp: MethodInput) -> Path:
        d = self.root / inp.asset_id
        if not d.is_dir():
            raise AssetError(f"{d}: no outputs for asset {inp.asset_id!r} in {self.root}")
        return d

    def reconstruct(self, inp: MethodInput) -> Reconstruction:
        d = self._folder(inp)
        points = colors = normals = None
        if (d / "points.ply").is_file():
            attrs = read_point_cloud_attributes(d / "points.ply")
            points = check_points(attrs["xyz"], f"{d / 'points.ply'}")
            colors, normals = attrs.get("rgb"), attrs.get("normal")
        mesh = next((d / n for n in MESH_NAMES if (d / n).is_file()), None)
        if points is None and mesh is None:
            raise AssetError(f"{d}: neither points.ply nor {', '.join(MESH_NAMES)}")
        return Reconstruction(points=points, colors=colors, normals=normals, mesh_file=mesh,
                              info={"folder": str(d.resolve())})

    def _nvs_files(self, inp: MethodInput, n: int) -> list[Path]:
        return [self._folder(inp) / "nvs" / f"eval6_{i:03d}.png" for i in range(n)]

    def can_synthesize(self, inp: MethodInput) -> bool:
        return all(p.is_file() for p in self._nvs_files(inp, 6))

    def synthesize(self, inp: MethodInput, cameras) -> list[np.ndarray]:
        out = []
        for p in self._nvs_files(inp, len(cameras)):
            a = read_png(p).astype(np.float32) / 255.0
            if a.ndim == 2:
                a = np.repeat(a[..., None], 3, -1)
            if a.shape[2] == 3:
                a = np.concatenate([a, np.ones(a.shape[:2] + (1,), np.float32)], -1)
            out.append(a)
        return out
