"""The on-disk layout of a rendered dataset (``gcdata render``): where every file lives, how it is written and
read back.

::

    OUT/
      index.json                 derived: every complete asset (from its meta.json) and this run's failures;
                                 rebuilt by every run, never the only record of anything
      ASSET/
        rgb/VIEW.png             8-bit sRGB, straight alpha = pixel coverage
        rgb_linear/VIEW.exr      optional: linear RGB premultiplied + A (channels R,G,B,A)
        depth/VIEW.exr           float32 z-depth (channel Z), 0.0 on background
        depth_ns/VIEW.npy        the same z-depth for nerfstudio: float32 in thousandths of a normalised unit
                                 (depth x 1000), so nerfstudio's default depth_unit_scale_factor 1e-3 gives back
                                 normalised units (float32 rounding only: relative error < 1e-7)
        mask/VIEW.png            8-bit, 255 where the pixel-centre ray hits the garment
        normal/VIEW.exr          float32 world-space unit normals facing the camera (channels normal.R/G/B = x/y/z)
        cameras.json             per view: the view record (gcdata.views.View): angles, seed, K, c2w/w2c, files
        transforms.json          nerfstudio: fl_x, fl_y, cx, cy, w, h, depth_unit_scale_factor (1e-3),
                                 frames[file_path, depth_file_path (depth_ns/VIEW.npy), mask_path,
                                 transform_matrix (camera-to-world, OpenGL axes)]
        mesh.glb                 the ground-truth mesh in the normalised frame, as rendered (one mesh and material
                                 per part, textures embedded): what later stages score against
        meta.json                written last: source (path relative to the input root, sha256, licence), , normalisation, random rotation,
                                 seeds, settings, versions, timings, status

A folder is self-contained: moving or copying it loses nothing, no later stage opens the source asset again.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..camera import opencv_to_opengl
from ..errors import AssetError, LayoutError
from ..imageio import linear_to_srgb, read_exr_channel, read_png, to_uint8, write_exr, write_npy, write_png
from ..views import View, ViewFiles
from . import LAYOUT_VERSION, AssetFolder, check_fields, read_json, write_json

DEPTH_CHANNEL = "Z"
NORMAL_CHANNEL = "normal"
BACKGROUND_DEPTH = 0.0
MESH_FILE = "mesh.glb"
#: nerfstudio's depth files hold depth / NERFSTUDIO_DEPTH_SCALE: its dataparser multiplies what it loads by
#: depth_unit_scale_factor, whose default is this 1e-3 (millimetres to metres), so no flag is needed
NERFSTUDIO_DEPTH_SCALE = 1e-3
CAMERAS_CONVENTION = ("OpenCV camera axes (x right, y down, z forward); c2w maps camera to the normalised world (Y up, "
                      "front +Z); pixel centres at +0.5; depth files hold z-depth, 0 = background")


def view_files(name: str, linear: bool = False) -> ViewFiles:
    """Where the files of view ``name`` go, relative to the asset folder."""
    return ViewFiles(f"rgb/{name}.png", f"depth/{name}.exr", f"mask/{name}.png", f"normal/{name}.exr",
                     f"rgb_linear/{name}.exr" if linear else None)


def nerfstudio_depth_file(files: ViewFiles) -> str:
    """Where a view's nerfstudio depth goes (``depth_ns/VIEW.npy``), relative to the asset folder."""
    return f"depth_ns/{Path(files.depth).stem}.npy"


def encode_rgba(rgba_linear_premult: np.ndarray) -> np.ndarray:
    """Linear premultiplied RGBA float -> the stored 8-bit sRGB with straight alpha (colour 0 where alpha is 0)."""
    alpha = np.clip(rgba_linear_premult[..., 3], 0.0, 1.0)
    out = np.zeros(alpha.shape + (4,), np.uint8)
    fg = alpha > 0  # the sRGB curve only where there is something: the garment covers a small part of the frame
    out[fg, :3] = to_uint8(linear_to_srgb(rgba_linear_premult[fg, :3] / alpha[fg, None]))
    out[..., 3] = to_uint8(alpha)
    return out


class AssetDir(AssetFolder):
    """Reads and writes one asset's folder of a rendered dataset."""

    ENTRIES = ("meta.json", "cameras.json", "transforms.json", MESH_FILE, "rgb", "rgb_linear", "depth", "mask", "normal")
    #: what later stages read from a complete render's meta.json (simulate, gceval run, the oracle)
    COMPLETE_FIELDS = {"source": "object", "source.sha256": "string", "seeding.asset_key": "string",
                       "settings": "object", "settings_fingerprint": "string", "parts": "list[object]",
                       "views": "list[string]", "lighting?": "object"}

    @property
    def cameras_path(self) -> Path:
        return self.root / "cameras.json"

    @property
    def transforms_path(self) -> Path:
        return self.root / "transforms.json"

    @property
    def mesh_path(self) -> Path:
        return self.root / MESH_FILE

    # -- writing -------------------------------------------------------------------------------------------------
    def write_view(self, files: ViewFiles, rgba_linear_premult: np.ndarray, depth: np.ndarray, mask: np.ndarray,
                   normals: np.ndarray | None, nerfstudio_depth: bool = False) -> None:
        """One view's files (``normals`` None: no normals file, e.g. an edit's G' renders; ``nerfstudio_depth``: also
        ``depth_ns/VIEW.npy``, what transforms.json names)."""
        write_png(self.root / files.rgb, encode_rgba(rgba_linear_premult))
        if files.rgb_linear:
            write_exr(self.root / files.rgb_linear, {"R": rgba_linear_premult[..., 0], "G": rgba_linear_premult[..., 1],
                                                     "B": rgba_linear_premult[..., 2], "A": rgba_linear_premult[..., 3]})
        z = np.where(mask, depth, BACKGROUND_DEPTH).astype(np.float32)
        write_exr(self.root / files.depth, {DEPTH_CHANNEL: z})
        if nerfstudio_depth:
            write_npy(self.root / nerfstudio_depth_file(files), z / np.float32(NERFSTUDIO_DEPTH_SCALE))
        write_png(self.root / files.mask, np.where(mask, 255, 0).astype(np.uint8))
        if normals is not None:
            write_exr(self.root / files.normal, {NORMAL_CHANNEL: normals.astype(np.float32)})

    def write_cameras(self, views: list[View]) -> None:
        write_json(self.cameras_path, {"convention": CAMERAS_CONVENTION, "views": [v.to_dict() for v in views]})
        write_json(self.transforms_path, nerfstudio_transforms(views))

    def write_mesh(self, asset) -> None:
        """The normalised ground-truth mesh (a :class:`gcdata.asset.GarmentAsset`) as ``mesh.glb``."""
        from ..exchange.gltf import write_glb

        write_glb(asset.parts, self.mesh_path)

    # -- reading -------------------------------------------------------------------------------------------------
    def views(self) -> list[View]:
        """The view records of ``cameras.json``, as written; a file path that leaves the asset folder (``..``, an
        absolute path, a symbolic link out of it) is refused, naming it (:func:`gcdata.paths.confine`)."""
        from ..paths import confine

        raw = check_fields(read_json(self.cameras_path), {"views": "list[object]"}, str(self.cameras_path))["views"]
        if not raw:
            raise LayoutError(f"{self.cameras_path}: no views")
        views = [View.from_dict(v, str(self.cameras_path)) for v in raw]
        for v in views:
            for kind, rel in (v.files.to_dict().items() if v.files is not None else ()):
                confine(self.root, rel, f"{self.cameras_path}: view {v.name!r} file {kind!r}")
        return views

    def view(self, name: str) -> View:
        for v in self.views():
            if v.name == name:
                return v
        raise LayoutError(f"{self.cameras_path}: no view named {name!r}")

    def check_files(self, views: list[View]) -> None:
        """LayoutError naming the first file a view's record lists that is missing."""
        for v in views:
            if v.files is None:
                raise LayoutError(f"{self.cameras_path}: view {v.name!r} lists no files")
            for rel in v.files.to_dict().values():
                if not (self.root / rel).is_file():
                    raise LayoutError(f"{self.root / rel}: file not found (view {v.name!r} of {self.cameras_path})")

    def read_rgba8(self, files: ViewFiles) -> np.ndarray:
        """(H,W,4) uint8: sRGB colour as stored and straight alpha."""
        a = read_png(self.root / files.rgb)
        if a.ndim != 3 or a.shape[2] != 4:
            raise LayoutError(f"{self.root / files.rgb}: expected an RGBA PNG, got shape {a.shape}")
        return a

    def read_rgba(self, files: ViewFiles) -> np.ndarray:
        """(H,W,4) float32 in [0,1]: sRGB colour as stored and straight alpha."""
        return self.read_rgba8(files).astype(np.float32) / 255.0

    def read_depth(self, files: ViewFiles) -> np.ndarray:
        return read_exr_channel(self.root / files.depth, DEPTH_CHANNEL)

    def read_mask(self, files: ViewFiles) -> np.ndarray:
        return read_png(self.root / files.mask) > 127

    def read_normals(self, files: ViewFiles) -> np.ndarray:
        return read_exr_channel(self.root / files.normal, NORMAL_CHANNEL)

    def load_mesh(self):
        """The ground-truth mesh in the normalised frame (a :class:`gcdata.asset.GarmentAsset`), from ``mesh.glb``,
        with the exact linear base colours ``meta.json`` records (glTF readers keep them as 8-bit)."""
        from ..exchange import load_asset

        meta = self.meta()
        if not self.mesh_path.is_file():
            raise LayoutError(f"{self.mesh_path}: file not found (rendered by a gcdata older than layout version "
                              f"{LAYOUT_VERSION}? re-render with --force)")
        try:
            asset = load_asset(self.mesh_path, self.asset_id)
        except AssetError as e:
            raise LayoutError(str(e)) from None
        parts = meta.get("parts", [])
        if len(parts) != len(asset.parts):
            raise LayoutError(f"{self.mesh_path}: {len(asset.parts)} parts, but {self.meta_path} lists {len(parts)}")
        for p, rec in zip(asset.parts, parts):
            if rec.get("faces") != len(p.faces):
                raise LayoutError(f"{self.mesh_path}: part {p.name!r} has {len(p.faces)} faces, {self.meta_path} "
                                  f"says {rec.get('faces')}")
            if rec.get("base_color_linear") is not None:
                p.material.base_color = np.asarray(rec["base_color_linear"], dtype=np.float64)
        return asset


def nerfstudio_transforms(views: list[View]) -> dict:
    """nerfstudio ``transforms.json``: shared intrinsics, per-frame camera-to-world in OpenGL axes."""
    k = views[0].camera.intrinsics
    frames = []
    for v in views:
        if v.camera.intrinsics != k:
            raise ValueError("nerfstudio transforms.json needs the same intrinsics for every view")
        frames.append({"file_path": v.files.rgb, "depth_file_path": nerfstudio_depth_file(v.files),
                       "mask_path": v.files.mask, "transform_matrix": opencv_to_opengl(v.camera.c2w).tolist(),
                       "name": v.name})
    # nerfstudio takes depth_unit_scale_factor from its dataparser config (default 1e-3), not from this file: it is
    # recorded here for readers that do, and equals that default
    return {"camera_model": "OPENCV", "fl_x": k.fx, "fl_y": k.fy, "cx": k.cx, "cy": k.cy, "w": k.width, "h": k.height,
            "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "depth_unit_scale_factor": NERFSTUDIO_DEPTH_SCALE,
            "depth_units": "depth_ns/*.npy: float32 z-depth / depth_unit_scale_factor (normalised units x 1000), "
                           "0 on background", "frames": frames}


class RenderDir:
    """The root of a rendered dataset."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    @property
    def index_path(self) -> Path:
        return self.root / "index.json"

    def asset(self, asset_id: str) -> AssetDir:
        return AssetDir(self.root / asset_id)

    def asset_dirs(self) -> list[AssetDir]:
        """Every asset folder with a ``meta.json`` (complete or not), sorted by id."""
        if not self.root.is_dir():
            return []
        return [AssetDir(p.parent) for p in sorted(self.root.glob("*/meta.json"))]

    def complete_assets(self) -> list[AssetDir]:
        return [a for a in self.asset_dirs() if a.is_complete()]

    def check(self) -> None:
        """LayoutError unless this looks like a rendered dataset (at least one asset folder with its marker)."""
        if not self.root.is_dir():
            raise LayoutError(f"{self.root}: no such folder")
        if not self.asset_dirs():
            raise LayoutError(f"{self.root}: not a rendered dataset (no ASSET/meta.json; run `gcdata render` first)")

    def build_index(self, failed: dict[str, dict] | None = None) -> dict:
        """The index, derived from the asset markers, plus ``failed`` ({id: {source, reason}}) of the current run."""
        assets = {}
        for a in self.complete_assets():
            m = a.meta()
            assets[a.asset_id] = {"source": m.get("source"), "status": "complete", "views": m.get("views", []),
                                  "warnings": m.get("warnings", []), "settings_fingerprint": m.get("settings_fingerprint")}
        for aid, f in (failed or {}).items():
            if aid not in assets:
                assets[aid] = {"source": f.get("source"), "status": "failed", "reason": f.get("reason")}
        return {"layout_version": LAYOUT_VERSION, "kind": "render", "assets": dict(sorted(assets.items()))}

    def write_index(self, index: dict) -> None:
        write_json(self.index_path, index)
