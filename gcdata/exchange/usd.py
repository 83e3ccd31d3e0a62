"""USD / USDA / USDC / USDZ through usd-core (the ``usd`` extra) -> :class:`gcdata.asset.GarmentAsset`.

Every visible ``UsdGeom.Mesh`` becomes one part (polygons fan-triangulated, world transform applied, face-varying
``st`` kept exact by splitting vertices at seams); UsdPreviewSurface ``diffuseColor`` (or its UsdUVTexture, read
from inside the .usdz) gives the material; ``upAxis`` and ``metersPerUnit`` give :attr:`GarmentAsset.to_y_up`.
"""
from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np

from ..asset import GarmentAsset, Material, MeshPart
from ..camera import transform_points
from ..errors import AssetError
from .textures import TextureError, TexturePolicy, decode_texture


USD_EXTRA_HINT = "pip install 'garmentcrafter-toolkit[usd]'"


def load_usd(path: Path, asset_id: str, policy: TexturePolicy) -> GarmentAsset:
    # usd-core (~160 MB) is an optional extra, imported only when a USD file is given: without it that asset fails
    # alone, in one line naming the extra (the other formats need nothing of it)
    try:
        from pxr import Usd, UsdGeom
    except ImportError:
        raise AssetError(f"{path}: reading USD needs usd-core, an optional extra: {USD_EXTRA_HINT}") from None

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise AssetError(f"{path}: USD stage cannot be opened")
    notes: list[str] = []
    up = UsdGeom.GetStageUpAxis(stage)
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    to_y_up = np.eye(4)
    if up == UsdGeom.Tokens.z:  # Z-up -> Y-up: rotate -90 degrees about X ((x, y, z) -> (x, z, -y))
        to_y_up[:3, :3] = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    to_y_up[:3, :3] *= mpu
    xcache = UsdGeom.XformCache(Usd.TimeCode.Default())
    parts: list[MeshPart] = []
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        imageable = UsdGeom.Imageable(prim)
        if imageable.ComputeVisibility() == UsdGeom.Tokens.invisible:
            continue
        mesh = UsdGeom.Mesh(prim)
        points = mesh.GetPointsAttr().Get()
        counts = mesh.GetFaceVertexCountsAttr().Get()
        indices = mesh.GetFaceVertexIndicesAttr().Get()
        if points is None or counts is None or indices is None:
            continue
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        counts = np.asarray(counts, dtype=np.int64)
        indices = np.asarray(indices, dtype=np.int64)
        if counts.sum() != len(indices):
            raise AssetError(f"{path}: mesh {prim.GetPath()} has {len(indices)} face-vertex indices but counts sum to {counts.sum()}")
        # world transform (USD row-vector convention: p' = p @ M)
        m = np.asarray(xcache.GetLocalToWorldTransform(prim), dtype=np.float64).T
        points = transform_points(m, points)
        # triangulate polygons as fans; remember which face-vertex (corner) each triangle corner came from
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        tri_corners = []
        for k in range(1, int(counts.max(initial=0)) - 1):
            first = starts[counts >= k + 2]
            tri_corners.append(np.stack([first, first + k, first + k + 1], axis=1))
        corners = np.concatenate(tri_corners) if tri_corners else np.zeros((0, 3), np.int64)
        if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
            corners = corners[:, ::-1]
        uv_corner = _usd_st_per_corner(prim, len(points), indices, counts)
        # one vertex per used corner keeps face-varying UVs exact (seams split)
        if uv_corner is not None:
            flat = corners.reshape(-1)
            key_uv = np.round(uv_corner[flat], 7)
            keys = np.concatenate([indices[flat][:, None].astype(np.float64), key_uv], axis=1)
            uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
            vertices = points[uniq[:, 0].astype(np.int64)]
            uv = uniq[:, 1:3]
            faces = inverse.reshape(-1, 3).astype(np.int64)
        else:
            vertices, uv, faces = points, None, indices[corners]
        material = _usd_material(prim, path, policy)
        parts.append(MeshPart(material.name, vertices, faces, material, uv, None))
    return GarmentAsset(asset_id, path, path.suffix.lower().lstrip("."), parts, to_y_up,
                        "m" if abs(mpu - 1.0) < 1e-12 else f"{mpu} m", mpu, notes)


def _usd_st_per_corner(prim, n_points: int, indices: np.ndarray, counts: np.ndarray) -> np.ndarray | None:
    from pxr import UsdGeom

    api = UsdGeom.PrimvarsAPI(prim)
    pv = api.GetPrimvar("st") if api.HasPrimvar("st") else None
    if pv is None:
        for cand in api.GetPrimvars():
            if cand.GetTypeName().role == "TextureCoordinate":
                pv = cand
                break
    if pv is None:
        return None
    values = pv.ComputeFlattened()
    if values is None:
        return None
    values = np.asarray(values, dtype=np.float64).reshape(-1, 2)
    interp = pv.GetInterpolation()
    if interp == UsdGeom.Tokens.faceVarying and len(values) == len(indices):
        return values
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(values) == n_points:
        return values[indices]
    if interp == UsdGeom.Tokens.uniform and len(values) == len(counts):
        return np.repeat(values, counts, axis=0)
    return None


def _usd_material(prim, path: Path, policy: TexturePolicy) -> Material:
    from pxr import UsdShade

    name = prim.GetName()
    mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    material = Material(name)  # unbound: the toolkit's default colour
    if not mat:
        return material
    material.name = mat.GetPrim().GetName()
    shader = None
    out = mat.GetSurfaceOutput()
    if out and out.HasConnectedSource():
        src = out.GetConnectedSource()
        shader = UsdShade.Shader(src[0].GetPrim())
    if shader is None:
        return material
    diffuse = shader.GetInput("diffuseColor")
    if not diffuse:
        return material
    if diffuse.HasConnectedSource():
        src_shader = UsdShade.Shader(diffuse.GetConnectedSource()[0].GetPrim())
        file_input = src_shader.GetInput("file")
        asset_path = file_input.Get() if file_input else None
        if asset_path is not None:
            material.texture, material.texture_source = _read_usd_texture(asset_path, path, policy)
            material.base_color = np.ones(3)
            scale = src_shader.GetInput("scale")
            if scale and scale.Get() is not None:
                material.base_color = np.asarray(scale.Get(), dtype=np.float64)[:3]
        if material.texture is None:
            fallback = src_shader.GetInput("fallback")
            if fallback and fallback.Get() is not None:
                material.base_color = np.asarray(fallback.Get(), dtype=np.float64)[:3]
    elif diffuse.Get() is not None:
        material.base_color = np.asarray(diffuse.Get(), dtype=np.float64)[:3]
    return material


def _read_usd_texture(asset_path, path: Path, policy: TexturePolicy):
    """(texture, source) of a UsdUVTexture's file: a member of the .usdz itself, or a file the policy allows."""
    resolved = asset_path.resolvedPath or ""
    raw = asset_path.path
    try:
        m = re.match(r"^(.*\.usdz)\[(.+)\]$", resolved)
        if m:
            with zipfile.ZipFile(m.group(1)) as z:
                data, where = z.read(m.group(2)), f"{path}[{m.group(2)}]"
        elif path.suffix.lower() == ".usdz" and raw.lstrip("./") in zipfile.ZipFile(path).namelist():
            with zipfile.ZipFile(path) as z:
                data, where = z.read(raw.lstrip("./")), f"{path}[{raw}]"
        else:
            located = policy.locate(path.parent, resolved or raw)
            data, where = located.read_bytes(), str(located)
    except (TextureError, OSError, KeyError, zipfile.BadZipFile) as e:
        policy.record(raw, f"texture {e}" if isinstance(e, TextureError) else f"texture unreadable ({e})", path)
        return None, None
    try:
        return decode_texture(data), where
    except TextureError as e:
        policy.record(where, str(e), path)
        return None, None
