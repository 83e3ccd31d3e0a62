"""Reconstruction pairs: replay the progressive loop on one rendered asset with the ground truth as the completion
model, and write per step the image pair ((I'_i, I_0, R_i, T_i) -> I_i) and the depth pair ((D'_i, I_i) -> D_i)
(files: :mod:`gcdata.layout.pairs`)."""
from __future__ import annotations

import time
from typing import cast

import numpy as np

from .. import __version__
from ..config import fingerprint
from ..errors import GcdataError, LayoutError
from ..geometry import surface_distances
from ..imageio import WriteBehind, sweep_temp_files
from ..layout.pairs import PairsDir
from ..layout.render import AssetDir
from ..progressive import CONSISTENCY_CONVENTION, Completion, ProgressiveEngine, StepInput, consistency
from ..seeding import asset_rng
from ..views import View, ViewFiles


class GroundTruthCompletion:
    """The simulator's completion model: returns the rendered ground truth of the step's view."""

    def __init__(self, asset: AssetDir, views: list[View]):
        self.asset = asset
        self.views = {v.name: v for v in views}

    def load(self, name: str) -> Completion:
        v = self.views[name]
        files, cam = cast(ViewFiles, v.files), v.camera  # the render's views have their files
        rgba = self.asset.read_rgba(files)
        depth, mask = self.asset.read_depth(files), self.asset.read_mask(files)
        for rel, arr in ((files.rgb, rgba), (files.depth, depth), (files.mask, mask)):
            if arr.shape[:2] != (cam.height, cam.width):
                raise LayoutError(f"{self.asset.root / rel}: {arr.shape[1]}x{arr.shape[0]} pixels but the camera of "
                                  f"view {name!r} in {self.asset.cameras_path} is {cam.width}x{cam.height}")
        if not np.all(np.isfinite(depth)):
            raise LayoutError(f"{self.asset.root / files.depth}: depth has NaN or infinite values")
        return Completion(rgba[..., :3], depth, mask)

    def complete(self, step: StepInput) -> Completion:
        return self.load(step.view.name)


#: the render layers a simulated view reads (the completion's rgb, depth and mask)
SIMULATE_LAYERS = ("rgb", "depth", "mask")


def loop_views(asset: AssetDir, trajectory: str, random_views: int) -> tuple[View, list[View], list[View]]:
    """The anchor, the ordered step views (the rendered ``trajectory`` after its first view, then up to
    ``random_views`` rendered random views) and every view record, as ``cameras.json`` holds them."""
    views = asset.views()
    asset.check_files(views, SIMULATE_LAYERS, "gcdata simulate")
    traj = sorted((v for v in views if v.trajectory == trajectory), key=lambda v: v.index)
    if len(traj) < 2:
        have = sorted({v.trajectory for v in views})
        raise LayoutError(f"{asset.cameras_path}: no rendered {trajectory} trajectory (has {', '.join(have)}); render "
                          f"with --trajectories {trajectory} random")
    rand = [v for v in views if v.trajectory == "random"][:random_views]
    if len(rand) < random_views:
        raise LayoutError(f"{asset.cameras_path}: {random_views} random views asked for, {len(rand)} rendered")
    return traj[0], traj[1:] + rand, views


def cloud_report(render: AssetDir, render_meta: dict, xyz: np.ndarray, cfg) -> dict:
    """Chamfer (points vs the ground-truth mesh of the render folder, normalised units) and coverage of the final
    cloud. Raises GcdataError when the mesh cannot be read."""
    v, f, _ = render.load_mesh().merged()
    rng = asset_rng(cfg.seed, render_meta["seeding"]["asset_key"], "cloud-report")
    d = surface_distances(xyz.astype(np.float64), (v, f), cfg.report_samples, rng)
    precision, coverage = d.within(cfg.coverage_threshold)
    return {"chamfer": d.chamfer, "pred_to_gt": float(d.pred_to_gt.mean()), "gt_to_pred": float(d.gt_to_pred.mean()),
            "precision": precision, "coverage": coverage, "threshold": cfg.coverage_threshold,
            "coverage_definition": f"fraction of {cfg.report_samples} ground-truth surface samples within "
                                   f"{cfg.coverage_threshold} of a point",
            "samples": cfg.report_samples, "seed": cfg.seed, "mesh": render.mesh_path.name}


def render_identity(render_meta: dict) -> dict:
    """What of a render the pairs depend on (a change re-simulates)."""
    return {"source_sha256": (render_meta.get("source") or {}).get("sha256"),
            "settings_fingerprint": render_meta.get("settings_fingerprint")}


def simulate_asset(render: AssetDir, pairs: PairsDir, cfg) -> dict:
    """Run the loop on one rendered asset and write its pairs; returns its summary (CVCS per step etc.)."""
    t0 = time.perf_counter()
    meta = render.complete_meta()
    anchor, steps, views = loop_views(render, cfg.trajectory, cfg.random_views)
    gt = GroundTruthCompletion(render, views)
    anchor_gt = gt.load(anchor.name)
    engine = ProgressiveEngine(gt, cfg.progressive)
    out = pairs.asset(render.asset_id)
    sweep_temp_files(out.root)  # what a killed run of this asset left
    anchor_paths = out.write_anchor(render, cast(ViewFiles, anchor.files))
    by_name = {v.name: v for v in views}
    lines, stats = [], []

    def record(rec) -> tuple[dict, dict]:
        """Write one step's pair files and score it (runs on the writer thread, beside the next step)."""
        w = rec.warped
        cameras = {"K": rec.view.camera.intrinsics.K.tolist(), "anchor_c2w_opencv": anchor.camera.c2w.tolist(),
                   "target_c2w_opencv": rec.view.camera.c2w.tolist()}
        rel = out.write_step(rec.index, rec.view.name, w.rgb, w.depth, w.mask, {
            "R": rec.R.tolist(), "T": rec.T.tolist(), "convention": "x_target = R @ x_anchor + T (OpenCV camera axes)",
            **cameras}, render, cast(ViewFiles, by_name[rec.view.name].files))
        known = int(w.mask.sum())
        score = consistency(rec.target.rgb, w.rgb, w.mask) if known else None
        d_ok = float(np.mean(np.abs(w.depth[w.mask] - rec.target.depth[w.mask]) < 1e-3)) if known else None
        on_bg = int((w.mask & ~rec.target.mask).sum())
        step_stats = {"step": rec.index, "view": rec.view.name, "azimuth_deg": rec.view.azimuth_deg,
                      "elevation_deg": rec.view.elevation_deg, "known_pixels": known, "cvcs": score,
                      "depth_within_1e-3": d_ok, "known_on_background": on_bg, "merged_pixels": int(rec.merged_mask.sum()),
                      "depth_scale": rec.depth_scale, "depth_shift": rec.depth_shift, "open_hole_pixels": rec.open_hole_px,
                      "clipped_far_pixels": rec.clipped_px, "outliers_removed": rec.outliers_removed,
                      **({"carved_pixels": rec.carved_px} if cfg.progressive.carve_new_points else {}),
                      "points_after": rec.points_after}
        line = {"asset": render.asset_id, "task": "recon", "step": rec.index, "view": rec.view.name,
                **rel, **anchor_paths, "known_pixels": known, "anchor_view": anchor.name,
                "R": rec.R.tolist(), "T": rec.T.tolist(), **cameras, "cvcs": score}
        return step_stats, line

    tasks = cfg.tasks()
    report, warnings = None, []
    if "recon" in tasks:
        # PNG/EXR encoding and scoring release the GIL: the writer thread overlaps them with the next step's warp
        with WriteBehind() as writer:
            futures = [writer.submit(record, rec)
                       for rec in engine.run(anchor, anchor_gt.rgb, anchor_gt.depth, anchor_gt.mask, steps)]
        for f in futures:
            step_stats, line = f.result()
            stats.append(step_stats)
            lines.append(line)
        cloud = engine.cloud
        out.write_cloud(cloud.xyz, cloud.rgb, cloud.normal, cloud.step)
    edits = None
    if "edit" not in tasks and (out.root / "edits").is_dir():  # edits of an earlier run that made them
        import shutil

        shutil.rmtree(out.root / "edits")
    if "edit" in tasks:
        from .edit import simulate_edits

        edits, edit_lines = simulate_edits(render, out, cfg, anchor, steps, gt, anchor_paths, meta)
        lines += edit_lines
    if "recon" in tasks and cfg.report_samples > 0:
        try:
            report = cloud_report(render, meta, cloud.xyz, cfg)
        except GcdataError as e:
            report = {"error": str(e)}
            warnings.append(f"{render.asset_id}: no cloud report: {e}")
    scored = [s for s in stats if s["cvcs"] is not None]
    weights = np.array([s["known_pixels"] for s in scored], dtype=np.float64)
    summary = {
        "status": "complete", "asset_id": render.asset_id, "task": cfg.task,
        "render": render_identity(meta),
        # what the dataset card states of the garment and its render (a pairs folder travels without the render)
        "render_source": meta.get("source"), "render_settings": meta.get("settings"),
        "render_lighting": meta.get("lighting"), "render_versions": meta.get("versions"),
        "anchor": anchor.name, "steps": stats,
        "cvcs_mean": float(np.mean([s["cvcs"] for s in scored])) if scored else None,
        "cvcs_pixel_weighted": float(np.sum(weights * [s["cvcs"] for s in scored]) / weights.sum()) if scored else None,
        "cvcs_convention": CONSISTENCY_CONVENTION, "points": len(engine.cloud) if "recon" in tasks else None,
        "cloud_report": report, "edits": edits,
        "settings": cfg.output_settings(), "settings_fingerprint": fingerprint(cfg.output_settings()),
        "versions": {"gcdata": __version__}, "seed": cfg.seed, "warnings": warnings,
    }
    out.write_pairs(lines)
    out.write_meta(summary)
    summary["seconds"] = time.perf_counter() - t0
    return summary
