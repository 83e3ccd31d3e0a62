"""``precomputed --pred DIR``: score another system's saved outputs (InstantMesh, CRM, Hunyuan3D, Garment3DGen,
... run elsewhere) exactly as the built-in methods are scored.

Layout of ``DIR`` (the same names ``gceval run`` writes per asset, so a run's own results read back)::

    DIR/ASSET/points.ply        optional: the predicted point cloud (vertices; colours and normals used if there)
    DIR/ASSET/mesh.{ply,glb,obj}    optional: the predicted mesh (vertex colours or texture), rendered as is
    DIR/ASSET/nvs/eval6_NNN.png optional: the novel views at the protocol's cameras (RGBA or RGB), named as the
                                protocol names them (the default protocol: eval6_000 ... eval6_005)
    DIR/ASSET/nvs/cameras.json  or: novel views at the method's own cameras (Zero123++ and the like synthesize at
                                fixed poses of their own); the toolkit renders the ground truth there to score them

Everything is expected in the toolkit's normalised frame (``docs/conventions.md``: Y up, front +Z, the garment's
bounding box centred at the origin with largest extent 1), as the input view's camera implies; outputs in another
frame are refused with the hint to pass ``--align similarity`` or ``--frame FILE`` (:mod:`gceval.align`). At least a
point cloud or a mesh is needed; Chamfer uses the points when given, else the mesh. Without ``nvs/`` the novel views
are renders of the mesh; a partial ``nvs/`` is refused, naming what is missing.

What is read is confined to the folder: a file (or a symlink) that resolves outside it is refused by name, as
textures outside the input folder are. :class:`OutputFolder` is the one reader, also used by the ``command``
method for the outputs its subprocess wrote.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from gcdata.camera import OPENCV_TO_OPENGL, Camera, Intrinsics
from gcdata.errors import ConfigError, GcdataError
from gcdata.imageio import read_png

from ..config import MeshingOptions, MethodOptions, PrecomputedOptions
from . import Method, MethodInput, Reconstruction

MESH_NAMES = ("mesh.ply", "mesh.glb", "mesh.obj")
NVS_CAMERAS = "cameras.json"
MIN_POINTS = 4  # fewer cannot be scored (nor meshed, nor aligned)
MAX_OWN_VIEWS = 64


def _method_error(msg: str):
    from ..evaluate import MethodError

    return MethodError(msg)


def ply_face_count(path: Path) -> int | None:
    """The face count a PLY header declares (read without loading the file), or None if it declares none."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return None
    for line in head[:end].decode("ascii", "replace").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element" and parts[1] == "face" and parts[2].isdigit():
            return int(parts[2])
    return None


def read_output_image(p: Path, width: int, height: int) -> np.ndarray:
    """A method's novel view as (H, W, 4) float32 in [0, 1] (grey and RGB get alpha 1); refused when it is not a
    readable PNG of its camera's size."""
    from gcdata.errors import ImageReadError

    try:
        a = read_png(p).astype(np.float32) / 255.0
    except (ImageReadError, GcdataError, OSError, ValueError) as e:
        raise _method_error(str(e) if str(p) in str(e) else f"{p}: {e}") from None
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, -1)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.ones(a.shape[:2] + (1,), np.float32)], -1)
    if a.shape[:2] != (height, width):
        raise _method_error(f"{p}: {a.shape[1]}x{a.shape[0]} pixels, its camera is {width}x{height}")
    return a


@dataclass
class OwnView:
    name: str
    camera: Camera
    file: Path


class OutputFolder:
    """One asset's outputs in the precomputed layout, every file confined to ``root``."""

    def __init__(self, folder: Path, root: Path, max_faces: int, nvs_names: list[str] | None = None):
        from ..protocol import DEFAULT_PROTOCOL, PROTOCOLS

        self.folder, self.root, self.max_faces = Path(folder), Path(root).resolve(), int(max_faces)
        self.nvs_names = list(nvs_names or PROTOCOLS[DEFAULT_PROTOCOL].nvs.names)  # the protocol's novel views

    def _confined(self, path: Path) -> Path:
        resolved = path.resolve()
        if not resolved.is_relative_to(self.root):
            raise _method_error(f"{path}: resolves to {resolved}, outside {self.root}; refused (outputs are read "
                                "only from inside their folder)")
        return path

    def file(self, name: str) -> Path | None:
        p = self.folder / name
        if not (p.is_file() or p.is_symlink()):
            return None
        self._confined(p)
        if not p.is_file():
            raise _method_error(f"{p}: a broken symlink")
        return p

    def reconstruction(self) -> Reconstruction:
        from gcdata.exchange.ply import read_point_cloud_attributes

        d = self.folder
        points = colors = normals = None
        pp = self.file("points.ply")
        if pp is not None:
            try:
                attrs = read_point_cloud_attributes(pp)
            except GcdataError as e:
                raise _method_error(str(e)) from None
            xyz = np.asarray(attrs["xyz"], dtype=np.float64)
            if xyz.ndim != 2 or len(xyz) < MIN_POINTS:
                raise _method_error(f"{pp}: {len(xyz)} point{'s' if len(xyz) != 1 else ''}; at least {MIN_POINTS} "
                                    "are needed to score a point cloud")
            bad = int((~np.isfinite(xyz)).any(axis=1).sum())
            if bad:
                raise _method_error(f"{pp}: {bad} of {len(xyz)} points with NaN or infinite coordinates")
            points, colors, normals = xyz, attrs.get("rgb"), attrs.get("normal")
        mesh = next((p for p in (self.file(n) for n in MESH_NAMES) if p is not None), None)
        if mesh is not None:
            n = ply_face_count(mesh) if mesh.suffix == ".ply" else None
            if n is not None and n > self.max_faces:
                raise self.too_many_faces(mesh, n)
        if points is None and mesh is None:
            raise _method_error(f"{d}: neither points.ply nor {', '.join(MESH_NAMES)}")
        return Reconstruction(points=points, colors=colors, normals=normals, mesh_file=mesh,
                              info={"folder": str(d.resolve())})

    def too_many_faces(self, mesh: Path, n: int):
        return _method_error(f"{mesh}: {n:,} faces, more than the {self.max_faces:,} a prediction may have (key: "
                             "max_faces); decimate it first (e.g. pymeshlab's "
                             "meshing_decimation_quadric_edge_collapse)")

    # -- novel views -----------------------------------------------------------------------------------------------
    def nvs_kind(self) -> str | None:
        """'protocol' (all the protocol's novel views), 'own' (nvs/cameras.json) or None (no nvs/: the mesh is
        rendered).
        Anything in between is refused by name: never silently replaced by renders of the mesh."""
        nvs = self.folder / "nvs"
        if not (nvs.exists() or nvs.is_symlink()):
            return None
        self._confined(nvs)
        if self.file(f"nvs/{NVS_CAMERAS}") is not None:
            return "own"
        want = [f"{name}.png" for name in self.nvs_names]
        n = len(want)
        have = [w for w in want if self.file(f"nvs/{w}") is not None]
        if len(have) == n:
            return "protocol"
        missing = [w for w in want if w not in have]
        raise _method_error(f"{nvs}: {len(have)} of the {n} protocol views (missing {', '.join(missing)}); give all "
                            f"{n}, or {NVS_CAMERAS} with views at the method's own cameras, or no nvs/ folder (the "
                            "mesh is then rendered)")

    def protocol_views(self, cameras) -> list[np.ndarray]:
        # read where nvs_kind() is "protocol": every file is there
        return [read_output_image(cast(Path, self.file(f"nvs/{name}.png")), c.width, c.height)
                for name, c in zip(self.nvs_names, cameras)]

    def own_views(self) -> list[OwnView]:
        """The views of nvs/cameras.json: ``{"convention": "opencv"|"opengl", "views": [{"file": "v0.png",
        "c2w": 4x4, "intrinsics": {fx, fy, cx, cy, width, height}}, ...]}`` (c2w in the normalised world frame)."""
        p = cast(Path, self.file(f"nvs/{NVS_CAMERAS}"))  # nvs_kind() "own": it is there
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            raise _method_error(f"{p}: not JSON ({e})") from None
        conv = doc.get("convention", "opencv") if isinstance(doc, dict) else None
        views = doc.get("views") if isinstance(doc, dict) else None
        if conv not in ("opencv", "opengl") or not isinstance(views, list) or not (1 <= len(views) <= MAX_OWN_VIEWS):
            raise _method_error(f"{p}: expected {{\"convention\": \"opencv\" or \"opengl\", \"views\": [1 to "
                                f"{MAX_OWN_VIEWS} views]}}")
        out, names = [], set()
        for i, v in enumerate(views):
            where = f"{p}: views[{i}]"
            try:
                c2w = np.array(v["c2w"], dtype=np.float64)
                k = Intrinsics.from_dict(v["intrinsics"])
                file = str(v["file"])
            except (KeyError, TypeError, ValueError) as e:
                raise _method_error(f"{where}: needs file, c2w (4x4) and intrinsics {{fx, fy, cx, cy, width, "
                                    f"height}} ({type(e).__name__}: {e})") from None
            r = c2w[:3, :3] if c2w.shape == (4, 4) else None
            if r is None or not np.all(np.isfinite(c2w)) or not np.allclose(r.T @ r, np.eye(3), atol=1e-4) or \
                    np.linalg.det(r) <= 0 or not np.allclose(c2w[3], [0, 0, 0, 1]):
                raise _method_error(f"{where}: c2w must be a finite rigid 4x4 (orthonormal rotation, last row 0 0 0 1)")
            vals = [k.fx, k.fy, k.cx, k.cy]
            if not (all(np.isfinite(vals)) and k.fx > 0 and k.fy > 0 and 16 <= k.width <= 4096 and
                    16 <= k.height <= 4096):
                raise _method_error(f"{where}: intrinsics must be finite, focal lengths positive, 16..4096 pixels")
            if conv == "opengl":
                c2w = c2w @ OPENCV_TO_OPENGL
            name = Path(file).stem
            if name in names or "/" in file or "\\" in file:
                raise _method_error(f"{where}: file {file!r} must be a unique name inside nvs/")
            names.add(name)
            img = self.file(f"nvs/{file}")
            if img is None:
                raise _method_error(f"{self.folder / 'nvs' / file}: named by {p} but not there")
            out.append(OwnView(name, Camera(k, c2w), img))
        return out


class Precomputed(Method):
    """Another system's saved outputs, read from --pred DIR (points, mesh, novel views per asset)."""

    reads_outputs = True  # outputs made elsewhere: their frame is checked (or aligned) before scoring
    option_sections = (PrecomputedOptions, MeshingOptions)  # meshing: for outputs that are points only

    def __init__(self, options: MethodOptions | None = None):
        super().__init__(options or MethodOptions())
        if not self.options.pred:
            raise ConfigError("method 'precomputed' needs --pred DIR (key: options.pred)")
        self.root = Path(self.options.pred)
        if not self.root.is_dir():
            raise ConfigError(f"{self.root}: no such folder (key: options.pred)")

    @classmethod
    def variant_name(cls, o, d) -> list[str]:
        return [Path(o.pred).name] if o.pred else []

    def describe(self) -> dict:
        return {"pred": str(self.root.resolve())}

    def outputs(self, inp: MethodInput) -> OutputFolder:
        d = self.root / inp.asset_id
        if not d.is_dir():
            raise _method_error(f"{d}: no outputs for asset {inp.asset_id!r} in {self.root}")
        out = OutputFolder(d, self.root, self.options.max_faces, inp.protocol_or_default().nvs.names)
        out._confined(d)
        return out

    def reconstruct(self, inp: MethodInput) -> Reconstruction:
        return self.outputs(inp).reconstruction()

    def can_synthesize(self, inp: MethodInput) -> bool:
        return self.outputs(inp).nvs_kind() == "protocol"

    def own_views(self, inp: MethodInput) -> list[OwnView] | None:
        """Novel views at the method's own cameras (nvs/cameras.json), or None."""
        o = self.outputs(inp)
        return o.own_views() if o.nvs_kind() == "own" else None

    def synthesize(self, inp: MethodInput, cameras) -> list[np.ndarray]:
        return self.outputs(inp).protocol_views(cameras)
