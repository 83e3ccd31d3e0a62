"""`gcdata render`: garment assets -> ground-truth views (the library entry points the CLI and the tests call).

:func:`render_asset` renders one asset into ``OUT/ASSET_ID`` (:mod:`gcdata.layout.render`); :func:`render_dataset`
runs a batch through the engine (:mod:`gcdata.engine`): resume from the layout's markers, progress, isolated
failures, worker processes. An asset's randomness comes from its content key (:mod:`gcdata.identity`), so its bytes
do not depend on its id, its batch or where the command runs.
"""
from __future__ import annotations

import platform
import shutil
import time
from dataclasses import dataclass
from typing import Any, Literal, cast
from pathlib import Path

import numpy as np

from .. import __version__
from ..camera import Intrinsics
from ..config import fingerprint, key, load_config, to_dict
from ..engine import RUNTIME_KEYS, BatchSummary, EngineOptions, Job, Task, run_batch
from ..errors import AssetError, CollisionError, LayoutError
from ..exchange import SUPPORTED_SUFFIXES, find_assets, load_asset
from ..identity import AssetSource, assign_ids
from ..imageio import WriteBehind, sweep_temp_files
from ..layout import LAYOUT_VERSION
from ..layout.render import DEFAULT_LAYERS, LAYERS, AssetDir, LayerName, RenderDir, canonical_layers, view_files
from ..normalize import normalization_matrix, random_rotation
from ..seeding import asset_rng, asset_seed
from ..trajectory import TRAJECTORIES, build_views, check_trajectories, count_views
from ..views import Rig
from .lighting import LightingName, check_envmap, draw_lighting
from .scene import SAMPLERS, SamplerName

#: views whose files are written at once, behind the render of the next (:class:`gcdata.imageio.WriteBehind`): with rays
#: through the box at a few samples per pixel one view's files took longer to encode than its render
VIEW_WRITES_IN_FLIGHT = 2


@dataclass
class RenderConfig(EngineOptions):
    """Keys of ``configs/render.yaml`` (every `gcdata render` flag sets one of them)."""


    resolution: int = key(512, help="image width and height, pixels", ge=16, le=8192)
    spp: int = key(16, help="samples per pixel of the RGB pass (some samplers round it up; meta.json records the "
                            "count rendered)", ge=1)
    sampler: SamplerName = key("multijitter", help=f"Mitsuba sample generator, one of {', '.join(SAMPLERS)} "
                                                   "(multijitter at 16 spp is cleaner than independent at 32: "
                                                   "benchmarks/render_speed.py)")
    seed: int = key(0, help="global seed: rotations, random views and render noise derive from it and each asset's "
                            "content")
    force: bool = key(False, help="re-render assets that are already complete")
    fov_deg: float = key(40.0, help="horizontal field of view, degrees", gt=0, lt=180)
    camera_distance: float = key(2.0, help="camera distance from the origin, normalised units", gt=0)
    trajectories: list[str] = key(help=f"any of {', '.join(TRAJECTORIES)}, or a table of view_tables",
                                  factory=lambda: ["zigzag", "random"])
    view_tables: dict[str, list[tuple[float, float]]] = key(
        help="named angle tables, {NAME: [[azimuth, elevation], ...]} in degrees: views NAME_000, ... wherever "
             "trajectories names NAME (an evaluation protocol's views; YAML only)", factory=dict, cli=False)
    zigzag_step_deg: float = key(60.0, help="zigzag step (0, +s, -s, +2s, ...; also the circular step), degrees",
                                 gt=0, le=180)
    random_views: int = key(4, help="number of random views", ge=0)
    random_elevation_deg: tuple[float, float] = key((-30.0, 60.0), help="elevation range of random views, degrees",
                                                    ge=-90, le=90)
    max_rotation_deg: float = key(5.0, help="bound of the random object rotation on each axis, degrees", ge=0, le=45)
    target_extent: float = key(1.0, help="largest bounding-box extent after normalisation", gt=0)
    front_axis: Literal["+z", "-z", "+x", "-x"] = key("+z", help="the asset file's garment-front direction (turned "
                                                               "to +Z): +z, -z, +x, -x")
    integrator: Literal["direct", "path"] = key("direct", help="'direct' (one bounce, fast) or 'path'")
    rays_in_box: bool = key(True, help="the RGB pass casts rays only through the pixels of the garment's projected "
                                       "bounding box (the others are background, 0 either way): faster; the same "
                                       "image in expectation and noise level as whole-frame rays, another draw of "
                                       "the noise (--no-rays-in-box: whole-frame rays, the bytes of renders made "
                                       "before the key, and the protocol's ground truth)")
    max_depth: int = key(3, help="path integrator only: longest path", ge=1)
    lighting: LightingName = key("sky", help="sky (brighter from above, broad key light: shows shape), uniform "
                                             "(flat white environment) or envmap (the file of key envmap); fixed in "
                                             "the world frame")
    env_radiance: float = key(1.0, help="brightness: the uniform environment's radiance; the sky's brightest "
                                        "irradiance equals it; the envmap's scale", gt=0)
    envmap: str | None = key(None, help="lighting envmap: an HDR environment map (EXR/HDR, latitude-longitude, +Y up)")
    envmap_rotation_deg: float = key(0.0, help="lighting envmap: turn of the map about +Y, degrees")
    random_lighting: bool = key(False, help="per-asset seeded lighting changes (key direction, brightness; a map's "
                                            "turn), recorded in meta.json: augmentation")
    layers: list[LayerName] = key(help="the images each view gets, comma- or space-separated (docs/conventions.md; "
                                       "parts: 16-bit part index, albedo: unlit colour); a layer not named is "
                                       "neither rendered nor written",
                                  factory=lambda: list(DEFAULT_LAYERS))
    write_linear_exr: bool = key(False, help="also write linear RGBA EXR per view", flag="--linear-exr")
    variant: str = key("auto", help="Mitsuba variant; 'auto' probes cuda_ad_rgb > llvm_ad_rgb > scalar_rgb")
    samples: bool = key(False, help="first write the embedded sample garments into the (single) input folder")
    texture_policy: Literal["lenient", "strict"] = key("lenient", help="a texture that cannot be used: 'lenient' "
                                                                       "(the material's colour, a warning) or "
                                                                       "'strict' (the asset fails)")

    def validate(self) -> None:
        super().validate()
        lo, hi = self.random_elevation_deg
        if lo > hi:
            raise ValueError(f"key 'random_elevation_deg': the low end {lo:g} is above the high end {hi:g}")
        if self.lighting == "envmap":
            check_envmap(self.envmap)
        try:
            check_trajectories(self.trajectories, self.view_tables)
        except ValueError as e:
            raise ValueError(f"key 'trajectories': {e}") from None
        for t, angles in self.view_tables.items():
            if not angles or any(not -90.0 < el < 90.0 for _, el in angles):
                raise ValueError(f"key 'view_tables.{t}': at least one [azimuth, elevation], elevations in (-90, 90)")
        if not self.layers:
            raise ValueError("key 'layers': name at least one layer")
        if len(set(self.layers)) != len(self.layers):
            raise ValueError(f"key 'layers': a layer named twice in {self.layers}")

    def render_layers(self) -> tuple[str, ...]:
        """The layers every view gets, in the layout's order (with rgb_linear when write_linear_exr)."""
        return canonical_layers([*self.layers, *(["rgb_linear"] if self.write_linear_exr else [])])

    def output_settings(self) -> dict:
        """The keys that change the rendered bytes (workers/force/samples/variant do not)."""
        d = to_dict(self)
        for k in (*RUNTIME_KEYS, "force", "samples", "variant", "texture_policy"):
            d.pop(k)
        # the layer set is part of what a render holds (resume redoes an asset rendered with other layers); the
        # default set is left out, so renders made before layers could be chosen keep their settings and bytes
        if not self.view_tables:  # likewise: renders made before view tables keep their settings
            d.pop("view_tables")
        if not self.rays_in_box:  # whole-frame rays: as renders made before the key, which keep their settings
            d.pop("rays_in_box")
        if set(self.layers) == set(DEFAULT_LAYERS):
            d.pop("layers")
        else:
            d["layers"] = list(canonical_layers(self.layers))
        return d

    def rig(self) -> Rig:
        return Rig(Intrinsics.from_fov(self.fov_deg, self.resolution), self.camera_distance)


def load_render_config(path: str | Path | None = None, overrides: dict | None = None) -> RenderConfig:
    return load_config(RenderConfig, path, overrides)


def versions() -> dict:
    import drjit
    import mitsuba
    import trimesh

    return {"gcdata": __version__, "mitsuba": mitsuba.__version__,
            "drjit": drjit.__version__,  # type: ignore[attr-defined]  # drjit's stubs omit __version__
            "trimesh": trimesh.__version__, "numpy": np.__version__, "python": platform.python_version()}


def render_asset(path: Path, out_dir: Path, cfg: RenderConfig, asset_id: str | None = None, progress=None,
                 root: Path | None = None) -> dict:
    """Render one asset into ``out_dir/asset_id``; returns its index entry. Raises AssetError for bad input.

    ``progress``: optional callable(n) called after each view; ``root``: the input folder its references may reach
    (default: the file's folder)."""
    from .scene import RenderSettings, SceneRenderer
    from .variant import choose_variant

    t_start = time.perf_counter()
    variant = choose_variant(cfg.variant)
    path = Path(path)
    asset = load_asset(path, asset_id, root, cfg.texture_policy)
    try:
        source = AssetSource.of(path, root)
    except OSError as e:
        raise AssetError(f"{path}: cannot read ({e.strerror or e})") from None
    asset_id = asset.asset_id
    adir = AssetDir(Path(out_dir) / asset_id)
    sweep_temp_files(adir.root)  # what a killed run of this asset left
    seed_key = source.sha256
    rot, rot_angles = random_rotation(asset_rng(cfg.seed, seed_key, "rotation"), cfg.max_rotation_deg)
    matrix, norm_record = normalization_matrix(asset, cfg.target_extent, cfg.front_axis, rot)
    normalised = asset.transformed(matrix)
    t_load = time.perf_counter()
    light = draw_lighting(cfg.lighting, cfg.env_radiance, cfg.envmap, cfg.envmap_rotation_deg,
                          asset_rng(cfg.seed, seed_key, "lighting") if cfg.random_lighting else None)
    renderer = SceneRenderer(normalised, RenderSettings(cfg.spp, cfg.sampler, cfg.integrator, cfg.max_depth,
                                                        cfg.env_radiance, light, cfg.rays_in_box))
    planned = build_views(cfg.trajectories, cfg.rig(), asset_rng(cfg.seed, seed_key, "random-views"),
                          cfg.zigzag_step_deg, cfg.random_views,
                          cast("tuple[float, float]", tuple(cfg.random_elevation_deg)), cfg.view_tables)
    layers = cfg.render_layers()
    for name, layer in LAYERS.items():  # a layer an earlier render of this folder wrote and this one does not
        if name not in layers and (adir.root / layer.folder).is_dir():
            shutil.rmtree(adir.root / layer.folder)
    views, timings, warnings = [], [], list(asset.warnings)
    with WriteBehind(VIEW_WRITES_IN_FLIGHT) as writer:  # views i-1 and i are written while view i+1 renders
        for view in planned:
            seed = asset_seed(cfg.seed, seed_key, f"view-noise:{view.name}")
            r = renderer.render_view(view.camera, seed, layers=layers)
            files = view_files(view.name, layers)
            writer.submit(adir.write_layers, files, r.layers)
            views.append(view.rendered(seed, files))
            fg = r.foreground()
            timings.append({"view": view.name, **{f"{k}_s": round(t, 4) for k, t in r.seconds.items()},
                            "foreground_pixels": int(fg.sum())})
            if fg.sum() == 0:
                warnings.append(f"{path}: view {view.name} shows no garment pixels")
            if fg[0, :].any() or fg[-1, :].any() or fg[:, 0].any() or fg[:, -1].any():
                warnings.append(f"{path}: view {view.name}: the garment touches the image border "
                                f"(increase camera_distance or fov_deg)")
            if progress:
                progress(1)
    adir.write_cameras(views)
    adir.write_mesh(normalised)
    meta = {
        "status": "complete",
        "layout_version": LAYOUT_VERSION,
        "asset_id": asset_id,
        "source": source.to_dict(),
        "format": asset.format,
        "mesh": {"file": adir.mesh_path.name, "frame": "normalised (x_world = normalization.matrix @ x_file)",
                 "format": "binary glTF, one mesh and material per part, float32 positions as rendered"},
        "parts": [{"name": p.name, "faces": int(len(p.faces)), "vertices": int(len(p.vertices)),
                   "textured": p.textured, "vertex_colors": p.vertex_colors is not None,
                   "base_color_linear": [float(c) for c in p.material.base_color]} for p in normalised.parts],
        "normalization": norm_record,
        "random_rotation_euler_xyz_deg": rot_angles,
        "seed": cfg.seed,
        "seeding": {"seed": cfg.seed, "asset_key": seed_key, "asset_key_kind": "sha256 of the source file",
                    "purposes": ["rotation", "random-views", "view-noise:VIEW"] +
                                (["lighting"] if cfg.random_lighting else [])},
        "lighting": light.record(),
        "sampling": {"sampler": cfg.sampler, "spp_requested": cfg.spp, "spp": renderer.effective_spp(),
                     "pixel_filter": "box"},
        "settings": cfg.output_settings(),
        "settings_fingerprint": fingerprint(cfg.output_settings()),
        "variant": variant,
        "versions": versions(),
        "warnings": warnings,
        "texture_problems": asset.texture_problems,
        "views": [v.name for v in views],
        "depth": {"kind": "z-depth (planar)", "background_value": 0.0, "units": "normalised"},
    }
    if set(cfg.layers) != set(DEFAULT_LAYERS):  # the default set's meta.json is as it always was
        meta["layers"] = layer_records(layers, normalised)
    # timings are the one field that differs between otherwise byte-identical re-renders
    meta["timings"] = {"load_s": round(t_load - t_start, 3), "total_s": round(time.perf_counter() - t_start, 3),
                       "views": timings}
    adir.write_meta(meta)
    return {"status": "complete", "source": meta["source"], "views": meta["views"], "warnings": warnings,
            "settings_fingerprint": meta["settings_fingerprint"], "timings": meta["timings"]}


def layer_records(layers: tuple[str, ...], asset) -> dict:
    """meta.json ``layers``: per layer its files and format; the part index table of ``parts`` (value k = part k-1
    of ``meta.json`` parts and of ``mesh.glb``, named by component and material); the albedo pass's rays."""
    from .scene import ALBEDO_LAYER_SAMPLES

    out: dict[str, dict[str, Any]] = {}
    for name in layers:
        layer = LAYERS[name]
        out[name] = {"files": layer.path("VIEW"), "format": layer.stored}
    if "parts" in out:
        out["parts"]["values"] = [{"value": 0, "name": "background"}] + [
            {"value": i + 1, "part": i, "component": p.name, "material": p.material.name}
            for i, p in enumerate(asset.parts)]
        out["parts"]["source"] = "the part hit by the pixel-centre ray (the depth/mask ray); 0 where none"
    if "albedo" in out:
        out["albedo"]["samples_per_pixel"] = ALBEDO_LAYER_SAMPLES ** 2
        out["albedo"]["source"] = (f"diffuse reflectance (texture, vertex colour or material colour; no lighting) at "
                                   f"{ALBEDO_LAYER_SAMPLES}x{ALBEDO_LAYER_SAMPLES} rays on a regular sub-pixel grid, "
                                   f"box-filtered; alpha = fraction that hit")
    return out


# -- batch ---------------------------------------------------------------------------------------------------------
def collect_jobs(inputs: list[Path], exclude: tuple = ()) -> tuple[list[Job], dict[str, str]]:
    """Every asset file under ``inputs`` as a job with a readable, distinct id (:func:`gcdata.identity.assign_ids`),
    and the inputs or assets that cannot be jobs ({name: reason}): a missing input, ids that stay equal.
    ``exclude``: folders not scanned (the output folder, when it lies inside an input)."""
    failed: dict[str, str] = {}
    found: list[Path] = []
    roots: dict[Path, Path] = {}
    seen: set[Path] = set()
    for root in inputs:
        root = Path(root)
        try:
            paths = find_assets(root, exclude)
        except AssetError as e:
            failed[str(root)] = str(e)
            continue
        for p in paths:
            r = p.resolve()
            if r not in seen:  # the same file given twice is one asset
                seen.add(r)
                found.append(p)
                roots[p] = root if root.is_dir() else p.parent  # where its references may reach
    ids = assign_ids(found)
    by_id: dict[str, list[Path]] = {}
    for p in found:
        by_id.setdefault(ids[p], []).append(p)
    jobs = []
    for aid, paths in by_id.items():
        if len(paths) > 1:
            for p in paths:
                others = ", ".join(str(o) for o in paths if o is not p)
                failed[str(p)] = f"{p}: asset id {aid!r} is also the id of {others}; rename one of them"
            continue
        jobs.append(Job(aid, str(paths[0]), (str(paths[0]), str(roots[paths[0]]))))
    return jobs, failed


class _Index:
    """The dataset index, kept in the driver: derived from the markers at the start, updated after each asset,
    written at most every few seconds and at the end (it is derived state: a kill loses nothing)."""

    def __init__(self, render_dir: RenderDir):
        self.dir = render_dir
        self.index = render_dir.build_index()
        self.written = 0.0

    def update(self, aid: str, source: str, result: dict | None, failure: str | None, force: bool = False) -> None:
        if failure is None:
            done = cast(dict, result)  # a job without a failure has its result
            self.index["assets"][aid] = {"source": done["source"], "status": "complete", "views": done["views"],
                                         "warnings": done["warnings"],
                                         "settings_fingerprint": done["settings_fingerprint"]}
        elif not AssetDir(self.dir.root / aid).is_complete():
            self.index["assets"][aid] = {"source": source, "status": "failed", "reason": failure}
        self.flush(force)

    def flush(self, force: bool = True) -> None:
        if force or time.monotonic() - self.written > 5.0:
            self.index["assets"] = dict(sorted(self.index["assets"].items()))
            self.dir.write_index(self.index)
            self.written = time.monotonic()


class RenderTask(Task):
    verb = "rendered"

    def __init__(self, out_dir: Path, cfg: RenderConfig, backend: dict | None = None):
        self.out_dir = Path(out_dir)
        self.cfg = cfg
        self.backend = backend  # the driver's gcdata.render.variant.setup_backend() state
        self.fingerprint = fingerprint(cfg.output_settings())
        self.index: _Index | None = None  # driver only

    def __getstate__(self):
        return {**self.__dict__, "index": None}

    def units(self, job: Job) -> int:
        return count_views(self.cfg.trajectories, self.cfg.zigzag_step_deg, self.cfg.random_views, self.cfg.view_tables)

    def completed(self, job: Job) -> dict | None:
        adir = AssetDir(self.out_dir / job.key)
        if self.cfg.force or not adir.meta_path.is_file():
            return None
        try:
            meta = adir.meta()
        except LayoutError:
            return None  # unreadable marker: render again
        recorded = meta.get("source")
        if meta.get("status") != "complete" or not isinstance(recorded, dict):
            return None
        source = AssetSource.of(job.args[0], job.args[1])
        if recorded.get("sha256") != source.sha256:
            # the same file, edited (renders made before sources were recorded without paths: the absolute path)
            if recorded.get("location_key", recorded.get("absolute")) in (source.location_key, source.absolute):
                return None  # the file changed since it was rendered: render it again
            was = recorded.get("path") or recorded.get("given")
            raise CollisionError(f"{adir.root}: already holds a different asset ({was}), not {job.args[0]}; render "
                                 f"into another folder or pass --force to replace it")
        if meta.get("settings_fingerprint") != self.fingerprint:
            return None
        return {"status": "complete", "source": recorded, "views": meta.get("views", []),
                "warnings": meta.get("warnings", []), "settings_fingerprint": meta.get("settings_fingerprint")}

    def output(self, job: Job) -> AssetDir:
        return AssetDir(self.out_dir / job.key)

    def uses_gpu(self) -> bool:
        return self.cfg.variant.startswith("cuda") or str((self.backend or {}).get("variant", "")).startswith("cuda")

    def setup_worker(self, threads: int) -> None:
        from .variant import setup_backend

        setup_backend(self.cfg.variant, self.cfg.kernel_cache, threads, state=self.backend)

    def run(self, job: Job, progress) -> dict:
        return render_asset(Path(job.args[0]), self.out_dir, self.cfg, job.key, progress=progress, root=Path(job.args[1]))

    def finished(self, job: Job, result: dict | None, failure: str | None) -> None:
        if self.index is not None:  # the index names a failed source by its path in the input, never absolute
            from ..card import source_record

            self.index.update(job.key, source_record(Path(job.args[0]), Path(job.args[1]))["path"], result, failure)


def render_dataset(inputs: list[Path], out_dir: Path, cfg: RenderConfig, show_progress: bool = True,
                   only: set[str] | None = None, command: str | None = None) -> BatchSummary:
    """Render every asset under ``inputs`` (or those whose id is in ``only``) into ``out_dir``; failures are
    collected, never raised (a variant that does not work here, or an output folder that cannot be made, is a
    GcdataError before any asset is touched)."""
    from ..locking import output_lock
    from ..paths import check_separate
    from .variant import setup_backend

    out_dir = Path(out_dir)
    check_separate(inputs, out_dir)
    summary = BatchSummary(out_dir, "rendered")
    jobs, failed = collect_jobs(list(inputs), exclude=(out_dir,))
    if only is not None:
        jobs = [j for j in jobs if j.key in only]  # input errors (an unreadable folder) stay reported
    summary.failed.update(failed)
    if not jobs:
        if not failed:
            summary.failed["(inputs)"] = (f"no assets ({', '.join(SUPPORTED_SUFFIXES)}) under "
                                          f"{', '.join(map(str, inputs))}")
        return summary
    with output_lock(out_dir):
        sweep_temp_files(out_dir, recursive=False)  # an index write a kill interrupted
        # before this process's first Dr.Jit import; a CUDA variant on Ray: each GPU worker sets itself up (the
        # driver may have no GPU)
        gpu_workers = cfg.engine == "ray" and cfg.variant.startswith("cuda")
        backend = None if gpu_workers else setup_backend(cfg.variant, cfg.kernel_cache)
        render_dir = RenderDir(out_dir)
        task = RenderTask(out_dir, cfg, backend)
        task.index = _Index(render_dir)
        summary = run_batch(jobs, task, cfg, out_dir, show_progress, summary)
        task.index.flush()
        from ..card import write_card

        write_card(out_dir, "render", command=command)
    return summary
