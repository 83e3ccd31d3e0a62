"""Scoring one asset under the protocol: run the method on the input view, write what it made, and score it from
those files (so a run's saved outputs, read back by ``precomputed``, give the same numbers).

Views come from the protocol (:mod:`gceval.protocol`); the default protocol's are named here.

* Input: the protocol render's input view (``eval12_000``: azimuth 0, elevation 0, the frontal view I_0), RGBA and
  camera.
* Reconstruction (GarmentCrafter Table 1): the method's mesh -- or, for a point-only method, its points meshed by
  Screened Poisson -- rendered *unlit* (its colours are the surface colours it saw, shading included; see
  :meth:`gcdata.render.scene.SceneRenderer.render_albedo`) at the 12 ``eval12`` views; LPIPS, PSNR, SSIM per view
  against the ground truth, every image composited over the protocol background. Geometry: Chamfer and F-score of
  its points (or mesh) against the ground-truth mesh, in the normalised frame.
* Novel views (the NVS table): the 6 ``eval6`` views the method synthesized, or renders of its mesh if it does not
  synthesize; LPIPS, PSNR, SSIM, and CVCS: the input view warped into each view with its ground-truth depth
  (:func:`gceval.metrics.cvcs.cross_view_consistency`).
"""
from __future__ import annotations

import signal
import threading
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from gcdata.errors import GcdataError, LayoutError
from gcdata.exchange import load_asset, load_point_cloud
from gcdata.exchange.ply import write_colored_mesh, write_point_cloud
from gcdata.imageio import composite_over as composite  # the one compositing rule; sheet.py and tests use it here
from gcdata.imageio import sweep_temp_files, to_uint8, unit_float, write_png
from gcdata.layout import read_json, write_json
from gcdata.layout.render import AssetDir, encode_rgba
from gcdata.seeding import asset_rng, asset_seed

from .config import EvalConfig
from .methods import GroundTruth, Method, MethodInput, Reconstruction
from .metrics import chamfer, default_lpips, image_metrics
from .metrics.cvcs import cvcs
from .metrics.table import image_metric_keys  # the per-view image metrics, from the one metric table
from .results import ResultAssetDir


class MethodError(GcdataError):
    """A method that raised, ran out of time, or returned outputs that cannot be scored (the message says which)."""


@contextmanager
def time_limit(seconds: float, what: str):
    """Raise MethodError in this (main) thread once ``seconds`` have passed. SIGALRM interrupts Python code, not a
    call stuck inside a C extension; a worker process that dies is caught by the engine."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def expired(signum, frame):
        raise MethodError(f"{what} ran longer than {seconds:g} s (key: method_timeout_s)")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def protocol_views(gt: AssetDir, protocol) -> tuple:
    """(input view, reconstruction views, novel views) of a protocol render, as its cameras.json holds them, checked
    against the :class:`gceval.protocol.Protocol`'s view sets (names, count and angles)."""
    views = gt.views()
    found = []
    for table, vs in protocol.view_sets().items():
        got = sorted((v for v in views if v.trajectory == vs.trajectory), key=lambda v: v.index)
        if len(got) != len(vs.angles):
            raise LayoutError(f"{gt.cameras_path}: protocol {protocol.name} needs {len(vs.angles)} {vs.trajectory} "
                              f"views ({table}), the render has {len(got)}")
        for v, (az, el) in zip(got, vs.angles):
            if abs(v.azimuth_deg - az) > 1e-6 or abs(v.elevation_deg - el) > 1e-6:
                raise LayoutError(f"{gt.cameras_path}: {v.name} is at azimuth {v.azimuth_deg:g}, elevation "
                                  f"{v.elevation_deg:g}; protocol {protocol.name} puts it at {az:g}, {el:g}")
        found.append(got)
    recon, nvs = found
    inp = next(v for v in recon + nvs if v.name == protocol.input_view)
    gt.check_files(recon + nvs, ("rgb",), "gceval (every scored view)")
    gt.check_files([inp], ("rgb", "depth", "mask"), "gceval (the input view, warped for CVCS)")
    return inp, recon, nvs


def _check_array(a, name: str, shape_tail: tuple, lo=None, hi=None) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 1 + len(shape_tail) or tuple(a.shape[1:]) != shape_tail:
        raise MethodError(f"{name} has shape {a.shape}, expected (N, {', '.join(map(str, shape_tail))})")
    if not np.issubdtype(a.dtype, np.number):
        raise MethodError(f"{name} is not numeric ({a.dtype})")
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise MethodError(f"{name} contains NaN or infinite values")
    if lo is not None and (a.min(initial=lo) < lo - 1e-6 or a.max(initial=hi) > hi + 1e-6):
        raise MethodError(f"{name} must lie in [{lo}, {hi}], got [{a.min():.4g}, {a.max():.4g}]")
    return a


def check_reconstruction(rec) -> Reconstruction:
    """The reconstruction, validated: MethodError naming what is wrong (empty, NaN, shapes, out-of-range colours)."""
    if not isinstance(rec, Reconstruction):
        raise MethodError(f"reconstruct() returned {type(rec).__name__}, not a gceval.methods.Reconstruction")
    if rec.points is None and rec.mesh is None and rec.mesh_file is None:
        raise MethodError("the reconstruction has neither points nor a mesh")
    if rec.points is not None:
        rec.points = _check_array(rec.points, "points", (3,))
        if len(rec.points) == 0:
            raise MethodError("the point cloud is empty")
        if rec.colors is not None:
            rec.colors = _check_array(rec.colors, "point colours", (3,), 0.0, 1.0)
            if len(rec.colors) != len(rec.points):
                raise MethodError(f"{len(rec.colors)} point colours for {len(rec.points)} points")
        if rec.normals is not None:
            rec.normals = _check_array(rec.normals, "point normals", (3,))
    if rec.mesh is not None:
        m = rec.mesh
        m.vertices = _check_array(m.vertices, "mesh vertices", (3,))
        f = np.asarray(m.faces)
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or not np.issubdtype(f.dtype, np.integer):
            raise MethodError(f"mesh faces must be a non-empty (F, 3) integer array, got {f.shape} {f.dtype}")
        if f.min() < 0 or f.max() >= len(m.vertices):
            raise MethodError("mesh faces index vertices out of range")
        if m.colors is not None:
            m.colors = _check_array(m.colors, "mesh vertex colours", (3,), 0.0, 1.0)
            if len(m.colors) != len(m.vertices):
                raise MethodError(f"{len(m.colors)} vertex colours for {len(m.vertices)} vertices")
    if rec.mesh_file is not None and not Path(rec.mesh_file).is_file():
        raise MethodError(f"{rec.mesh_file}: mesh file not found")
    return rec


def check_images(images, cameras) -> list[np.ndarray]:
    if not isinstance(images, (list, tuple)) or len(images) != len(cameras):
        raise MethodError(f"synthesize() returned {len(images) if hasattr(images, '__len__') else images!r} images "
                          f"for {len(cameras)} cameras")
    out = []
    for i, (img, cam) in enumerate(zip(images, cameras)):
        a = np.asarray(img)
        if a.ndim != 3 or a.shape[:2] != (cam.height, cam.width) or a.shape[2] not in (3, 4):
            raise MethodError(f"novel view {i} has shape {a.shape}, expected ({cam.height}, {cam.width}, 4)")
        # cast: numpy's stubs give reshape(a.shape) a 0-d shape type
        a = cast(np.ndarray, _check_array(a.reshape(-1, a.shape[2]), f"novel view {i}", (a.shape[2],), 0.0, 1.0)
                 .reshape(a.shape))
        if a.shape[2] == 3:
            a = np.concatenate([a, np.ones(a.shape[:2] + (1,))], axis=-1)
        out.append(np.clip(a, 0.0, 1.0))
    return out


def recorded_path(path: Path, root: Path) -> str:
    """How a results file names ``path``: relative to ``root`` (the asset's results folder) when inside it, else
    absolute, resolved -- never as spelled on the command line, so the bytes do not depend on the working
    directory (docs/results.md)."""
    path, root = Path(path).resolve(), Path(root).resolve()
    return path.relative_to(root).as_posix() if path.is_relative_to(root) else path.as_posix()


def _finite(x):
    return x if np.isfinite(x) else None  # PSNR of identical images is inf: JSON has none


def _means(per_view: dict, keys) -> dict:
    out = {}
    for k in keys:
        vals = [v[k] for v in per_view.values() if v.get(k) is not None]
        out[k] = float(np.mean(vals)) if vals else None
    return out


def cvcs_or_none(image, camera, observed) -> dict:
    """CVCS of ``image`` against the observed view's surfels (``observed``, from
    :func:`gcdata.progressive.surfels.from_view`) splatted into ``camera``; None where no pixel of the observed view
    lands (the back view: its surface faces away), and such views leave the mean."""
    from gcdata.progressive.splat import splat

    warped = splat(observed.xyz, observed.rgb, observed.normal, observed.radius, camera)
    if not warped.mask.any():
        return {"cvcs": None, "known_pixels": 0}
    return {"cvcs": cvcs(image[..., :3], warped.rgb, warped.mask), "known_pixels": int(warped.mask.sum())}


@dataclass
class MethodOutputs:
    """What the method returned for one asset (phase 1 of :func:`evaluate_asset`)."""

    rec: Reconstruction
    synthesized: bool  # it synthesized the protocol's novel views
    images: list | None  # those views (float RGBA), or None
    own_views: list | None  # novel views at its own cameras, or None
    method_s: float


@dataclass
class WrittenOutputs:
    """The method's outputs as files (phase 2): what the scoring reads."""

    mesh_file: Path
    meshed_by: str
    nvs8: dict  # {view: 8-bit RGBA} of the synthesized novel views


def run_method(method: Method, method_name: str, inp: MethodInput, cfg: EvalConfig, gt: AssetDir,
               out: ResultAssetDir, nvs_views: list) -> MethodOutputs:
    """Phase 1: the method on the input view, each call under the time limit; what it raised is this asset's
    MethodError (traceback in ``method_error.txt``)."""
    def call(what: str, fn, *args):
        try:
            with time_limit(cfg.method_timeout_s, f"method {method_name!r} {what}"):
                return fn(*args)
        except MethodError:
            raise
        except (Exception, SystemExit) as e:  # whatever the method raised (or sys.exit) is this asset's failure
            (out.root / "method_error.txt").write_text(traceback.format_exc())
            raise MethodError(f"{gt.asset_id}: method {method_name!r} {what} raised {type(e).__name__}: "
                              f"{' '.join(str(e).split())[:300]} (traceback in {out.root / 'method_error.txt'})") from None

    t_m = time.perf_counter()
    rec = check_reconstruction(call("reconstruct", method.reconstruct, inp))
    synthesized = bool(call("synthesize", method.can_synthesize, inp))
    images = check_images(call("synthesize", method.synthesize, inp, [v.camera for v in nvs_views]), [v.camera for v in nvs_views]) \
        if synthesized else None
    own_views = call("synthesize", method.own_views, inp) if hasattr(method, "own_views") and not synthesized \
        else None
    method_s = time.perf_counter() - t_m

    return MethodOutputs(rec, synthesized, images, own_views, method_s)


def write_outputs(made: MethodOutputs, method: Method, method_name: str, cfg: EvalConfig, gt: AssetDir,
                  out: ResultAssetDir, nvs_views: list) -> WrittenOutputs:
    """Phase 2: what the method made, as files (points, mesh -- a point-only method's meshed by Screened Poisson --,
    novel views, method.json)."""
    rec, images, synthesized = made.rec, made.images, made.synthesized
    if rec.points is not None:
        write_point_cloud(out.points_path, rec.points, rec.colors, rec.normals)
    meshed_by = "method"
    if rec.mesh is not None:
        write_colored_mesh(out.mesh_path, rec.mesh.vertices, rec.mesh.faces, rec.mesh.colors)
        mesh_file = out.mesh_path
    elif rec.mesh_file is not None:
        mesh_file = Path(rec.mesh_file)
    else:  # a point-only method: meshed here, the same way as the reference pipeline
        from .meshing import MeshingError, mesh_point_cloud

        try:
            m = mesh_point_cloud(rec.points, rec.normals, rec.colors, cfg.options, cloud="fine")
        except MeshingError as e:
            raise MethodError(f"{gt.asset_id}: method {method_name!r}: its point cloud cannot be meshed: {e}") from None
        write_colored_mesh(out.mesh_path, m.vertices, m.faces, m.colors)
        mesh_file, meshed_by = out.mesh_path, "evaluator (Screened Poisson)"
    nvs8 = {}
    if images is not None:
        for v, img in zip(nvs_views, images):
            nvs8[v.name] = to_uint8(img)
            write_png(out.nvs_path(v.name), nvs8[v.name])
    write_json(out.method_path, {"method": method_name, "info": rec.info, "describe": method.describe(),
                                 "uses_ground_truth": bool(getattr(method, "uses_ground_truth", False)),
                                 "synthesizes": synthesized, "mesh": recorded_path(mesh_file, out.root),
                                 "meshed_by": meshed_by})

    return WrittenOutputs(mesh_file, meshed_by, nvs8)


def score_outputs(made: MethodOutputs, written: WrittenOutputs, method: Method, cfg: EvalConfig, gt: AssetDir,
                  out: ResultAssetDir, inp: MethodInput, inp_view, key: str, e12: list, e6: list,
                  keep: dict | None = None) -> dict:
    """Phase 3: the outputs scored from their files -- placed in the ground truth's frame when the run aligns, the
    mesh rendered unlit at every protocol view, image metrics per view, CVCS, Chamfer and F-score. ``keep``: a dict
    that receives the scene of the mesh as scored (``renderer``) and its file (``mesh_file``), for the contact
    sheet's shaded views (one Mitsuba scene per asset, not a second load of the same file)."""
    rec, synthesized, own_views = made.rec, made.synthesized, made.own_views
    mesh_file, meshed_by, nvs8 = written.mesh_file, written.meshed_by, written.nvs8
    proto = cfg.protocol
    from gcdata.render.scene import SceneRenderer

    try:
        mesh_asset = load_asset(mesh_file, gt.asset_id)
    except GcdataError as e:
        raise MethodError(f"the method's mesh cannot be scored: {e}") from None
    if mesh_asset.face_count > cfg.options.max_faces and getattr(method, "reads_outputs", False):
        raise MethodError(f"{mesh_file}: {mesh_asset.face_count:,} faces, more than the {cfg.options.max_faces:,} a "
                          "prediction may have (key: max_faces); decimate it first")
    warnings = [f"{mesh_file}: {w}" for w in mesh_asset.warnings]  # texture problems: named, as render does
    gv, gf, _ = gt.load_mesh().merged()
    from .align import FrameError, place_outputs, transform_normals

    try:
        placed, alignment = place_outputs(cfg, method, gt.asset_id, inp.image, inp_view.camera, mesh_asset,
                                          out.points_path if rec.points is not None else None, (gv, gf),
                                          asset_rng(cfg.seed, key, "align"))
    except FrameError as e:
        raise MethodError(f"{mesh_file if rec.points is None else out.points_path}: {e}") from None
    from gcdata.exchange.gltf import write_glb

    if placed is not None:  # the outputs as scored, in the ground truth's frame, replace what the method wrote
        from gcdata.camera import transform_points

        if rec.points is not None:
            write_point_cloud(out.points_path, transform_points(placed, rec.points), rec.colors,
                              transform_normals(placed, rec.normals))
        mesh_asset = mesh_asset.transformed(placed)
        write_glb(mesh_asset.parts, out.glb_path)
        if mesh_file == out.mesh_path:
            out.mesh_path.unlink()
        mesh_file = out.glb_path
        write_json(out.method_path, {**read_json(out.method_path), "mesh": recorded_path(mesh_file, out.root), "alignment": alignment})
    else:
        write_glb(mesh_asset.parts, out.glb_path)  # the same mesh as GLB, for viewers (the leaderboard page embeds it)
    renderer = SceneRenderer(mesh_asset)
    if keep is not None:
        keep.update(renderer=renderer, mesh_file=mesh_file)
    lpips = default_lpips()
    bg = proto.background
    protocol = proto.definition()
    chosen = {t: protocol.table_keys(t) for t in ("reconstruction", "nvs")}  # what the protocol's tables report
    keys_of = {t: tuple(k for k in image_metric_keys() if k in chosen[t]) for t in chosen}

    def score(pred_rgba8: np.ndarray, view, table: str) -> tuple[dict, np.ndarray]:
        # both sides from their 8-bit values through one decode: the same bytes give the same floats (PSNR inf)
        pred = composite(unit_float(pred_rgba8), bg)
        if not keys_of[table]:
            return {}, pred
        r = image_metrics(pred, composite(unit_float(gt.read_rgba8(view.files)), bg), background=bg,
                          metrics=keys_of[table], lpips_model=lpips)
        return {k: _finite(float(r[k])) for k in keys_of[table]}, pred

    # the renders are scored as the 8-bit images written (PNG is lossless: the same values as reading them back);
    # a writer thread encodes the files beside the scoring
    nvs_views: dict[str, Any]
    recon_views, nvs_views = {}, {}
    from gcdata.progressive.surfels import from_view

    observed = from_view(inp_view.camera, gt.read_rgba(inp_view.files)[..., :3], gt.read_depth(inp_view.files),
                         gt.read_mask(inp_view.files), 0)  # the input view with its true depth, warped for CVCS
    with ThreadPoolExecutor(max_workers=1) as writer:
        rendered = {}
        # the mesh at the novel views only where it is scored there: a method's synthesized views replace it
        for v in e12 + ([] if synthesized else e6):
            rendered[v.name] = encode_rgba(renderer.render_albedo(v.camera, proto.albedo_samples))
            writer.submit(write_png, out.render_path(v.name), rendered[v.name])
        for v in e12:
            recon_views[v.name] = score(rendered[v.name], v, "reconstruction")[0]
        if own_views:
            nvs_views, nvs_cameras = score_own_views(gt, own_views, placed, cfg, key, out, observed, lpips, writer,
                                                     keys_of["nvs"], "cvcs" in chosen["nvs"])
        else:
            for v in e6:
                s, pred = score(nvs8[v.name] if synthesized else rendered[v.name], v, "nvs")
                nvs_views[v.name] = s
                if "cvcs" in chosen["nvs"]:
                    c = cvcs_or_none(pred, v.camera, observed)
                    nvs_views[v.name].update(cvcs=c["cvcs"], cvcs_known_pixels=c["known_pixels"])
    pts = load_point_cloud(out.points_path) if rec.points is not None else None
    if pts is not None:
        pred_geometry: np.ndarray | tuple[np.ndarray, np.ndarray] = pts
    else:
        pv, pf, _ = mesh_asset.merged()
        pred_geometry = (pv, pf)
    geometry, detail = {}, {}
    if "chamfer" in chosen["reconstruction"] or "fscore" in chosen["reconstruction"]:
        ch = chamfer(pred_geometry, (gv, gf), proto.chamfer_samples, asset_rng(cfg.seed, key, "chamfer"),
                     proto.fscore_threshold)
        ch["seed"] = cfg.seed
        geometry = {k: ch[k] for k in ("chamfer", "fscore") if k in chosen["reconstruction"]}
        detail = {"chamfer_detail": ch}
    return {"reconstruction": {**_means(recon_views, keys_of["reconstruction"]), **geometry,
                               "per_view": recon_views, **detail, "rendered_from": str(mesh_file.name),
                               "meshed_by": meshed_by},
            "nvs": {**_means(nvs_views, keys_of["nvs"] + (("cvcs",) if "cvcs" in chosen["nvs"] else ())),
                    "per_view": nvs_views,
                    "source": OWN_VIEWS_SOURCE if own_views else "synthesized" if synthesized
                    else "rendered reconstruction", **({"cameras": nvs_cameras} if own_views else {})},
            "alignment": alignment, "warnings": warnings, "texture_problems": mesh_asset.texture_problems}


@dataclass
class AssetContext:
    """What scoring one asset starts from: the protocol's views of its ground truth and the method's input."""

    meta: dict
    key: str  # the asset's seeding key
    inp_view: object
    e12: list  # the reconstruction views
    e6: list  # the novel views
    inp: MethodInput


def asset_context(gt: AssetDir, method: Method, cfg: EvalConfig, out: ResultAssetDir) -> AssetContext:
    meta = gt.complete_meta()
    key = meta["seeding"]["asset_key"]
    protocol = cfg.protocol.definition()
    inp_view, e12, e6 = protocol_views(gt, protocol)
    truth = None
    if getattr(method, "uses_ground_truth", False):
        truth = GroundTruth(gt, cfg.protocol.spp, asset_seed(cfg.seed, key, "oracle"))
    inp = MethodInput(gt.asset_id, gt.read_rgba(inp_view.files), inp_view.camera, asset_seed(cfg.seed, key, "method"),
                      out.workdir, truth, {v.name: v.camera for v in e12 + e6}, cfg.method_timeout_s, protocol)
    return AssetContext(meta, key, inp_view, e12, e6, inp)


def _metrics_record(gt: AssetDir, ctx: AssetContext, scored: dict, fingerprints: dict, timings: dict,
                    **extra) -> dict:
    return {"status": "complete", "asset_id": gt.asset_id,
            **scored,  # reconstruction, nvs, alignment, warnings, texture_problems
            "inputs": input_hashes(gt, ctx.meta), **fingerprints, "method_seed": ctx.inp.seed, "timings": timings,
            **extra}


def evaluate_asset(gt: AssetDir, method: Method, method_name: str, cfg: EvalConfig, out: ResultAssetDir,
                   settings_fingerprint: str, outputs_fingerprint: str | None = None, keep: dict | None = None) -> dict:
    """Run ``method`` on one protocol asset and score it; writes ``out`` (metrics.json last) and returns the metrics.
    The phases: :func:`run_method`, :func:`write_outputs`, :func:`score_outputs`; a method's own needs (the
    oracle's ground-truth renderer) stay in the method, which gets :class:`gceval.methods.GroundTruth` only.
    ``outputs_fingerprint``: what the method's outputs depend on (the settings less the metric set), recorded so
    that a later run with other metrics can re-score them (:func:`rescore_asset`). ``keep``: see
    :func:`score_outputs`."""
    t0 = time.perf_counter()
    out.workdir.mkdir(parents=True, exist_ok=True)
    sweep_temp_files(out.root)
    ctx = asset_context(gt, method, cfg, out)
    made = run_method(method, method_name, ctx.inp, cfg, gt, out, ctx.e6)
    t_s = time.perf_counter()
    written = write_outputs(made, method, method_name, cfg, gt, out, ctx.e6)
    scored = score_outputs(made, written, method, cfg, gt, out, ctx.inp, ctx.inp_view, ctx.key, ctx.e12, ctx.e6, keep)
    fingerprints = {"settings_fingerprint": settings_fingerprint,
                    **({"outputs_fingerprint": outputs_fingerprint} if outputs_fingerprint else {})}
    metrics = _metrics_record(gt, ctx, scored, fingerprints, {
        "method_s": round(made.method_s, 3), "scoring_s": round(time.perf_counter() - t_s, 3),
        "total_s": round(time.perf_counter() - t0, 3)})
    try:
        out.workdir.rmdir()  # scratch space the method did not use
    except OSError:
        pass
    out.write_meta(metrics)
    return metrics


def rescorable(out: ResultAssetDir, cfg: EvalConfig, method: Method, outputs_fingerprint: str) -> bool:
    """Can this finished asset be scored again from its saved outputs instead of running the method again? Only when
    its outputs were made under the same settings (the metric set aside: ``outputs_fingerprint``), in the method's
    own frame (no alignment, no frame file, not outputs made elsewhere, which are cheap to read anyway), with the
    protocol's novel views or none (not views at the method's own cameras), and every file it was scored from is
    still there."""
    if cfg.force or cfg.align != "none" or cfg.frame or getattr(method, "reads_outputs", False):
        return False
    if not out.is_complete() or not out.method_path.is_file():
        return False
    try:
        prev, written = out.meta(), read_json(out.method_path)
    except (GcdataError, OSError, ValueError):
        return False
    if prev.get("outputs_fingerprint") != outputs_fingerprint or prev.get("nvs", {}).get("source") == OWN_VIEWS_SOURCE:
        return False
    mesh = out.root / str(written.get("mesh", ""))
    return bool(written.get("mesh")) and mesh.is_file() and mesh.resolve().is_relative_to(out.root.resolve())


def rescore_asset(gt: AssetDir, method: Method, method_name: str, cfg: EvalConfig, out: ResultAssetDir,
                  settings_fingerprint: str, outputs_fingerprint: str, keep: dict | None = None) -> dict:
    """Score a finished asset again from its saved outputs (points.ply, its mesh, nvs/) without running the method:
    what a re-run does when only the metric set changed (:func:`rescorable`). The scores are those a fresh
    evaluation gives (the scoring reads the same files); ``timings.method_s`` is the original run's, and
    ``rescored`` records the fingerprint scored before."""
    from .methods.precomputed import OutputFolder

    t0 = time.perf_counter()
    prev, written_meta = out.meta(), read_json(out.method_path)
    ctx = asset_context(gt, method, cfg, out)
    folder = OutputFolder(out.root, out.root, cfg.options.max_faces, [v.name for v in ctx.e6])
    rec = folder.reconstruction()
    synthesized = bool(written_meta.get("synthesizes"))
    nvs8 = {}
    if synthesized:
        from gcdata.imageio import read_png

        if folder.nvs_kind() != "protocol":  # a partial nvs/ is named there (MethodError: evaluated afresh)
            raise MethodError(f"{out.root / 'nvs'}: the novel views it synthesized are not all there")
        nvs8 = {v.name: read_png(out.nvs_path(v.name)) for v in ctx.e6}
    made = MethodOutputs(rec, synthesized, None, None, float(prev.get("timings", {}).get("method_s", 0.0)))
    written = WrittenOutputs(out.root / written_meta["mesh"], written_meta.get("meshed_by", "method"), nvs8)
    scored = score_outputs(made, written, method, cfg, gt, out, ctx.inp, ctx.inp_view, ctx.key, ctx.e12, ctx.e6, keep)
    metrics = _metrics_record(
        gt, ctx, scored, {"settings_fingerprint": settings_fingerprint, "outputs_fingerprint": outputs_fingerprint},
        {"method_s": made.method_s, "scoring_s": round(time.perf_counter() - t0, 3),
         "total_s": round(time.perf_counter() - t0, 3)},
        rescored={"from_settings_fingerprint": prev.get("settings_fingerprint"),
                  "why": "the metric set changed since: the saved outputs were scored again, the method not run"})
    out.write_meta(metrics)
    return metrics


OWN_VIEWS_SOURCE = "synthesized at the method's own cameras (the ground truth rendered there)"


def score_own_views(gt: AssetDir, views, placed, cfg: EvalConfig, key: str, out: ResultAssetDir, observed, lpips,
                    writer, keys: tuple[str, ...], with_cvcs: bool = True) -> tuple[dict, dict]:
    """Novel views a method synthesized at its own cameras (nvs/cameras.json): the ground truth is rendered at each
    (the protocol's settings and lighting, seeded per asset), and both are scored as the protocol's views are. The
    cameras move with the outputs when they were aligned. Writes the method's images, their cameras and the
    ground-truth renders (``nvs_gt/``). Returns (per-view metrics, cameras)."""
    from gcdata.render.scene import SceneRenderer, settings_of_render

    from .align import camera_moved_by
    from .methods.precomputed import read_output_image

    bg = cfg.protocol.background
    truth = SceneRenderer(gt.load_mesh(), settings_of_render(gt.meta(), cfg.protocol.spp, str(gt.meta_path)))
    seed = asset_seed(cfg.seed, key, "own-views")
    per_view, cameras = {}, {}
    for v in views:
        cam = camera_moved_by(v.camera, placed) if placed is not None else v.camera
        pred8 = to_uint8(read_output_image(v.file, cam.width, cam.height))
        gt8 = encode_rgba(truth.render_view(cam, seed).rgba)
        writer.submit(write_png, out.nvs_path(v.name), pred8)
        writer.submit(write_png, out.root / "nvs_gt" / f"{v.name}.png", gt8)
        pred = composite(pred8.astype(np.float64) / 255.0, bg)
        r = image_metrics(pred, composite(gt8.astype(np.float64) / 255.0, bg), background=bg, metrics=keys,
                          lpips_model=lpips) if keys else {}
        per_view[v.name] = {k: _finite(float(r[k])) for k in keys}
        if with_cvcs:
            c = cvcs_or_none(pred, cam, observed)
            per_view[v.name].update(cvcs=c["cvcs"], cvcs_known_pixels=c["known_pixels"])
        cameras[v.name] = cam.to_dict()
    write_json(out.root / "nvs" / "cameras.json", {"convention": "opencv", "views": [
        {"file": f"{n}.png", "c2w": c["c2w_opencv"], "intrinsics": c["intrinsics"]} for n, c in cameras.items()]})
    return per_view, cameras


def input_hashes(gt: AssetDir, meta: dict) -> dict:
    """What identifies a ground-truth asset: its source, its rendered mesh and its render settings."""
    from gcdata.identity import content_key

    return {"source_sha256": meta["source"]["sha256"], "mesh_sha256": content_key(gt.mesh_path),
            "render_settings_fingerprint": meta.get("settings_fingerprint")}


