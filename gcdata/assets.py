"""The one asset loader: OBJ+MTL, GLB/glTF, PLY and USD/USDA/USDC/USDZ garments -> :class:`GarmentAsset`.

A :class:`GarmentAsset` is a list of :class:`MeshPart`, one per material, each a triangle mesh with optional per-vertex
UVs and colours. Conventions of the loaded data:

* ``vertices`` are in the file's own coordinates; :attr:`GarmentAsset.to_y_up` is the 4x4 that turns them into a
  right-handed Y-up frame (identity for OBJ/PLY/glTF, which are Y-up by convention; from ``upAxis`` for USD) scaled
  to metres where the file says its units (USD ``metersPerUnit``).
* ``uv`` follows the OBJ convention: v points **up**, row 0 of the texture image is v = 1 (trimesh converts glTF's
  v-down UVs on load; USD ``st`` is v-up like OBJ).
* ``Material.base_color`` is *linear* RGB (MTL Kd, glTF baseColorFactor, UsdPreviewSurface diffuseColor);
  ``Material.texture`` is an 8-bit sRGB-encoded image (H,W,3); ``MeshPart.vertex_colors`` are sRGB-encoded in [0, 1].

Every failure raises :class:`AssetError`, whose message names the file and the reason in one line.
"""
from __future__ import annotations

import hashlib
import io
import re
import warnings
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

SUPPORTED_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".usd", ".usda", ".usdc", ".usdz")


class AssetError(ValueError):
    """An asset that cannot be used; the message names the file and the reason."""


@dataclass
class Material:
    name: str
    base_color: np.ndarray = field(default_factory=lambda: np.ones(3))  # linear RGB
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
        parts = [replace(p, vertices=apply_transform(matrix, p.vertices)) for p in self.parts]
        return replace(self, parts=parts)


def apply_transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    from .camera import transform_points

    return transform_points(matrix, points)


def asset_id_for(path: Path, root: Path | None = None) -> str:
    """A stable, readable id: the file stem, plus the format for non-OBJ files (``shirt`` from shirt.obj,
    ``shirt_glb`` from shirt.glb). With ``root``, the path relative to it is used instead ('/' -> '__'), which
    :func:`gcdata.render_job.collect_jobs` does only for stems that two files share."""
    rel = Path(path).relative_to(root) if root is not None else Path(Path(path).name)
    stem = str(rel.with_suffix("")).replace("\\", "/").strip("/")
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", stem.replace("/", "__"))
    suffix = Path(path).suffix.lower().lstrip(".")
    return stem if suffix == "obj" else f"{stem}_{suffix}"


def stable_hash(text: str) -> int:
    """A 63-bit integer hash of ``text`` that is the same in every process (Python's hash() is salted)."""
    return int.from_bytes(hashlib.sha256(text.encode("utf-8")).digest()[:8], "little") >> 1


def find_assets(root: Path) -> list[Path]:
    """Asset files under ``root`` (recursive, sorted); a file may be given directly."""
    root = Path(root)
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise AssetError(f"{root}: no such file or folder")
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in SUPPORTED_SUFFIXES
                  and not any(part.startswith(".") for part in p.relative_to(root).parts))


# -- loading -------------------------------------------------------------------------------------------------------
def _check_file(path: Path, suffixes: tuple[str, ...], kind: str) -> str:
    """The file's lower-case suffix, after checking that it exists and is one of ``suffixes``."""
    suffix = path.suffix.lower()
    if not path.is_file():
        raise AssetError(f"{path}: file not found")
    if suffix not in suffixes:
        raise AssetError(f"{path}: unsupported {kind} {suffix or '(no suffix)'}; supported: {', '.join(suffixes)}")
    return suffix


def load_asset(path: str | Path, asset_id: str | None = None) -> GarmentAsset:
    """Load one asset file. Raises :class:`AssetError` (file + reason) for anything unusable."""
    path = Path(path)
    suffix = _check_file(path, SUPPORTED_SUFFIXES, "format")
    if path.stat().st_size == 0:
        raise AssetError(f"{path}: empty file")
    asset_id = asset_id or asset_id_for(path)
    try:
        if suffix in (".usd", ".usda", ".usdc", ".usdz"):
            asset = _load_usd(path, asset_id)
        else:
            asset = _load_trimesh(path, asset_id)
    except AssetError:
        raise
    except Exception as e:  # parsers raise anything from KeyError to struct.error on corrupt/truncated input
        detail = " ".join(str(e).split())[:300]  # one line, whatever the parser printed
        raise AssetError(f"{path}: cannot parse {suffix[1:].upper()} ({type(e).__name__}: {detail})") from None
    _validate(asset)
    return asset


POINT_SUFFIXES = (".ply", ".npy", ".xyz", ".txt")


def load_point_cloud(path: str | Path) -> np.ndarray:
    """Points (N,3) float64 from a PLY (its vertices), an .npy array or an .xyz/.txt table (first three columns).
    Raises :class:`AssetError` naming the file for anything unreadable, empty or non-finite."""
    path = Path(path)
    suffix = _check_file(path, POINT_SUFFIXES, "point-cloud format")
    try:
        if suffix == ".npy":
            pts = np.load(path, allow_pickle=False)
        elif suffix in (".xyz", ".txt"):
            pts = np.loadtxt(path, ndmin=2)[:, :3] if path.stat().st_size else np.zeros((0, 3))
        else:
            import trimesh

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                loaded = trimesh.load(str(path), process=False)
                if isinstance(loaded, trimesh.Scene):
                    loaded = loaded.to_geometry()
                pts = np.asarray(loaded.vertices)
    except Exception as e:  # numpy/trimesh raise many types for corrupt files
        detail = " ".join(str(e).split())[:300]
        raise AssetError(f"{path}: not a readable point cloud ({type(e).__name__}: {detail})") from None
    try:
        return check_points(pts, "points")
    except ValueError as e:
        raise AssetError(f"{path}: {e}") from None


def check_points(points, name: str = "points") -> np.ndarray:
    """``points`` as a finite, non-empty (N,3) float64 array, else ValueError saying what is wrong."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    if len(p) == 0:
        raise ValueError(f"{name}: contains no points")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: contains NaN or infinite coordinates")
    return p


def _validate(asset: GarmentAsset) -> None:
    path = asset.source
    parts = [p for p in asset.parts if len(p.faces) > 0]
    if not parts:
        if any(len(p.vertices) for p in asset.parts):
            raise AssetError(f"{path}: point cloud without faces; a mesh with triangles is needed")
        raise AssetError(f"{path}: empty mesh (no vertices or faces)")
    for p in parts:
        if not np.all(np.isfinite(p.vertices)):
            bad = int((~np.isfinite(p.vertices)).any(axis=1).sum())
            raise AssetError(f"{path}: {bad} vertices with NaN or infinite coordinates (part {p.name!r})")
        if p.faces.min() < 0 or p.faces.max() >= len(p.vertices):
            raise AssetError(f"{path}: face indices out of range (part {p.name!r})")
        if p.uv is not None and (p.uv.shape != (len(p.vertices), 2) or not np.all(np.isfinite(p.uv))):
            raise AssetError(f"{path}: bad texture coordinates (part {p.name!r})")
    asset.parts = parts
    v, f, _ = asset.merged()
    extent = np.ptp(v[np.unique(f)], axis=0)
    if extent.max() <= 0:
        raise AssetError(f"{path}: degenerate mesh (all vertices at one point)")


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


def _load_trimesh(path: Path, asset_id: str) -> GarmentAsset:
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
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if isinstance(geom, trimesh.PointCloud) or not hasattr(geom, "faces"):
            parts.append(MeshPart(str(node), np.asarray(geom.vertices, dtype=np.float64), np.zeros((0, 3), np.int64), Material(str(node))))
            continue
        vertices = apply_transform(np.asarray(transform), np.asarray(geom.vertices, dtype=np.float64))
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


# -- USD -------------------------------------------------------------------------------------------------------------
def _load_usd(path: Path, asset_id: str) -> GarmentAsset:
    from pxr import Usd, UsdGeom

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
        points = apply_transform(m, points)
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
        material = _usd_material(prim, path, notes)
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


def _usd_material(prim, path: Path, notes: list[str]) -> Material:
    from pxr import UsdShade

    name = prim.GetName()
    mat, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    material = Material(name, base_color=np.array([0.18, 0.18, 0.18]))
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
            material.texture, material.texture_source = _read_usd_texture(asset_path, path, notes)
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


def _read_usd_texture(asset_path, path: Path, notes: list[str]):
    from PIL import Image

    resolved = asset_path.resolvedPath or ""
    raw = asset_path.path
    data = None
    try:
        m = re.match(r"^(.*\.usdz)\[(.+)\]$", resolved)
        if m:
            with zipfile.ZipFile(m.group(1)) as z:
                data = z.read(m.group(2))
        elif resolved and Path(resolved).is_file():
            data = Path(resolved).read_bytes()
        elif path.suffix.lower() == ".usdz":
            with zipfile.ZipFile(path) as z:
                member = raw.lstrip("./")
                if member in z.namelist():
                    data = z.read(member)
        elif (path.parent / raw).is_file():
            data = (path.parent / raw).read_bytes()
    except (OSError, KeyError, zipfile.BadZipFile):
        data = None
    if data is None:
        notes.append(f"{path}: texture {raw} not found; using the material's diffuse colour")
        return None, None
    try:
        img = Image.open(io.BytesIO(data))
        return _texture_array(img), f"{path}[{raw}]"
    except Exception as e:
        notes.append(f"{path}: texture {raw} is not a readable image ({e}); using the material's diffuse colour")
        return None, None
