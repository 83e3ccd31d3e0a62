"""OBJ+MTL, glTF/GLB and PLY through trimesh -> :class:`gcdata.asset.GarmentAsset` (one part per material)."""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ..asset import GarmentAsset, Material, MeshPart
from ..camera import transform_points


def _texture_array(image) -> np.ndarray | None:
    if image is None:
        return None
    arr = np.asarray(image.convert("RGB"))
    return np.ascontiguousarray(arr, dtype=np.uint8)


def _mtl_texture_references(obj_path: Path) -> list[tuple[Path, Path]]:
    """(mtl file, texture file) for every map_Kd an OBJ's MTL files declare."""
    refs = []
    try:
        head = obj_path.read_text(errors="replace")
    except OSError:
        return refs
    for m in re.finditer(r"^\s*mtllib\s+(.+?)\s*$", head, flags=re.M):
        mtl = obj_path.parent / m.group(1)
        if not mtl.is_file():
            continue
        for t in re.finditer(r"^\s*map_Kd\s+(?:-\S+\s+\S+\s+)*(.+?)\s*$", mtl.read_text(errors="replace"), flags=re.M):
            refs.append((mtl, mtl.parent / t.group(1)))
    return refs


def load_trimesh_format(path: Path, asset_id: str) -> GarmentAsset:
    import trimesh

    fmt = path.suffix.lower().lstrip(".")
    notes: list[str] = []
    if fmt == "obj":
        mtllibs = re.findall(r"^\s*mtllib\s+(.+?)\s*$", path.read_text(errors="replace"), flags=re.M)
        for lib in mtllibs:
            if not (path.parent / lib).is_file():
                notes.append(f"{path}: material library {lib} not found; parts use a grey default colour")
        for mtl, tex in _mtl_texture_references(path):
            if not tex.is_file():
                notes.append(f"{mtl}: texture file {tex} not found; using the material's Kd colour")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = trimesh.load(str(path), force="scene", process=False)
    parts: list[MeshPart] = []
    # parts in file order: trimesh lists a glTF's geometry nodes in reverse, but keeps its meshes in file order
    order = {name: i for i, name in enumerate(scene.geometry)}
    nodes = sorted(scene.graph.nodes_geometry, key=lambda n: order.get(scene.graph[n][1], len(order)))
    for node in nodes:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if isinstance(geom, trimesh.PointCloud) or not hasattr(geom, "faces"):
            parts.append(MeshPart(str(node), np.asarray(geom.vertices, dtype=np.float64), np.zeros((0, 3), np.int64), Material(str(node))))
            continue
        vertices = transform_points(np.asarray(transform), np.asarray(geom.vertices, dtype=np.float64))
        faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
        material = Material(str(geom_name))
        uv = colors = None
        visual = geom.visual
        if visual.kind == "texture" or isinstance(visual, trimesh.visual.TextureVisuals):
            mat = visual.material
            material.name = getattr(mat, "name", None) or str(geom_name)
            if isinstance(mat, trimesh.visual.material.PBRMaterial):
                factor = mat.baseColorFactor
                img = mat.baseColorTexture
            else:
                factor = getattr(mat, "diffuse", None)
                img = getattr(mat, "image", None)
            if factor is not None:
                factor = np.asarray(factor, dtype=np.float64)[:3]
                material.base_color = factor / 255.0 if factor.max() > 1.0 or np.issubdtype(np.asarray(factor).dtype, np.integer) else factor
            material.texture = _texture_array(img)
            if material.texture is not None:
                material.texture_source = f"{path}:{material.name}"
            if visual.uv is not None and len(visual.uv) == len(vertices):
                uv = np.asarray(visual.uv, dtype=np.float64)
        elif visual.kind == "vertex":
            colors = np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
        elif visual.kind == "face":
            # Per-face colours: give each face its own vertices so the colour is a per-vertex attribute.
            fc = np.asarray(visual.face_colors, dtype=np.float64)[:, :3] / 255.0
            vertices = vertices[faces.reshape(-1)]
            colors = np.repeat(fc, 3, axis=0)
            faces = np.arange(len(vertices)).reshape(-1, 3)
        parts.append(MeshPart(material.name, vertices, faces, material, uv, colors))
    if fmt in ("glb", "gltf"):
        units, mpu = "m", 1.0  # glTF is metres, Y up by specification
    else:
        units, mpu = "unknown", None
    return GarmentAsset(asset_id, path, fmt, parts, np.eye(4), units, mpu, notes)


