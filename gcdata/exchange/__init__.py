"""The one asset loader: garment files -> :class:`gcdata.asset.GarmentAsset`, and point-cloud files -> arrays.

Formats: OBJ+MTL, GLB/glTF and PLY (:mod:`.trimesh_formats`, through trimesh), USD/USDA/USDC/USDZ
(:mod:`.usd`, through usd-core); :mod:`.gltf` writes the toolkit's own GLB files. Every failure raises
:class:`gcdata.errors.AssetError` whose message names the file and the reason in one line; what is read is
validated once, here.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..asset import GarmentAsset
from ..errors import AssetError, PointCloudWithoutFaces
from ..geometry import check_points
from ..identity import readable_id

SUPPORTED_SUFFIXES = (".obj", ".glb", ".gltf", ".ply", ".usd", ".usda", ".usdc", ".usdz")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
POINT_SUFFIXES = (".ply", ".npy", ".xyz", ".txt")

__all__ = ["SUPPORTED_SUFFIXES", "POINT_SUFFIXES", "find_assets", "load_asset", "load_point_cloud"]


def find_assets(root: Path, exclude: tuple = ()) -> list[Path]:
    """Asset files under ``root`` (recursive, sorted, hidden files and folders skipped); a file may be given.
    ``exclude``: folders whose files are not inputs (an output folder inside the input: its own ``mesh.glb``)."""
    import os

    root = Path(root)
    if root.is_file():
        return [root]
    if not root.is_dir():
        raise AssetError(f"{root}: no such file or folder")
    skip = [os.path.realpath(e) + os.sep for e in exclude]
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in SUPPORTED_SUFFIXES
                  and not any(part.startswith(".") for part in p.relative_to(root).parts)
                  and not (skip and any(os.path.realpath(p).startswith(s) for s in skip)))


def _check_file(path: Path, suffixes: tuple[str, ...], kind: str) -> str:
    """The file's lower-case suffix, after checking that it exists and is one of ``suffixes``."""
    suffix = path.suffix.lower()
    if not path.is_file():
        raise AssetError(f"{path}: file not found")
    if suffix not in suffixes:
        raise AssetError(f"{path}: unsupported {kind} {suffix or '(no suffix)'}; supported: {', '.join(suffixes)}")
    return suffix


TEXTURE_POLICIES = ("lenient", "strict")


def load_asset(path: str | Path, asset_id: str | None = None, root: str | Path | None = None,
               texture_policy: str = "lenient") -> GarmentAsset:
    """Load one asset file. Raises :class:`AssetError` (file + reason) for anything unusable.

    ``root``: the input folder references may reach (default: the file's own folder). Texture problems
    (:mod:`.textures`) fail the asset under ``texture_policy="strict"``; under ``"lenient"`` the part keeps its
    material colour, and each problem is a warning and an entry of :attr:`GarmentAsset.texture_problems`."""
    from .textures import TexturePolicy

    path = Path(path)
    suffix = _check_file(path, SUPPORTED_SUFFIXES, "format")
    if texture_policy not in TEXTURE_POLICIES:
        raise ValueError(f"texture_policy must be one of {', '.join(TEXTURE_POLICIES)}, got {texture_policy!r}")
    if path.stat().st_size == 0:
        raise AssetError(f"{path}: empty file")
    asset_id = asset_id or readable_id(path)
    policy = TexturePolicy(Path(root) if root is not None else path.parent)
    try:
        if suffix in USD_SUFFIXES:
            from .usd import load_usd

            asset = load_usd(path, asset_id, policy)
        else:
            from .trimesh_formats import load_trimesh_format

            asset = load_trimesh_format(path, asset_id, policy)
    except AssetError:
        raise
    except Exception as e:  # parsers raise anything from KeyError to struct.error on corrupt/truncated input
        detail = " ".join(str(e).split())[:300]  # one line, whatever the parser printed
        raise AssetError(f"{path}: cannot parse {suffix[1:].upper()} ({type(e).__name__}: {detail})") from None
    _validate(asset)
    seen = set()
    for p in policy.problems:  # one entry per texture file, however many materials share it
        if p.file in seen:
            continue
        seen.add(p.file)
        if texture_policy == "strict":
            raise AssetError(f"{path}: texture problem: {p.message()} (texture_policy: strict)")
        asset.texture_problems.append(p.to_dict())
        asset.warnings.append(f"{p.message()}; the material's colour is used")
    return asset


def _validate(asset: GarmentAsset) -> None:
    path = asset.source
    parts = [p for p in asset.parts if len(p.faces) > 0]
    if not parts:
        if any(len(p.vertices) for p in asset.parts):
            raise PointCloudWithoutFaces(f"{path}: point cloud without faces; a mesh with triangles is needed")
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
    tri = v[f]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not (area2 > 1e-12 * extent.max() ** 2).any():
        raise AssetError(f"{path}: degenerate mesh (all {len(f)} triangles have zero area)")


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
        else:  # the one PLY point reader (binary and ASCII), shared with the readers of colours and normals
            from .ply import read_point_cloud_attributes

            pts = read_point_cloud_attributes(path)["xyz"]
    except AssetError:
        raise
    except Exception as e:  # numpy/trimesh raise many types for corrupt files
        detail = " ".join(str(e).split())[:300]
        raise AssetError(f"{path}: not a readable point cloud ({type(e).__name__}: {detail})") from None
    try:
        return check_points(pts, "points")
    except ValueError as e:
        raise AssetError(f"{path}: {e}") from None
