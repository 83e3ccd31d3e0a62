"""The one on-disk layout of rendered datasets: where every file lives, and how it is written and read back.

::

    OUT/
      index.json                 dataset index: assets, their views and status (rewritten after every asset)
      ASSET/
        rgb/VIEW.png             8-bit sRGB, straight alpha = pixel coverage
        rgb_linear/VIEW.exr      optional: linear RGB premultiplied + A (channels R,G,B,A)
        depth/VIEW.exr           float32 z-depth (channel Z), 0.0 on background
        mask/VIEW.png            8-bit, 255 where the pixel-centre ray hits the garment
        normal/VIEW.exr          float32 world-space unit normals facing the camera (channels normal.R/G/B = x/y/z)
        cameras.json             per view: intrinsics, K, c2w/w2c (OpenCV), azimuth/elevation, seed, files
        transforms.json          nerfstudio: fl_x, fl_y, cx, cy, w, h, frames[file_path, depth_file_path,
                                 mask_path, transform_matrix (camera-to-world, OpenGL axes)]
        meta.json                written last: normalisation, random rotation, seeds, versions, timings, status

An asset is finished when its ``meta.json`` says ``"status": "complete"``; ``meta.json`` is written after every
other file, atomically, so a killed run never leaves an asset that looks finished but is not.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .camera import Camera, opencv_to_opengl
from .imageio import (linear_to_srgb, read_exr_channel, read_png, to_uint8, write_exr, write_png,
                      write_text_atomic)

DEPTH_CHANNEL = "Z"
NORMAL_CHANNEL = "normal"
BACKGROUND_DEPTH = 0.0
LAYOUT_VERSION = 1


class LayoutError(ValueError):
    """A rendered asset folder that is incomplete or inconsistent; the message names the file and the reason."""


def dumps(obj) -> str:
    """JSON exactly as every file of the layout is written (stable key order, so equal content = equal bytes)."""
    return json.dumps(obj, indent=1, sort_keys=True) + "\n"


def write_json(path: Path, obj) -> None:
    write_text_atomic(path, dumps(obj))


def read_json(path: Path):
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise LayoutError(f"{path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise LayoutError(f"{path}: not valid JSON ({e})") from None


@dataclass(frozen=True)
class ViewFiles:
    """Paths of one view's files, relative to the asset folder."""

    rgb: str
    depth: str
    mask: str
    normal: str
    rgb_linear: str | None = None

    @classmethod
    def for_view(cls, name: str, linear: bool = False) -> "ViewFiles":
        return cls(f"rgb/{name}.png", f"depth/{name}.exr", f"mask/{name}.png", f"normal/{name}.exr",
                   f"rgb_linear/{name}.exr" if linear else None)

    def to_dict(self) -> dict:
        d = {"rgb": self.rgb, "depth": self.depth, "mask": self.mask, "normal": self.normal}
        if self.rgb_linear:
            d["rgb_linear"] = self.rgb_linear
        return d


class AssetDir:
    """Reads and writes one asset's folder of a rendered dataset."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    @property
    def asset_id(self) -> str:
        return self.root.name

    @property
    def meta_path(self) -> Path:
        return self.root / "meta.json"

    @property
    def cameras_path(self) -> Path:
        return self.root / "cameras.json"

    @property
    def transforms_path(self) -> Path:
        return self.root / "transforms.json"

    # -- writing -------------------------------------------------------------------------------------------------
    def write_view(self, files: ViewFiles, rgba_linear_premult: np.ndarray, depth: np.ndarray, mask: np.ndarray,
                   normals: np.ndarray) -> None:
        alpha = np.clip(rgba_linear_premult[..., 3], 0.0, 1.0)
        straight = np.where(alpha[..., None] > 0, rgba_linear_premult[..., :3] / np.maximum(alpha[..., None], 1e-12), 0.0)
        rgba8 = np.concatenate([to_uint8(linear_to_srgb(straight)), to_uint8(alpha)[..., None]], axis=-1)
        write_png(self.root / files.rgb, rgba8)
        if files.rgb_linear:
            write_exr(self.root / files.rgb_linear, {"R": rgba_linear_premult[..., 0], "G": rgba_linear_premult[..., 1],
                                                     "B": rgba_linear_premult[..., 2], "A": rgba_linear_premult[..., 3]})
        write_exr(self.root / files.depth, {DEPTH_CHANNEL: np.where(mask, depth, BACKGROUND_DEPTH).astype(np.float32)})
        write_png(self.root / files.mask, np.where(mask, 255, 0).astype(np.uint8))
        write_exr(self.root / files.normal, {NORMAL_CHANNEL: normals.astype(np.float32)})

    def write_cameras(self, views: list[dict]) -> None:
        """``views``: dicts with name, trajectory, index, azimuth_deg, elevation_deg, seed, camera (Camera), files."""
        out = []
        for v in views:
            cam: Camera = v["camera"]
            entry = {k: v[k] for k in ("name", "trajectory", "index", "azimuth_deg", "elevation_deg", "seed")}
            entry.update(cam.to_dict())
            entry["files"] = v["files"].to_dict()
            out.append(entry)
        write_json(self.cameras_path, {"convention": "OpenCV camera axes (x right, y down, z forward); c2w maps "
                                                     "camera to the normalised world (Y up, front +Z); pixel centres "
                                                     "at +0.5; depth files hold z-depth, 0 = background",
                                       "views": out})
        write_json(self.transforms_path, nerfstudio_transforms(views))

    def write_meta(self, meta: dict) -> None:
        write_json(self.meta_path, meta)

    # -- reading -------------------------------------------------------------------------------------------------
    def meta(self) -> dict:
        return read_json(self.meta_path)

    def is_complete(self) -> bool:
        try:
            return self.meta().get("status") == "complete"
        except LayoutError:
            return False

    def views(self) -> list[dict]:
        """cameras.json views, each with a ``camera`` (:class:`Camera`) and ``files`` (:class:`ViewFiles`)."""
        data = read_json(self.cameras_path)
        out = []
        for i, v in enumerate(data.get("views", [])):
            try:
                cam = Camera.from_dict(v)
                files = ViewFiles(**v["files"])
            except (KeyError, TypeError, ValueError) as e:
                raise LayoutError(f"{self.cameras_path}: view {i} is inconsistent ({e})") from None
            out.append({**v, "camera": cam, "files": files})
        if not out:
            raise LayoutError(f"{self.cameras_path}: no views")
        return out

    def view(self, name: str) -> dict:
        for v in self.views():
            if v["name"] == name:
                return v
        raise LayoutError(f"{self.cameras_path}: no view named {name!r}")

    def read_rgba(self, files: ViewFiles) -> np.ndarray:
        """(H,W,4) float in [0,1]: sRGB colour as stored and straight alpha."""
        a = read_png(self.root / files.rgb)
        if a.ndim != 3 or a.shape[2] != 4:
            raise LayoutError(f"{self.root / files.rgb}: expected an RGBA PNG, got shape {a.shape}")
        return a.astype(np.float32) / 255.0

    def read_depth(self, files: ViewFiles) -> np.ndarray:
        return read_exr_channel(self.root / files.depth, DEPTH_CHANNEL)

    def read_mask(self, files: ViewFiles) -> np.ndarray:
        return read_png(self.root / files.mask) > 127

    def read_normals(self, files: ViewFiles) -> np.ndarray:
        return read_exr_channel(self.root / files.normal, NORMAL_CHANNEL)


def nerfstudio_transforms(views: list[dict]) -> dict:
    """nerfstudio ``transforms.json``: shared intrinsics, per-frame camera-to-world in OpenGL axes."""
    k = views[0]["camera"].intrinsics
    frames = []
    for v in views:
        cam: Camera = v["camera"]
        if cam.intrinsics != k:
            raise ValueError("nerfstudio transforms.json needs the same intrinsics for every view")
        files: ViewFiles = v["files"]
        frames.append({"file_path": files.rgb, "depth_file_path": files.depth, "mask_path": files.mask,
                       "transform_matrix": opencv_to_opengl(cam.c2w).tolist(), "name": v["name"]})
    return {"camera_model": "OPENCV", "fl_x": k.fx, "fl_y": k.fy, "cx": k.cx, "cy": k.cy, "w": k.width, "h": k.height,
            "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "frames": frames}


def read_index(out_dir: Path) -> dict:
    p = Path(out_dir) / "index.json"
    if not p.is_file():
        return {"layout_version": LAYOUT_VERSION, "assets": {}}
    return read_json(p)


def write_index(out_dir: Path, index: dict) -> None:
    write_json(Path(out_dir) / "index.json", index)


# -- training pairs (gcdata simulate) ------------------------------------------------------------------------------
#
#   PAIRS/
#     index.jsonl                       one line per pair, all assets (paths relative to PAIRS/)
#     ASSET/
#       step_NN_VIEW/warped_rgb.png     RGBA: warped colour (stored sRGB), alpha = known mask
#       step_NN_VIEW/warped_depth.exr   warped z-depth (channel Z), 0 where unknown
#       step_NN_VIEW/known_mask.png     255 where known
#       step_NN_VIEW/pose.json          R, T (anchor -> target camera), absolute c2w of both, K
#       pairs.jsonl                     this asset's lines of index.jsonl
#       pointcloud.ply                  the final merged cloud (xyz, rgb, normal, step)
#       meta.json                       written last: per-step statistics (CVCS, ...), cloud report, settings


class PairAssetDir:
    def __init__(self, pairs_root: Path, asset_id: str):
        self.pairs_root = Path(pairs_root)
        self.root = self.pairs_root / asset_id

    def step_dir(self, index: int, view_name: str) -> Path:
        return self.root / f"step_{index:02d}_{view_name}"

    def write_step(self, index: int, view_name: str, rgb: np.ndarray, depth: np.ndarray, known: np.ndarray,
                   pose: dict) -> dict:
        d = self.step_dir(index, view_name)
        rgba = np.concatenate([to_uint8(np.clip(rgb, 0.0, 1.0)), np.where(known, 255, 0).astype(np.uint8)[..., None]], -1)
        write_png(d / "warped_rgb.png", rgba)
        write_exr(d / "warped_depth.exr", {DEPTH_CHANNEL: np.where(known, depth, BACKGROUND_DEPTH).astype(np.float32)})
        write_png(d / "known_mask.png", np.where(known, 255, 0).astype(np.uint8))
        write_json(d / "pose.json", pose)
        rel = lambda p: str((d / p).relative_to(self.pairs_root))
        return {"warped_rgb": rel("warped_rgb.png"), "warped_depth": rel("warped_depth.exr"),
                "known_mask": rel("known_mask.png"), "pose": rel("pose.json")}

    def write_cloud(self, xyz: np.ndarray, rgb: np.ndarray, normal: np.ndarray, step: np.ndarray) -> None:
        """Binary little-endian PLY with float xyz, uchar rgb, float normals and a short step index."""
        n = len(xyz)
        dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
                       ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"), ("step", "<i2")])
        rec = np.empty(n, dtype=dt)
        for i, k in enumerate("xyz"):
            rec[k] = xyz[:, i]
        for i, k in enumerate(("red", "green", "blue")):
            rec[k] = to_uint8(rgb[:, i])
        for i, k in enumerate(("nx", "ny", "nz")):
            rec[k] = normal[:, i]
        rec["step"] = step
        props = "".join(f"property {t} {name}\n" for name, t in
                        [("x", "float"), ("y", "float"), ("z", "float"), ("red", "uchar"), ("green", "uchar"),
                         ("blue", "uchar"), ("nx", "float"), ("ny", "float"), ("nz", "float"), ("step", "short")])
        header = f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\n{props}end_header\n".encode()
        from .imageio import write_bytes_atomic

        write_bytes_atomic(self.root / "pointcloud.ply", header + rec.tobytes())

    def write_pairs(self, lines: list[dict]) -> None:
        write_text_atomic(self.root / "pairs.jsonl", "".join(json.dumps(l, sort_keys=True) + "\n" for l in lines))

    def write_meta(self, meta: dict) -> None:
        write_json(self.root / "meta.json", meta)

    def meta(self) -> dict:
        return read_json(self.root / "meta.json")

    def is_complete(self) -> bool:
        try:
            return self.meta().get("status") == "complete" and (self.root / "pairs.jsonl").is_file()
        except LayoutError:
            return False

    def pairs(self) -> list[dict]:
        p = self.root / "pairs.jsonl"
        try:
            return [json.loads(l) for l in p.read_text().splitlines() if l.strip()]
        except FileNotFoundError:
            raise LayoutError(f"{p}: file not found") from None


class PairsDir:
    """The root of a pairs dataset."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def asset(self, asset_id: str) -> PairAssetDir:
        return PairAssetDir(self.root, asset_id)

    def rel(self, path: Path) -> str:
        """``path`` relative to the pairs root (how index.jsonl refers to rendered files)."""
        import os

        return os.path.relpath(Path(path).resolve(), self.root.resolve())

    @property
    def index_path(self) -> Path:
        return self.root / "index.jsonl"

    def write_index(self, asset_ids: list[str]) -> None:
        lines = []
        for aid in asset_ids:
            a = self.asset(aid)
            if a.is_complete():
                lines += a.pairs()
        write_text_atomic(self.index_path, "".join(json.dumps(l, sort_keys=True) + "\n" for l in lines))

    def read_index(self) -> list[dict]:
        try:
            return [json.loads(l) for l in self.index_path.read_text().splitlines() if l.strip()]
        except FileNotFoundError:
            raise LayoutError(f"{self.index_path}: file not found (run `gcdata simulate` first)") from None
