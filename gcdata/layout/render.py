"""The on-disk layout of a rendered dataset (``gcdata render``): where every file lives, how it is written and
read back.

::

    OUT/
      index.json                 derived: every complete asset (from its meta.json) and this run's failures;
                                 rebuilt by every run, never the only record of anything
      ASSET/
        rgb/VIEW.png             layer rgb: 8-bit sRGB, straight alpha = pixel coverage
        rgb_linear/VIEW.exr      optional (write_linear_exr): linear RGB premultiplied + A (channels R,G,B,A)
        depth/VIEW.exr           layer depth: float32 z-depth (channel Z), 0.0 on background
        depth_ns/VIEW.npy        layer depth_ns: the same z-depth for nerfstudio, float32 in thousandths of a
                                 normalised unit (depth x 1000): nerfstudio's default depth_unit_scale_factor 1e-3
                                 gives back normalised units (float32 rounding only: relative error < 1e-7)
        mask/VIEW.png            layer mask: 8-bit, 255 where the pixel-centre ray hits the garment
        normal/VIEW.exr          layer normals: float32 world-space unit normals facing the camera (channels
                                 normal.R/G/B = x/y/z)
        parts/VIEW.png           layer parts (not default): 16-bit, 0 = background, k = part k-1 (meta.json
                                 layers.parts names each value: component and material)
        albedo/VIEW.png          layer albedo (not default): 8-bit sRGB unlit surface colour, straight alpha
        cameras.json             per view: the view record (gcdata.views.View): angles, seed, K, c2w/w2c, files
        transforms.json          nerfstudio: fl_x, fl_y, cx, cy, w, h, depth_unit_scale_factor (1e-3),
                                 frames[file_path, depth_file_path (depth_ns/VIEW.npy), mask_path,
                                 transform_matrix (camera-to-world, OpenGL axes)]
        mesh.glb                 the ground-truth mesh in the normalised frame, as rendered (one mesh and material
                                 per part, textures embedded): what later stages score against
        meta.json                written last: source (path relative to the input root, sha256, licence), normalisation, random rotation,
                                 seeds, settings, versions, timings, status; a non-default layer set adds
                                 layers (per layer its files and format; the part index table)

A folder is self-contained: moving or copying it loses nothing, no later stage opens the source asset again.
Which images a view has is :data:`LAYERS`' business (``gcdata render --layers``): one entry per layer names its
folder, file suffix, writer and reader; a view's ``files`` record in ``cameras.json`` lists the layers it holds.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Literal, cast, get_args

import numpy as np

from ..camera import opencv_to_opengl
from ..errors import AssetError, LayoutError
from ..imageio import (linear_to_srgb, read_exr, read_exr_channel, read_png, read_png16, to_uint8, write_exr, write_npy,
                       write_png, write_png16)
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


def encode_rgba(rgba_linear_premult: np.ndarray) -> np.ndarray:
    """Linear premultiplied RGBA float -> the stored 8-bit sRGB with straight alpha (colour 0 where alpha is 0)."""
    alpha = np.clip(rgba_linear_premult[..., 3], 0.0, 1.0)
    if not np.isfinite(alpha).all():
        to_uint8(alpha)  # raises, naming the count
    out = np.zeros(alpha.shape + (4,), np.uint8)
    # the sRGB curve and the rounding only where there is something (elsewhere both give 0): the garment covers a
    # small part of the frame; its pixels found once, by index
    fg = np.flatnonzero(alpha > 0)
    a = alpha.reshape(-1)[fg]
    rgb = np.asarray(rgba_linear_premult).reshape(-1, rgba_linear_premult.shape[-1])[fg, :3]
    flat = out.reshape(-1, 4)
    flat[fg, :3] = to_uint8(linear_to_srgb(rgb / a[:, None]))
    flat[fg, 3] = to_uint8(a)
    return out


def _read_rgba8(path: Path) -> np.ndarray:
    a = read_png(path)
    if a.ndim != 3 or a.shape[2] != 4:
        raise LayoutError(f"{path}: expected an RGBA PNG, got shape {a.shape}")
    return a.astype(np.float32) / 255.0


def _write_parts(path: Path, part: np.ndarray) -> None:
    write_png16(path, np.asarray(part, dtype=np.int32) + 1)  # -1 (background) -> 0


def _write_linear(path: Path, rgba: np.ndarray) -> None:
    write_exr(path, {"R": rgba[..., 0], "G": rgba[..., 1], "B": rgba[..., 2], "A": rgba[..., 3]})


@dataclass(frozen=True)
class Layer:
    """One kind of per-view image of a render: what the producer hands its writer, where the file goes and how it is
    read back. ``key`` names it in a view's ``files`` record (``cameras.json``)."""

    name: str  # as `gcdata render --layers` spells it
    key: str
    folder: str
    suffix: str
    write: Callable[[Path, np.ndarray], None]
    read: Callable[[Path], np.ndarray]
    stored: str  # the file format, for docs and meta.json

    def path(self, view: str) -> str:
        """The file of view ``view``, relative to the asset folder."""
        return f"{self.folder}/{view}{self.suffix}"


#: Every layer a render folder can hold, in the order they are documented. Arrays handed to the writers (and
#: returned by the readers): rgb / albedo / rgb_linear (H,W,4) float32 RGBA (written: linear premultiplied; read:
#: the stored values, sRGB straight alpha for PNGs), depth (H,W) float32 z-depth with 0 on background, mask (H,W)
#: bool, normals (H,W,3) float32, parts (H,W) int part index with -1 on background.
LAYERS: dict[str, Layer] = {layer.name: layer for layer in (
    Layer("rgb", "rgb", "rgb", ".png", lambda p, a: write_png(p, encode_rgba(a)), _read_rgba8,
          "8-bit sRGB PNG, straight alpha = pixel coverage"),
    Layer("depth", "depth", "depth", ".exr",
          lambda p, a: write_exr(p, {DEPTH_CHANNEL: np.asarray(a, dtype=np.float32)}),
          lambda p: read_exr_channel(p, DEPTH_CHANNEL), "float32 EXR, channel Z: z-depth, 0.0 on background"),
    Layer("depth_ns", "depth_ns", "depth_ns", ".npy",
          lambda p, a: write_npy(p, np.asarray(a, dtype=np.float32) / np.float32(NERFSTUDIO_DEPTH_SCALE)),
          lambda p: np.load(p).astype(np.float32) * np.float32(NERFSTUDIO_DEPTH_SCALE),
          "float32 .npy: z-depth x 1000, 0 on background (nerfstudio's depth_file_path; its default "
          "depth_unit_scale_factor 1e-3 gives normalised units)"),
    Layer("mask", "mask", "mask", ".png", lambda p, a: write_png(p, np.asarray(a, bool) * np.uint8(255)),
          lambda p: read_png(p) > 127, "8-bit PNG, 255 where the pixel-centre ray hits the garment"),
    Layer("normals", "normal", "normal", ".exr",
          lambda p, a: write_exr(p, {NORMAL_CHANNEL: np.asarray(a, dtype=np.float32)}),
          lambda p: read_exr_channel(p, NORMAL_CHANNEL),
          "float32 EXR, channels normal.R/G/B: world-space unit normals facing the camera, 0 on background"),
    Layer("parts", "parts", "parts", ".png", _write_parts, lambda p: read_png16(p).astype(np.int32) - 1,
          "16-bit PNG: 0 = background, k = part k-1 (meta.json layers.parts.values)"),
    Layer("albedo", "albedo", "albedo", ".png", lambda p, a: write_png(p, encode_rgba(a)), _read_rgba8,
          "8-bit sRGB PNG of the unlit surface colour, straight alpha = coverage of its sub-pixel rays"),
    Layer("rgb_linear", "rgb_linear", "rgb_linear", ".exr", _write_linear, lambda p: read_exr(p)["RGBA"],
          "float32 EXR, channels R,G,B,A: linear RGB premultiplied by alpha (write_linear_exr)"),
)}
#: what `gcdata render --layers` may name (rgb_linear is switched on by write_linear_exr)
LayerName = Literal["rgb", "depth", "depth_ns", "mask", "normals", "parts", "albedo"]
LAYER_NAMES: tuple[str, ...] = get_args(LayerName)
#: the default set: what every render held before layers could be chosen, plus the nerfstudio depth
DEFAULT_LAYERS = ("rgb", "depth", "depth_ns", "mask", "normals")
BY_KEY = {layer.key: layer for layer in LAYERS.values()}


def canonical_layers(names: Iterable[str]) -> tuple[str, ...]:
    """``names`` in the order of :data:`LAYERS`, each once."""
    wanted = set(names)
    return tuple(n for n in LAYERS if n in wanted)


def view_files(name: str, layers: Iterable[str] = DEFAULT_LAYERS) -> ViewFiles:
    """Where the files of view ``name`` go, relative to the asset folder: one per layer of ``layers``."""
    return ViewFiles({LAYERS[n].key: LAYERS[n].path(name) for n in canonical_layers(layers)})


def layers_of(files: ViewFiles | None) -> tuple[str, ...]:
    """The layers a view's files record holds (names as `--layers` spells them)."""
    return canonical_layers(BY_KEY[k].name for k in (files or {}) if k in BY_KEY)


class AssetDir(AssetFolder):
    """Reads and writes one asset's folder of a rendered dataset."""

    ENTRIES = ("meta.json", "cameras.json", "transforms.json", MESH_FILE, *(layer.folder for layer in LAYERS.values()))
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
    def write_layers(self, files: ViewFiles, images: dict[str, np.ndarray]) -> None:
        """One view's files: each layer's image (``{layer name: array}``, see :data:`LAYERS`) to its path in
        ``files``."""
        for name, image in images.items():
            layer = LAYERS[name]
            layer.write(self.root / files[layer.key], image)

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

    def check_files(self, views: list[View], layers: Iterable[str] | None = None, needed_by: str | None = None) -> None:
        """LayoutError naming the first missing file a view's record lists, or (``layers``) the first of those layers a
        view was not rendered with, and what needs it (``needed_by``)."""
        for v in views:
            if v.files is None:
                raise LayoutError(f"{self.cameras_path}: view {v.name!r} lists no files")
            for name in layers or ():
                if LAYERS[name].key not in v.files:
                    raise LayoutError(self._no_layer(v.name, v.files, name, needed_by))
            for rel in v.files.to_dict().values():
                if not (self.root / rel).is_file():
                    raise LayoutError(f"{self.root / rel}: file not found (view {v.name!r} of {self.cameras_path})")

    def _no_layer(self, view: str | None, files: ViewFiles, name: str, needed_by: str | None) -> str:
        has = ", ".join(layers_of(files)) or "none"
        which = f"view {view!r}" if view else "a view"
        need = f", which {needed_by} needs" if needed_by else ""
        fix = ",".join(canonical_layers((*layers_of(files), name)))
        return (f"{self.cameras_path}: {which} has no {name!r} layer{need} (rendered layers: {has}); render with "
                f"`gcdata render --layers {fix}`")

    def read_layer(self, name: str, files: ViewFiles) -> np.ndarray:
        """The image of layer ``name`` (see :data:`LAYERS` for the array each gives) of a view with ``files``;
        LayoutError naming the layer if the view has none."""
        layer = LAYERS[name]
        rel = files.get(layer.key)
        if rel is None:
            raise LayoutError(self._no_layer(None, files, name, None))
        return layer.read(self.root / rel)

    def read_rgba8(self, files: ViewFiles) -> np.ndarray:
        """(H,W,4) uint8: sRGB colour as stored and straight alpha (what scoring decodes both sides from)."""
        if files.get("rgb") is None:
            raise LayoutError(self._no_layer(None, files, "rgb", None))
        a = read_png(self.root / files.rgb)
        if a.ndim != 3 or a.shape[2] != 4:
            raise LayoutError(f"{self.root / files.rgb}: expected an RGBA PNG, got shape {a.shape}")
        return a

    def read_rgba(self, files: ViewFiles) -> np.ndarray:
        """(H,W,4) float in [0,1]: sRGB colour as stored and straight alpha."""
        return self.read_layer("rgb", files)

    def read_depth(self, files: ViewFiles) -> np.ndarray:
        return self.read_layer("depth", files)

    def read_mask(self, files: ViewFiles) -> np.ndarray:
        return self.read_layer("mask", files)

    def read_normals(self, files: ViewFiles) -> np.ndarray:
        return self.read_layer("normals", files)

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
        vf = cast(ViewFiles, v.files)  # rendered views
        depth = vf.get("depth_ns") or vf.get("depth")  # nerfstudio reads .npy (or 16-bit PNG), not EXR
        frame = {"file_path": vf.get("rgb"), "depth_file_path": depth, "mask_path": vf.get("mask")}
        frames.append({**{k: p for k, p in frame.items() if p is not None},
                       "transform_matrix": opencv_to_opengl(v.camera.c2w).tolist(), "name": v.name})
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
