"""Mitsuba 3 ground-truth renderer: RGB with alpha from coverage, plus exact per-pixel depth, mask, normals and part
index, and the unlit albedo -- the producers of a render's layers (:data:`LAYER_SOURCES`).

* RGB: Mitsuba path tracing (``direct`` integrator by default) of a two-sided diffuse garment under an environment
  fixed in the world frame (:mod:`gcdata.render.lighting`: the sky preset, a uniform white one, or a user's map) that
  the camera does not see (so background is transparent, alpha = pixel coverage), box pixel filter, ``spp`` samples
  per pixel drawn by the ``sampler`` (:data:`SAMPLERS`; default ``multijitter``: stratified, so a view is as clean at
  16 spp as with independent samples at about 64 -- ``benchmarks/render_speed.py``). Output is *linear* RGB
  premultiplied by alpha.
* Geometry: one primary ray through each pixel centre (:meth:`gcdata.camera.Camera.rays`), intersected with the same
  Mitsuba scene -- never the filtered multi-sample average, which mixes depths at silhouettes. Depth is **z-depth**
  (planar), 0 on background; normals are world-space geometric normals flipped to face the camera.
* Albedo ("unlit"): the surface colour itself -- texture, vertex colour or material colour, no lighting -- averaged
  over a fixed ``n x n`` grid of rays per pixel (a box filter like the RGB pass, with alpha = coverage). This is how
  reconstructed meshes are shown: their vertex colours already carry the ground truth's shading.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal, cast, get_args

import numpy as np

from ..asset import GarmentAsset, MeshPart
from ..camera import Camera
from ..imageio import srgb_to_linear
from ..layout.render import DEFAULT_LAYERS
from .lighting import Lighting, emitter

# Mitsuba's camera frame is x left, y up, z forward; OpenCV's is x right, y down, z forward.
OPENCV_TO_MITSUBA = np.diag([-1.0, -1.0, 1.0, 1.0])


#: The pass of :class:`SceneRenderer` that produces each layer (:data:`gcdata.layout.render.LAYERS`) and the output
#: of that pass it is: the geometry pass is one ray cast per pixel centre giving depth, mask, normals and the part
#: index together; a pass no asked-for layer needs is not run.
LAYER_SOURCES = {"rgb": ("rgb", "rgba"), "rgb_linear": ("rgb", "rgba"), "depth": ("geometry", "depth"),
                 "depth_ns": ("geometry", "depth"),
                 "mask": ("geometry", "mask"), "normals": ("geometry", "normals"), "parts": ("geometry", "part"),
                 "albedo": ("albedo", "albedo")}
#: sub-pixel rays per axis of the albedo layer's pass (a box filter over the pixel, as the RGB pass's)
ALBEDO_LAYER_SAMPLES = 4


@dataclass
class ViewRender:
    """The layers of one view, as produced: ``{layer name: array}`` (arrays as :data:`gcdata.layout.render.LAYERS`
    takes them: rgb/rgb_linear/albedo (H,W,4) float32 linear premultiplied RGBA, depth (H,W) float32 z-depth 0 on
    background, mask (H,W) bool, normals (H,W,3) float32, parts (H,W) int16 part index -1 on background), and the
    seconds each pass took ({'rgb': s, 'geometry': s, 'albedo': s})."""

    layers: dict[str, np.ndarray]
    seconds: dict[str, float]

    @property
    def rgba(self) -> np.ndarray:
        return self.layers["rgb"]

    @property
    def depth(self) -> np.ndarray:
        return self.layers["depth"]

    @property
    def mask(self) -> np.ndarray:
        return self.layers["mask"]

    @property
    def normals(self) -> np.ndarray:
        return self.layers["normals"]

    def foreground(self) -> np.ndarray:
        """(H,W) bool: pixels that show the garment, from whichever layer was produced (mask, else coverage)."""
        for name, fg in (("mask", lambda a: a), ("parts", lambda a: a >= 0), ("depth", lambda a: a > 0),
                         ("rgb", lambda a: a[..., 3] > 0), ("albedo", lambda a: a[..., 3] > 0),
                         ("rgb_linear", lambda a: a[..., 3] > 0)):
            if name in self.layers:
                return fg(self.layers[name])
        raise ValueError("a view rendered with no layers")


# Mitsuba's sample generators; all are deterministic given the seed. Some take only certain counts (stratified and
# ldsampler: squares of powers of two, orthogonal: squares of primes, multijitter: a w x h grid) and round the rest up:
# :func:`effective_spp` says what a count becomes, and that is what is rendered and recorded.
SamplerName = Literal["independent", "stratified", "multijitter", "orthogonal", "ldsampler"]
SAMPLERS: tuple[str, ...] = get_args(SamplerName)


def effective_spp(sampler: str, spp: int) -> int:
    """The samples per pixel Mitsuba's ``sampler`` takes when asked for ``spp`` (needs a variant set)."""
    import mitsuba as mi

    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}; use one of {', '.join(SAMPLERS)}")
    logger = mi.logger()  # type: ignore[operator]  # Mitsuba's stubs type mi.logger as object
    old = logger.log_level()
    logger.set_log_level(mi.LogLevel.Error)  # the rounding warning: the caller records the count instead
    try:
        return int(mi.load_dict({"type": sampler, "sample_count": int(spp)}).sample_count())
    finally:
        logger.set_log_level(old)


@dataclass(frozen=True)
class RenderSettings:
    spp: int = 16
    sampler: str = "multijitter"
    integrator: str = "direct"  # 'direct' or 'path'
    max_depth: int = 3  # for 'path'
    env_radiance: float = 1.0   # used when no lighting is given: the uniform environment
    lighting: Lighting | None = None
    rays_in_box: bool = False  # the RGB pass casts rays only through :meth:`SceneRenderer.pixel_box`'s pixels


def settings_of_render(meta: dict, spp: int | None = None, where: str = "meta.json") -> RenderSettings:
    """The :class:`RenderSettings` a render folder's ``meta.json`` (named ``where`` in errors) records, so another
    scene (the oracle's, an edit's G') renders as the ground truth did; ``spp`` overrides its count. Renders from
    before the sampler and the lighting were recorded used independent samples and the uniform environment."""
    rec = meta.get("settings", {})
    if not isinstance(rec.get("rays_in_box", False), bool):  # bool("false") would read as on
        from ..errors import LayoutError

        raise LayoutError(f"{where}: settings.rays_in_box must be true or false, got {rec['rays_in_box']!r}")
    return RenderSettings(spp=int(spp or rec.get("spp", RenderSettings.spp)),
                          sampler=rec.get("sampler", "independent"),
                          integrator=rec.get("integrator", RenderSettings.integrator),
                          max_depth=int(rec.get("max_depth", RenderSettings.max_depth)),
                          env_radiance=float(rec.get("env_radiance", RenderSettings.env_radiance)),
                          lighting=Lighting.from_record(meta.get("lighting")),
                          rays_in_box=bool(rec.get("rays_in_box", False)))


class SceneRenderer:
    """One Mitsuba scene per (normalised) asset; render any number of views of it."""

    def __init__(self, asset: GarmentAsset, settings: RenderSettings = RenderSettings()):
        import mitsuba as mi

        from .variant import require_backend

        require_backend()  # the process's kernel cache and variant were set up (gcdata.render.variant.setup_backend)

        self.mi = mi
        self.settings = settings
        self.asset = asset
        scene: dict[str, Any] = {"type": "scene"}
        for i, part in enumerate(asset.parts):
            scene[f"part_{i:03d}"] = self._mesh(part, f"part_{i:03d}")
        light = settings.lighting or Lighting("uniform", settings.env_radiance)
        scene["env"] = emitter(light)
        if settings.integrator == "direct" and light.kind in ("uniform", "sky"):
            # Under a uniform environment, cosine-weighted BSDF sampling alone is the ideal importance sampler for
            # a diffuse surface (zero variance where unoccluded), and costs one ray fewer per sample than MIS; the
            # sky is smooth (no radiance peak), so it stays a good one there (benchmarks/lighting_sweep.py: MIS
            # gains 1.5 dB at 1.6-4x the time per view).
            scene["integrator"] = {"type": "direct", "hide_emitters": True, "emitter_samples": 0, "bsdf_samples": 1}
        elif settings.integrator == "direct":
            # a user's map may hold a sun: one emitter sample (the map's importance sampling) and one BSDF sample, MIS
            scene["integrator"] = {"type": "direct", "hide_emitters": True, "emitter_samples": 1, "bsdf_samples": 1}
        elif settings.integrator == "path":
            scene["integrator"] = {"type": "path", "max_depth": int(settings.max_depth), "hide_emitters": True}
        else:
            raise ValueError(f"unknown integrator {settings.integrator!r}; use 'direct' or 'path'")
        self.scene = mi.load_dict(scene)
        self._spp_cache: dict[int, int] = {}
        verts = [np.asarray(p.vertices, np.float32) for p in asset.parts if len(p.vertices)]
        self._bounds = (np.min([v.min(axis=0) for v in verts], axis=0).astype(np.float64),
                        np.max([v.max(axis=0) for v in verts], axis=0).astype(np.float64)) if verts else None
        # shape -> part index (scene.shapes() order is not guaranteed to be insertion order)
        self._shape_part = {s.id(): int(s.id().split("_")[1]) for s in self.scene.shapes()}

    # -- scene ---------------------------------------------------------------------------------------------------
    def _reflectance(self, part: MeshPart) -> dict:
        mi = self.mi
        mat = part.material
        if mat.texture is not None and part.uv is not None:
            tex = mat.texture
            if np.allclose(mat.base_color, 1.0):
                bitmap = mi.Bitmap(np.array(tex, dtype=np.uint8, order="C"))  # uint8: sRGB-encoded, linearised by Mitsuba
                bitmap.set_srgb_gamma(True)
                return {"type": "bitmap", "bitmap": bitmap, "filter_type": "bilinear", "wrap_mode": "repeat"}
            lin = srgb_to_linear(tex.astype(np.float32) / 255.0) * mat.base_color[None, None, :]
            return {"type": "bitmap", "bitmap": mi.Bitmap(np.array(lin, dtype=np.float32, order="C")), "raw": True,
                    "filter_type": "bilinear", "wrap_mode": "repeat"}
        if part.vertex_colors is not None:
            return {"type": "mesh_attribute", "name": "vertex_color"}
        return {"type": "rgb", "value": np.clip(mat.base_color, 0.0, 1.0).tolist()}

    def _mesh(self, part: MeshPart, name: str):
        mi = self.mi
        bsdf = mi.load_dict({"type": "twosided", "material": {"type": "diffuse", "reflectance": self._reflectance(part)}})
        props = mi.Properties()
        props["bsdf"] = bsdf
        has_uv = part.uv is not None
        mesh = mi.Mesh(name, len(part.vertices), len(part.faces), props=props, has_vertex_texcoords=has_uv)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(part.vertices.astype(np.float32).ravel())
        params["faces"] = mi.UInt32(part.faces.astype(np.uint32).ravel())
        if has_uv:
            # Mitsuba's bitmap lookup has v = 0 at the top row; our UVs are OBJ-style (v up).
            part_uv = cast(np.ndarray, part.uv)  # has_uv
            uv = np.stack([part_uv[:, 0], 1.0 - part_uv[:, 1]], axis=1)
            params["vertex_texcoords"] = mi.Float(uv.astype(np.float32).ravel())
        if part.vertex_colors is not None:
            lin = srgb_to_linear(part.vertex_colors).astype(np.float32)
            mesh.add_attribute("vertex_color", 3, mi.Float(lin.ravel()))
        params.update()
        return mesh

    def effective_spp(self, spp: int | None = None) -> int:
        """Samples per pixel actually rendered when ``spp`` (default: the settings') is asked for."""
        spp = int(spp or self.settings.spp)
        if spp not in self._spp_cache:
            self._spp_cache[spp] = effective_spp(self.settings.sampler, spp)
        return self._spp_cache[spp]

    def sensor(self, camera: Camera, spp: int):
        mi = self.mi
        spp = self.effective_spp(spp)
        to_world = mi.ScalarTransform4f(camera.c2w @ OPENCV_TO_MITSUBA)
        k = camera.intrinsics
        return mi.load_dict({
            "type": "perspective",
            "fov": k.fov_x_deg,
            "fov_axis": "x",
            # Mitsuba shifts the image by minus its offset (a fraction of the film): a principal point right of
            # the centre (cx > w/2) is a negative offset. (tests/test_render.py checks the RGB pass against the
            # geometry pass's own rays at off-centre principal points.)
            "principal_point_offset_x": (k.width / 2.0 - k.cx) / k.width,
            "principal_point_offset_y": (k.height / 2.0 - k.cy) / k.height,
            "near_clip": 1e-3,
            "far_clip": 1e4,
            "to_world": to_world,
            "film": {"type": "hdrfilm", "width": k.width, "height": k.height, "pixel_format": "rgba",
                     "rfilter": {"type": "box"}, "sample_border": False},
            "sampler": {"type": self.settings.sampler, "sample_count": spp},
        })

    # -- passes --------------------------------------------------------------------------------------------------
    def render_rgba(self, camera: Camera, seed: int, spp: int | None = None) -> np.ndarray:
        """Linear premultiplied RGBA (H,W,4) float32 with alpha = coverage (``rays_in_box``: see
        :meth:`_render_rgba_in_box`)."""
        mi = self.mi
        spp = self.effective_spp(spp)
        if self.settings.rays_in_box:
            return self._render_rgba_in_box(camera, int(seed) & 0xFFFFFFFF, spp)
        img = mi.render(self.scene, sensor=self.sensor(camera, spp), spp=spp, seed=int(seed) & 0xFFFFFFFF)
        return np.array(img, dtype=np.float32).reshape(camera.height, camera.width, 4)

    def _render_rgba_in_box(self, camera: Camera, seed: int, spp: int) -> np.ndarray:
        """The RGB pass with rays only through the pixels of :meth:`pixel_box` (every integrator here hides the
        emitters, so a ray that misses the garment gives exactly 0: the pixels outside are 0 either way).

        Written by hand rather than through ``mi.render`` with a cropped film because Mitsuba bakes a film's crop
        window into the traced kernel: every new box compiled a kernel (~0.25 s). Here the box and the camera are
        opaque values (one kernel for every view, as :meth:`render_albedo`), the samples laid out as ``mi.render``
        lays them (pixel-major, ``spp`` per pixel in one wavefront, the sampler told so), each pixel the mean of its
        samples (a box filter, no border samples). The same image in expectation and the same noise level, but
        another draw of the noise than a whole-frame render of the same seed."""
        return self._frame_from_box(camera, lambda box: self._box_rgba(camera, box, seed, spp))

    def _box_rgba(self, camera: Camera, box: tuple[int, int, int, int], seed: int, spp: int) -> np.ndarray:
        """The (bh,bw,4) pixels of ``box`` for :meth:`_render_rgba_in_box`."""
        mi = self.mi
        import drjit as dr

        x0, y0, x1, y1 = box
        bw, bh = x1 - x0, y1 - y0
        n = bw * bh * spp
        if getattr(self, "_box_sampler_spp", None) != spp:
            self._box_sampler = mi.load_dict({"type": self.settings.sampler, "sample_count": spp})
            self._box_sampler_spp = spp
        sampler = self._box_sampler.clone()
        sampler.set_samples_per_wavefront(spp)
        sampler.seed(dr.opaque(mi.UInt32, seed), n)
        ray_at = self._box_rays(camera, box, dr.arange(mi.UInt32, n) // dr.opaque(mi.UInt32, spp))
        jitter = sampler.next_2d()  # the first dimension, as mi.render draws the film position
        ray = mi.RayDifferential3f(ray_at(jitter.x, jitter.y))
        spec, valid, _ = self.scene.integrator().sample(self.scene, sampler, ray)
        rgb, alpha = mi.Color3f(spec), dr.select(valid, 1.0, 0.0)
        dr.eval(rgb, alpha)  # the samples in one kernel; then each pixel's summed on the Dr.Jit side, in order
        # ("evaluated": one sequential sum per pixel, so the same bytes every run) and divided by their count
        sums = [dr.block_sum(c, spp, mode="evaluated") for c in (rgb.x, rgb.y, rgb.z, alpha)]
        dr.eval(*sums)
        pixels = np.stack([np.array(c, dtype=np.float32) for c in sums], -1) / np.float32(spp)
        return pixels.reshape(bh, bw, 4)

    def _frame_from_box(self, camera: Camera, pixels) -> np.ndarray:
        """The (H,W,4) float32 frame: zeros, with ``pixels(box)`` -- the (bh,bw,4) values of :meth:`pixel_box`'s box --
        placed in it; all zeros when no ray can hit the asset. The passes that cast rays only through the box."""
        out = np.zeros((camera.height, camera.width, 4), np.float32)
        box = self.pixel_box(camera)
        if box is not None:
            x0, y0, x1, y1 = box
            out[y0:y1, x0:x1] = pixels(box)
        return out

    def _camera_space_directions(self, camera: Camera):
        """Unit camera-space directions through every pixel centre, as a Dr.Jit array (cached per intrinsics)."""
        mi = self.mi
        key = camera.intrinsics
        if getattr(self, "_dir_key", None) != key:
            d = camera.camera_directions(camera.pixel_centers()).reshape(-1, 3)
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            self._dir_cam = mi.Vector3f(*[mi.Float(np.ascontiguousarray(d[:, i], dtype=np.float32)) for i in range(3)])
            self._dir_key = key
        return self._dir_cam

    def _centre_rays(self, camera: Camera):
        """(camera-space unit directions, world origin, world directions) of the pixel-centre rays, on Dr.Jit."""
        mi = self.mi
        d_cam = self._camera_space_directions(camera)
        rot = mi.Matrix3f(camera.c2w[:3, :3].astype(np.float32))
        return d_cam, mi.Point3f(*[float(x) for x in camera.center]), rot @ d_cam

    def _part_index(self, si, valid):
        """Index of the mesh part each valid hit is on, -1 elsewhere (Dr.Jit Int32)."""
        mi = self.mi
        import drjit as dr

        part = dr.full(mi.Int32, -1, dr.width(valid))
        for s in self.scene.shapes():
            part = dr.select(valid & (si.shape == mi.ShapePtr(s)), self._shape_part[s.id()], part)
        return part

    def face_hits(self, camera: Camera, layers: int = 1, min_step: float = 1e-5):
        """The first ``layers`` surfaces each pixel-centre ray crosses: (face index in :meth:`GarmentAsset.merged`
        order (L,H,W) int64, -1 for none; distance along the ray (L,H,W) float32, 0 for none). A later layer is the
        next hit beyond the previous one (the ray restarted ``min_step`` past it), so the cloth behind a surface is
        found too."""
        mi = self.mi
        import drjit as dr

        _, o, d = self._centre_rays(camera)
        offsets = np.cumsum([0] + [len(p.faces) for p in self.asset.parts])
        h, w = camera.height, camera.width
        faces = np.full((layers, h * w), -1, np.int64)
        dist = np.zeros((layers, h * w), np.float32)
        travelled = dr.zeros(mi.Float, h * w)
        alive = dr.full(mi.Bool, True, h * w)
        for layer in range(layers):
            si = self.scene.ray_intersect(mi.Ray3f(o + d * travelled, d), ray_flags=mi.RayFlags.Minimal, coherent=True)
            valid = si.is_valid() & alive
            part = self._part_index(si, valid)
            t = dr.select(valid, travelled + si.t, 0.0)
            dr.eval(part, t, si.prim_index)
            part_np = np.array(part, dtype=np.int64)
            hit = part_np >= 0
            faces[layer, hit] = offsets[part_np[hit]] + np.array(si.prim_index, dtype=np.int64)[hit]
            dist[layer] = np.array(t, dtype=np.float32)
            alive = valid
            travelled = dr.select(valid, t + min_step, travelled)
        return faces.reshape(layers, h, w), dist.reshape(layers, h, w)

    def render_geometry(self, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact per-pixel-centre z-depth, mask, camera-facing normals and part index.

        The rays are :meth:`Camera.rays` (pixel centres), built on the Dr.Jit side to keep the pass cheap."""
        mi = self.mi
        import drjit as dr

        d_cam, o, d = self._centre_rays(camera)
        si = self.scene.ray_intersect(mi.Ray3f(o, d), ray_flags=mi.RayFlags.Minimal, coherent=True)
        valid = si.is_valid()
        z = dr.select(valid, si.t * d_cam.z, 0.0)  # ray distance * cos(angle to the optical axis) = z-depth
        n = dr.select(dr.dot(si.n, d) > 0, -si.n, si.n)
        n = dr.select(valid, n, mi.Vector3f(0.0))
        part = self._part_index(si, valid)
        dr.eval(z, n, part)
        h, w = camera.height, camera.width
        depth = np.array(z, dtype=np.float32).reshape(h, w)
        normals = np.array(dr.ravel(n), dtype=np.float32).reshape(h, w, 3)
        part_np = np.array(part, dtype=np.int16).reshape(h, w)
        return depth, part_np >= 0, normals, part_np

    def pixel_box(self, camera: Camera, margin: int = 2) -> tuple[int, int, int, int] | None:
        """(x0, y0, x1, y1): the pixels a ray can hit the asset through -- its bounding box's corners projected, widened
        by ``margin`` pixels and clipped to the image; the whole image when a corner lies behind the camera, None when
        the box lies wholly outside the image or behind the camera (or the asset has no vertices)."""
        w, h = camera.width, camera.height
        if self._bounds is None:
            return None
        lo, hi = self._bounds
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        cam = (corners - camera.center) @ camera.c2w[:3, :3]  # OpenCV camera frame: +z forward
        if np.all(cam[:, 2] <= 0):
            return None  # wholly behind the camera
        if np.any(cam[:, 2] <= 1e-6):
            return 0, 0, w, h
        k = camera.intrinsics
        u, v = k.fx * cam[:, 0] / cam[:, 2] + k.cx, k.fy * cam[:, 1] / cam[:, 2] + k.cy
        x0, x1 = max(0, int(np.floor(u.min())) - margin), min(w, int(np.ceil(u.max())) + margin)
        y0, y1 = max(0, int(np.floor(v.min())) - margin), min(h, int(np.ceil(v.max())) + margin)
        return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else None

    def _box_rays(self, camera: Camera, box: tuple[int, int, int, int], pixel):
        """For the Dr.Jit pixel indices ``pixel`` (row-major within ``box``): a function (dx, dy) -> the world rays
        through each pixel's corner + (dx, dy) pixels. The box and the camera are opaque values, not literals, so one
        compiled kernel serves every box and every view."""
        mi = self.mi
        import drjit as dr

        x0, y0, x1, _ = box
        bw_, x0_, y0_ = (dr.opaque(mi.UInt32, v) for v in (x1 - x0, x0, y0))
        col, row = mi.Float(x0_ + pixel % bw_), mi.Float(y0_ + pixel // bw_)
        k = camera.intrinsics
        r = camera.c2w[:3, :3]
        rot = mi.Matrix3f(*[dr.opaque(mi.Float, float(r[i, j])) for i in range(3) for j in range(3)])
        o = mi.Point3f(*[dr.opaque(mi.Float, float(x)) for x in camera.center])
        cx, cy = dr.opaque(mi.Float, k.cx), dr.opaque(mi.Float, k.cy)
        fx, fy = dr.opaque(mi.Float, k.fx), dr.opaque(mi.Float, k.fy)
        return lambda dx, dy: mi.Ray3f(o, rot @ dr.normalize(mi.Vector3f((col + dx - cx) / fx, (row + dy - cy) / fy,
                                                                         1.0)))

    def render_albedo(self, camera: Camera, samples_per_axis: int = 4) -> np.ndarray:
        """Linear premultiplied RGBA (H,W,4) float32 of the unlit surface colour (the diffuse reflectance at the hit:
        texture, vertex colour or material colour), ``samples_per_axis``^2 rays per pixel on a regular sub-pixel grid,
        alpha = the fraction of them that hit. Deterministic: no random samples.

        The rays are built and summed on the Dr.Jit side, one fused kernel for all sub-pixel positions, and cast only
        through the pixels of :meth:`pixel_box` (the others miss: the same image, a fraction of the rays)."""
        return self._frame_from_box(camera, lambda box: self._box_albedo(camera, box, samples_per_axis))

    def _box_albedo(self, camera: Camera, box: tuple[int, int, int, int], samples_per_axis: int) -> np.ndarray:
        """The (bh,bw,4) pixels of ``box`` for :meth:`render_albedo`."""
        mi = self.mi
        import drjit as dr

        x0, y0, x1, y1 = box
        bw, bh = x1 - x0, y1 - y0
        n = int(samples_per_axis)
        ray_at = self._box_rays(camera, box, dr.arange(mi.UInt32, bh * bw))
        colour = mi.Color3f(0.0)
        hits = mi.Float(0.0)
        for sy in range(n):
            for sx in range(n):
                ray = ray_at((sx + 0.5) / n, (sy + 0.5) / n)
                si = self.scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=True)
                valid = si.is_valid()
                c = si.bsdf(ray).eval_diffuse_reflectance(si, valid)
                # a hit on a zero-area triangle has no defined colour (NaN barycentrics): it counts as a miss
                valid &= dr.all(dr.isfinite(c))
                colour += dr.select(valid, c, mi.Color3f(0.0))
                hits += dr.select(valid, 1.0, 0.0)
        dr.eval(colour, hits)
        rgb = np.array(dr.ravel(colour), dtype=np.float32).reshape(bh, bw, 3)
        alpha = np.array(hits, dtype=np.float32).reshape(bh, bw, 1)
        return np.concatenate([rgb, alpha], axis=-1) / float(n * n)

    def render_view(self, camera: Camera, seed: int, spp: int | None = None,
                    layers: tuple[str, ...] = DEFAULT_LAYERS) -> ViewRender:
        """The ``layers`` of one view (names of :data:`LAYER_SOURCES`), running only the passes they need."""
        unknown = [n for n in layers if n not in LAYER_SOURCES]
        if unknown:
            raise ValueError(f"unknown layer(s) {', '.join(unknown)}; known: {', '.join(LAYER_SOURCES)}")
        passes = {"rgb": lambda: {"rgba": self.render_rgba(camera, seed, spp)},
                  "geometry": lambda: dict(zip(("depth", "mask", "normals", "part"), self.render_geometry(camera))),
                  "albedo": lambda: {"albedo": self.render_albedo(camera, ALBEDO_LAYER_SAMPLES)}}
        outputs, seconds = {}, {}
        for name in passes:  # in this order: the RGB pass first, as always
            if any(LAYER_SOURCES[n][0] == name for n in layers):
                t0 = time.perf_counter()
                outputs[name] = passes[name]()
                seconds[name] = time.perf_counter() - t0
        return ViewRender({n: outputs[LAYER_SOURCES[n][0]][LAYER_SOURCES[n][1]] for n in layers}, seconds)
