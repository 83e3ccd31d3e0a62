"""OBJ+MTL, glTF/GLB and PLY through trimesh -> :class:`gcdata.asset.GarmentAsset` (one part per material).

What trimesh would decide on its own is decided here, the same way on every machine: the text encoding of OBJ and
MTL files (:func:`gcdata.exchange.textures.decode_text`), which files a reference may reach and how textures decode
(:class:`gcdata.exchange.textures.TexturePolicy`, through :class:`_Resolver`, which trimesh asks for every MTL,
texture and glTF buffer), and which glTF extensions a file may require.
"""
from __future__ import annotations

import io
import json
import re
import struct
import warnings
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..asset import DEFAULT_BASE_COLOR, GarmentAsset, Material, MeshPart
from ..camera import transform_points
from ..errors import AssetError
from .textures import TextureError, TexturePolicy, decode_text, decode_texture, image_to_rgb8

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".tif", ".tiff", ".gif", ".webp")
# extensions a file may *require* that change nothing this loader reads (anything else, such as Draco or meshopt
# compression, is refused by name instead of being misread)
SUPPORTED_GLTF_EXTENSIONS = {"KHR_materials_unlit", "KHR_materials_emissive_strength", "KHR_materials_ior",
                             "KHR_materials_specular"}


class _Resolver:
    """trimesh's view of the asset's folder: every file goes through the texture policy."""

    def __init__(self, base_dir: Path, policy: TexturePolicy, referrer: Path):
        self.base_dir, self.policy, self.referrer = Path(base_dir), policy, referrer
        self.textures: dict[str, np.ndarray] = {}  # reference as written -> decoded uint8 RGB

    def get(self, name: str) -> bytes:
        ref = name.split()[-1] if name.strip().startswith("-") else name  # MTL map options (-s 1 1 1 file.png)
        kind = "material library" if ref.lower().endswith(".mtl") else "texture"
        try:
            path = self.policy.locate(self.base_dir, ref)
            data = path.read_bytes()
        except (TextureError, OSError) as e:
            self.policy.record(self.base_dir / ref, f"{kind} {e}", self.referrer)
            raise OSError(str(e)) from None  # trimesh then goes on without it
        if kind == "material library":
            text = decode_text(data)
            if not re.search(r"^\s*newmtl\s", text, flags=re.M):
                self.policy.record(path, "material library defines no material (not an MTL file?)", self.referrer)
            self.referrer_mtl = path
            return text.encode("utf-8")
        if path.suffix.lower() in IMAGE_SUFFIXES:
            try:
                self.textures[name] = decode_texture(data)
            except TextureError as e:
                self.policy.record(path, str(e), getattr(self, "referrer_mtl", self.referrer))
                raise OSError(str(e)) from None
        return data

    def __getitem__(self, name):
        return self.get(name)

    def namespaced(self, namespace: str) -> "_Resolver":
        r = _Resolver(self.base_dir / namespace, self.policy, self.referrer)
        r.textures = self.textures
        return r

    def keys(self):
        return iter(())

    def __contains__(self, name) -> bool:
        return False

    def write(self, name, data):
        raise OSError("read-only")


def _check_obj_text(path: Path, text: str) -> None:
    """OBJ faces index vertices from 1 (negative: relative); 0 is no vertex."""
    for i, line in enumerate(text.splitlines(), start=1):
        s = line.lstrip()
        if s.startswith("f ") or s.startswith("f\t"):
            for tok in s.split()[1:]:
                if tok.split("/")[0] in ("0", "+0", "-0"):
                    raise AssetError(f"{path}: line {i}: face index 0 (OBJ vertex indices start at 1)")


def _gltf_json(path: Path) -> dict:
    data = path.read_bytes()
    if path.suffix.lower() == ".glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise AssetError(f"{path}: not a binary glTF (no glTF header)")
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON" or 20 + length > len(data):
            raise AssetError(f"{path}: truncated binary glTF (its JSON chunk is cut short)")
        data = data[20:20 + length]
    try:
        return json.loads(decode_text(data))
    except json.JSONDecodeError as e:
        raise AssetError(f"{path}: not valid glTF JSON ({e})") from None


def _check_gltf(path: Path) -> None:
    required = set(_gltf_json(path).get("extensionsRequired") or [])
    unsupported = sorted(required - SUPPORTED_GLTF_EXTENSIONS)
    if unsupported:
        raise AssetError(f"{path}: requires glTF extension(s) {', '.join(unsupported)}, which this loader cannot "
                         f"decode (decompress the file first, e.g. with gltf-transform)")


def load_trimesh_format(path: Path, asset_id: str, policy: TexturePolicy) -> GarmentAsset:
    import trimesh

    fmt = path.suffix.lower().lstrip(".")
    resolver: Any = _Resolver(path.parent, policy, path)  # duck-types trimesh's Resolver
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if fmt == "obj":
            text = decode_text(path.read_bytes())
            _check_obj_text(path, text)
            scene = cast("trimesh.Scene", trimesh.load(io.BytesIO(text.encode("utf-8")), file_type="obj",
                                                       resolver=resolver, force="scene", process=False))
        else:
            if fmt in ("glb", "gltf"):
                _check_gltf(path)
            scene = cast("trimesh.Scene", trimesh.load(str(path), force="scene", process=False, resolver=resolver))
    parts: list[MeshPart] = []
    # parts in file order: trimesh lists a glTF's geometry nodes in reverse, but keeps its meshes in file order
    order = {name: i for i, name in enumerate(scene.geometry)}
    nodes = sorted(scene.graph.nodes_geometry, key=lambda n: order.get(scene.graph[n][1], len(order)))
    for node in nodes:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if isinstance(geom, trimesh.PointCloud) or not hasattr(geom, "faces"):
            parts.append(MeshPart(str(node), np.asarray(geom.vertices, dtype=np.float64), np.zeros((0, 3), np.int64),
                                  Material(str(node))))
            continue
        vertices = transform_points(np.asarray(transform), np.asarray(geom.vertices, dtype=np.float64))
        faces = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
        material = Material(str(geom_name))
        uv = colors = None
        visual = geom.visual
        if visual.kind == "texture" or isinstance(visual, trimesh.visual.TextureVisuals):
            mat = visual.material
            material.name = getattr(mat, "name", None) or str(geom_name)
            material.base_color = np.ones(3)  # a material's factor multiplies its texture: 1 unless the file says
            if isinstance(mat, trimesh.visual.material.PBRMaterial):
                factor, img = mat.baseColorFactor, mat.baseColorTexture
            else:
                factor, img = getattr(mat, "diffuse", None), getattr(mat, "image", None)
                if img is not None and "file_path" not in img.info and max(img.size) <= 2:
                    # trimesh's stand-in when the OBJ names no usable material (empty_material): the file gives
                    # no colour, so the part gets the toolkit's one default
                    factor, img = None, None
                    material.base_color = np.array(DEFAULT_BASE_COLOR)
            if factor is not None:
                factor = np.asarray(factor, dtype=np.float64)[:3]
                material.base_color = factor / 255.0 if factor.max() > 1.0 or np.issubdtype(np.asarray(factor).dtype, np.integer) else factor
            if img is not None:
                ref = img.info.get("file_path")
                if ref is not None and ref in resolver.textures:
                    material.texture, material.texture_source = resolver.textures[ref], str(path.parent / ref)
                else:  # embedded in the file (GLB)
                    try:
                        img.load()
                        material.texture, material.texture_source = image_to_rgb8(img), f"{path}:{material.name}"
                    except (OSError, SyntaxError, ValueError) as e:
                        policy.record(f"{path}:{material.name}", f"embedded texture unreadable ({e})", path)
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
    return GarmentAsset(asset_id, path, fmt, parts, np.eye(4), units, mpu, [])
