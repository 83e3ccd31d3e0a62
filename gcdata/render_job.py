"""`gcdata render`: a folder of garment assets -> ground-truth views (library entry points the CLI calls).

:func:`render_asset` renders one asset into ``OUT/ASSET_ID``; :func:`render_dataset` runs a batch with resume,
progress, a dataset index, and optional worker processes (a crash in one worker loses that asset only).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import platform
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .batch import BatchSummary
from .assets import SUPPORTED_SUFFIXES, AssetError, asset_id_for, find_assets, load_asset
from .camera import Intrinsics
from .config import CONFIG_DIR, fingerprint, load_config, to_dict
from .layout import AssetDir, ViewFiles, read_index, write_index
from .normalize import asset_rng, normalization_matrix, random_rotation
from .trajectory import TRAJECTORIES, build_views


@dataclass
class RenderConfig:
    """Keys of ``configs/render.yaml`` (every `gcdata render` flag maps to one of them)."""

    resolution: int = 512  # square images, pixels
    spp: int = 32  # samples per pixel of the RGB pass
    seed: int = 0  # global seed: rotations, random views and render noise all derive from it and the asset id
    workers: int = 1  # parallel worker processes (1: render in this process)
    force: bool = False  # re-render assets that are already complete
    fov_deg: float = 40.0  # horizontal field of view, degrees
    camera_distance: float = 2.0  # camera distance from the origin, normalised units
    trajectories: list[str] = field(default_factory=lambda: ["zigzag", "random"])
    zigzag_step_deg: float = 60.0
    random_views: int = 4
    random_elevation_deg: tuple[float, float] = (-30.0, 60.0)
    max_rotation_deg: float = 5.0  # bound of the random object rotation on each axis
    target_extent: float = 1.0  # largest bounding-box extent after normalisation
    front_axis: str = "+z"  # the asset file's garment-front direction (turned to +Z)
    integrator: str = "direct"  # 'direct' (one bounce, fast) or 'path'
    max_depth: int = 3  # path integrator only
    env_radiance: float = 1.0  # uniform white environment light
    write_linear_exr: bool = False  # also write linear RGBA EXR per view
    variant: str = "auto"  # Mitsuba variant, 'auto' probes cuda_ad_rgb > llvm_ad_rgb > scalar_rgb
    samples: bool = False  # generate the embedded sample garments into the input folder first

    def validate(self) -> None:
        if not (16 <= self.resolution <= 8192):
            raise ValueError(f"key 'resolution': must be in [16, 8192], got {self.resolution}")
        if self.spp < 1:
            raise ValueError(f"key 'spp': must be >= 1, got {self.spp}")
        if self.workers < 1:
            raise ValueError(f"key 'workers': must be >= 1, got {self.workers}")
        for t in self.trajectories:
            if t not in TRAJECTORIES:
                raise ValueError(f"key 'trajectories': unknown trajectory {t!r}; known: {', '.join(TRAJECTORIES)}")
        if self.integrator not in ("direct", "path"):
            raise ValueError(f"key 'integrator': must be 'direct' or 'path', got {self.integrator!r}")
        if self.front_axis not in ("+z", "-z", "+x", "-x"):
            raise ValueError(f"key 'front_axis': must be one of +z, -z, +x, -x, got {self.front_axis!r}")
        if not (0.0 <= self.max_rotation_deg <= 45.0):
            raise ValueError(f"key 'max_rotation_deg': must be in [0, 45], got {self.max_rotation_deg}")

    def output_settings(self) -> dict:
        """The keys that change the rendered bytes (workers/force/samples do not)."""
        d = to_dict(self)
        for k in ("workers", "force", "samples", "variant"):
            d.pop(k)
        return d


def load_render_config(path: str | Path | None = None, overrides: dict | None = None) -> RenderConfig:
    return load_config(RenderConfig, path if path is not None else CONFIG_DIR / "render.yaml", overrides)


def _versions() -> dict:
    import drjit
    import mitsuba
    import trimesh

    return {"gcdata": __version__, "mitsuba": mitsuba.__version__, "drjit": drjit.__version__,
            "trimesh": trimesh.__version__, "numpy": np.__version__, "python": platform.python_version()}


def view_seed(seed: int, asset_id: str, view_name: str) -> int:
    return int(asset_rng(seed, asset_id, f"view-noise:{view_name}").integers(0, 2**31 - 1))


def render_asset(path: Path, out_dir: Path, cfg: RenderConfig, asset_id: str | None = None, progress=None) -> dict:
    """Render one asset into ``out_dir/asset_id``; returns its index entry. Raises AssetError for bad input.

    ``progress``: optional callable(view_name) called after each view."""
    from .render import RenderSettings, SceneRenderer
    from .variant import choose_variant

    t_start = time.perf_counter()
    variant = choose_variant(cfg.variant)
    asset = load_asset(path, asset_id)
    asset_id = asset.asset_id
    rot, rot_angles = random_rotation(asset_rng(cfg.seed, asset_id, "rotation"), cfg.max_rotation_deg)
    matrix, norm_record = normalization_matrix(asset, cfg.target_extent, cfg.front_axis, rot)
    normalised = asset.transformed(matrix)
    t_load = time.perf_counter()
    renderer = SceneRenderer(normalised, RenderSettings(cfg.spp, cfg.integrator, cfg.max_depth, cfg.env_radiance))
    intr = Intrinsics.from_fov(cfg.fov_deg, cfg.resolution)
    specs = build_views(cfg.trajectories, asset_rng(cfg.seed, asset_id, "random-views"), cfg.zigzag_step_deg,
                        cfg.random_views, tuple(cfg.random_elevation_deg))
    adir = AssetDir(out_dir / asset_id)
    views, timings = [], []
    for spec in specs:
        cam = spec.camera(intr, cfg.camera_distance)
        seed = view_seed(cfg.seed, asset_id, spec.name)
        r = renderer.render_view(cam, seed)
        files = ViewFiles.for_view(spec.name, cfg.write_linear_exr)
        adir.write_view(files, r.rgba, r.depth, r.mask, r.normals)
        views.append({**spec.to_dict(), "seed": seed, "camera": cam, "files": files})
        timings.append({"view": spec.name, "rgb_s": round(r.rgb_seconds, 4), "geometry_s": round(r.geometry_seconds, 4),
                        "foreground_pixels": int(r.mask.sum())})
        if r.mask.sum() == 0:
            asset.warnings.append(f"{path}: view {spec.name} shows no garment pixels")
        if r.mask[0, :].any() or r.mask[-1, :].any() or r.mask[:, 0].any() or r.mask[:, -1].any():
            asset.warnings.append(f"{path}: view {spec.name}: the garment touches the image border "
                                  f"(increase camera_distance or fov_deg)")
        if progress:
            progress(spec.name)
    adir.write_cameras(views)
    meta = {
        "status": "complete",
        "asset_id": asset_id,
        "source": str(Path(path)),
        "format": asset.format,
        "parts": [{"name": p.name, "faces": int(len(p.faces)), "vertices": int(len(p.vertices)),
                   "textured": p.material.texture is not None and p.uv is not None,
                   "vertex_colors": p.vertex_colors is not None} for p in normalised.parts],
        "normalization": norm_record,
        "random_rotation_euler_xyz_deg": rot_angles,
        "seed": cfg.seed,
        "settings": cfg.output_settings(),
        "settings_fingerprint": fingerprint(cfg.output_settings()),
        "variant": variant,
        "versions": _versions(),
        "warnings": asset.warnings,
        "views": [v["name"] for v in views],
        "depth": {"kind": "z-depth (planar)", "background_value": 0.0, "units": "normalised"},
    }
    # timings are the one field that differs between otherwise byte-identical re-renders
    meta["timings"] = {"load_s": round(t_load - t_start, 3), "total_s": round(time.perf_counter() - t_start, 3),
                       "views": timings}
    adir.write_meta(meta)
    return {"status": "complete", "source": str(path), "views": [v["name"] for v in views], "warnings": asset.warnings,
            "timings": meta["timings"]}


# -- batch ---------------------------------------------------------------------------------------------------------
@dataclass
class Job:
    path: Path
    asset_id: str


def collect_jobs(inputs: list[Path]) -> list[Job]:
    """Every asset file under ``inputs`` with its id: the stem (see :func:`asset_id_for`), or the path relative to
    its input folder where two files would share a stem."""
    found = []
    for root in inputs:
        root = Path(root)
        for p in find_assets(root):
            found.append((p, root if root.is_dir() else p.parent))
    short = [asset_id_for(p) for p, _ in found]
    jobs, seen = [], {}
    for (p, root), aid in zip(found, short):
        if short.count(aid) > 1:
            aid = asset_id_for(p, root)
        if aid in seen:
            raise AssetError(f"{p}: asset id {aid!r} is also used by {seen[aid]}; rename one of them")
        seen[aid] = p
        jobs.append(Job(p, aid))
    return jobs


def _worker_main(job: Job, out_dir: Path, cfg: RenderConfig, threads: int, queue) -> None:
    try:
        import drjit as dr

        dr.set_thread_count(threads)
        entry = render_asset(job.path, out_dir, cfg, job.asset_id, progress=lambda v: queue.put(("view", job.asset_id, v)))
        queue.put(("done", job.asset_id, entry))
    except AssetError as e:
        queue.put(("failed", job.asset_id, str(e)))
    except Exception as e:
        queue.put(("failed", job.asset_id, f"{job.path}: {type(e).__name__}: {e}"))


def render_dataset(inputs: list[Path], out_dir: Path, cfg: RenderConfig, show_progress: bool = True) -> BatchSummary:
    """Render every asset under ``inputs`` into ``out_dir``; failures are collected, never raised."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = BatchSummary(out_dir, "rendered")
    index = read_index(out_dir)
    index.setdefault("assets", {})
    try:
        jobs = collect_jobs(inputs)
    except AssetError as e:
        summary.failed["(inputs)"] = str(e)
        return summary
    if not jobs:
        summary.failed["(inputs)"] = f"no assets ({', '.join(SUPPORTED_SUFFIXES)}) under {', '.join(map(str, inputs))}"
        return summary
    fp = fingerprint(cfg.output_settings())
    todo = []
    for job in jobs:
        adir = AssetDir(out_dir / job.asset_id)
        if not cfg.force and adir.is_complete():
            meta = adir.meta()
            if meta.get("settings_fingerprint") == fp:
                summary.skipped.append(job.asset_id)
                continue
        todo.append(job)
    n_views = len(build_views(cfg.trajectories, np.random.default_rng(0), cfg.zigzag_step_deg, cfg.random_views))
    bar_assets = tqdm(total=len(jobs), initial=len(summary.skipped), desc="assets", unit="asset", disable=not show_progress,
                      position=0, file=sys.stderr)
    bar_views = tqdm(total=len(todo) * n_views, desc="views ", unit="view", disable=not show_progress, position=1,
                     file=sys.stderr)

    def finish(aid: str, path: Path, entry: dict | None, reason: str | None):
        if reason is None:
            summary.done.append(aid)
            index["assets"][aid] = {"source": str(path), "status": "complete", "views": entry["views"],
                                    "warnings": entry["warnings"]}
            for w in entry["warnings"]:
                tqdm.write(f"warning: {w}", file=sys.stderr)
        else:
            summary.failed[aid] = reason
            index["assets"][aid] = {"source": str(path), "status": "failed", "reason": reason}
            tqdm.write(f"FAILED {aid}: {reason}", file=sys.stderr)
        index["settings"] = cfg.output_settings()
        write_index(out_dir, index)
        bar_assets.update(1)

    if cfg.workers <= 1:
        for job in todo:
            try:
                entry = render_asset(job.path, out_dir, cfg, job.asset_id, progress=lambda v: bar_views.update(1))
                finish(job.asset_id, job.path, entry, None)
            except AssetError as e:
                finish(job.asset_id, job.path, None, str(e))
            except Exception as e:  # a bug or a renderer failure on one asset must not stop the batch
                finish(job.asset_id, job.path, None, f"{job.path}: {type(e).__name__}: {e}")
                traceback.print_exc(file=sys.stderr)
    else:
        _run_workers(todo, out_dir, cfg, bar_views, finish)
    bar_views.close()
    bar_assets.close()
    summary.seconds = time.perf_counter() - t0
    return summary


def _run_workers(todo: list[Job], out_dir: Path, cfg: RenderConfig, bar_views, finish) -> None:
    """One spawned process per asset, at most ``cfg.workers`` at a time; a process that dies (segfault, OOM kill)
    fails only its own asset."""
    import queue as queue_mod

    ctx = mp.get_context("spawn")  # Dr.Jit/Mitsuba state must not be forked
    q = ctx.Queue()
    threads = max(1, (os.cpu_count() or 1) // cfg.workers)
    pending = list(todo)
    running: dict[str, tuple] = {}
    while pending or running:
        while pending and len(running) < cfg.workers:
            job = pending.pop(0)
            p = ctx.Process(target=_worker_main, args=(job, out_dir, cfg, threads, q), daemon=True)
            p.start()
            running[job.asset_id] = (p, job)
        try:
            kind, aid, payload = q.get(timeout=0.5)
            if kind == "view":
                bar_views.update(1)
            elif aid in running:
                p, job = running.pop(aid)
                p.join()
                finish(aid, job.path, payload if kind == "done" else None, payload if kind == "failed" else None)
        except queue_mod.Empty:
            pass
        for aid, (p, job) in list(running.items()):
            if not p.is_alive() and p.exitcode not in (0, None):
                # drain any final message it managed to send
                running.pop(aid)
                finish(aid, job.path, None, f"{job.path}: worker process died (exit code {p.exitcode})")
