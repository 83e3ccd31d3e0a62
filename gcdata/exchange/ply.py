"""PLY writers for the toolkit's own point clouds and coloured meshes (binary little-endian).

:func:`write_point_cloud` is written here rather than through trimesh because it carries extra per-point properties
(normals and the progressive step that added each point) that trimesh's PLY writer drops; :func:`write_colored_mesh`
goes through trimesh. Colours are 8-bit stored sRGB; positions float32. Readers: :func:`gcdata.exchange.load_asset`
(meshes) and :func:`gcdata.exchange.load_point_cloud` / :func:`read_point_cloud_attributes` (points).
"""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import cast

import numpy as np

from ..imageio import to_uint8, write_bytes_atomic


def point_cloud_bytes(xyz: np.ndarray, rgb: np.ndarray | None = None, normal: np.ndarray | None = None,
                      step: np.ndarray | None = None) -> bytes:
    """Binary PLY: float x, y, z; uchar red, green, blue (from sRGB in [0, 1]); float nx, ny, nz; short step."""
    props = [("x", "float", "<f4"), ("y", "float", "<f4"), ("z", "float", "<f4")]
    if rgb is not None:
        props += [("red", "uchar", "u1"), ("green", "uchar", "u1"), ("blue", "uchar", "u1")]
    if normal is not None:
        props += [("nx", "float", "<f4"), ("ny", "float", "<f4"), ("nz", "float", "<f4")]
    if step is not None:
        props += [("step", "short", "<i2")]
    n = len(xyz)
    rec = np.empty(n, dtype=np.dtype([(name, dt) for name, _, dt in props]))
    for i, k in enumerate("xyz"):
        rec[k] = xyz[:, i]
    if rgb is not None:
        for i, k in enumerate(("red", "green", "blue")):
            rec[k] = to_uint8(rgb[:, i])
    if normal is not None:
        for i, k in enumerate(("nx", "ny", "nz")):
            rec[k] = normal[:, i]
    if step is not None:
        rec["step"] = step
    header = "".join(f"property {t} {name}\n" for name, t, _ in props)
    return f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\n{header}end_header\n".encode() + rec.tobytes()


def write_point_cloud(path: str | Path, xyz: np.ndarray, rgb: np.ndarray | None = None,
                      normal: np.ndarray | None = None, step: np.ndarray | None = None) -> None:
    write_bytes_atomic(path, point_cloud_bytes(xyz, rgb, normal, step))


def read_point_cloud_attributes(path: str | Path) -> dict[str, np.ndarray]:
    """Every per-vertex property of a PLY (binary or ASCII; a mesh's vertices too): 'xyz' (N,3) float64, and where
    present 'rgb' (N,3) in [0, 1] and 'normal' (N,3); other properties by name. Colours: the property's type
    decides (docs/conventions.md) -- unsigned integer colours are divided by their type's maximum (uchar 255,
    ushort 65535), float colours are already in [0, 1] (taken as they are; values outside are refused, naming the
    file). AssetError naming the file for anything
    unreadable."""
    import trimesh

    from ..errors import AssetError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), file_type="ply", process=False)
        data = loaded.metadata["_ply_raw"]["vertex"]["data"]
    except Exception as e:  # trimesh raises many types for damaged files
        raise AssetError(f"{path}: not a readable PLY point cloud ({type(e).__name__}: {e})") from None
    # trimesh's PLY parser gives binary files as one structured array, ASCII ones as a dict of (N, 1) columns
    if isinstance(data, dict):
        cols = {k: np.asarray(v).reshape(len(v), -1)[:, 0] if np.ndim(v) == 2 and np.shape(v)[1] == 1 else np.asarray(v)
                for k, v in data.items()}
    else:
        cols = {k: data[k] for k in data.dtype.names}
    if not {"x", "y", "z"} <= set(cols):
        raise AssetError(f"{path}: the PLY's vertices have no x, y, z properties (has {', '.join(cols) or 'none'})")
    out = {"xyz": np.stack([cols["x"], cols["y"], cols["z"]], 1).astype(np.float64)}
    if {"red", "green", "blue"} <= set(cols):
        rgb = np.stack([cols["red"], cols["green"], cols["blue"]], 1)
        if np.issubdtype(rgb.dtype, np.unsignedinteger):  # uchar: / 255, ushort: / 65535
            out["rgb"] = rgb.astype(np.float64) / float(np.iinfo(rgb.dtype).max)
        elif not np.issubdtype(rgb.dtype, np.floating):
            raise AssetError(f"{path}: vertex colours of type {rgb.dtype} (use uchar, ushort, or float in [0, 1])")
        else:
            rgb = rgb.astype(np.float64)
            if rgb.size and not (np.all(np.isfinite(rgb)) and rgb.min() >= 0.0 and rgb.max() <= 1.0):
                raise AssetError(f"{path}: float vertex colours must lie in [0, 1] (got [{np.nanmin(rgb):.4g}, "
                                 f"{np.nanmax(rgb):.4g}]; 8-bit colours are stored as uchar)")
            out["rgb"] = rgb
    if {"nx", "ny", "nz"} <= set(cols):
        out["normal"] = np.stack([cols["nx"], cols["ny"], cols["nz"]], 1).astype(np.float64)
    for k in cols:
        if k not in ("x", "y", "z", "red", "green", "blue", "nx", "ny", "nz"):
            out[k] = np.asarray(cols[k])
    return out


def write_colored_mesh(path: str | Path, vertices: np.ndarray, faces: np.ndarray,
                       colors: np.ndarray | None = None) -> None:
    """A triangle mesh with optional per-vertex colours (sRGB in [0, 1]) as binary PLY."""
    import trimesh

    vc = None if colors is None else np.concatenate([to_uint8(colors), np.full((len(vertices), 1), 255, np.uint8)], 1)
    mesh = trimesh.Trimesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int64), vertex_colors=vc,
                           process=False)
    write_bytes_atomic(path, cast(bytes, mesh.export(file_type="ply", encoding="binary")))  # binary PLY: bytes
