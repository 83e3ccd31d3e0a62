"""`gcdata simulate`: rendered ground truth -> progressive-reconstruction training pairs.

Replays the progressive loop (:mod:`gcdata.progressive`) with the ground truth as the completion model and writes,
per asset and step, the image pair ((I'_i, I_0, R_i, T_i) -> I_i) and the depth pair ((D'_i, I_i) -> D_i), plus
one line per pair in ``PAIRS/index.jsonl`` (see :mod:`gcdata.layout` for the files).
"""
from __future__ import annotations

import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from .batch import BatchSummary
from .config import CONFIG_DIR, fingerprint, load_config, to_dict
from .imageio import ImageReadError
from .layout import AssetDir, LayoutError, PairsDir, read_json
from .progressive import Completion, ProgressiveConfig, ProgressiveEngine, StepInput, View
from .trajectory import circular, zigzag_azimuths


@dataclass
class SimulateConfig:
    """Keys of ``configs/simulate.yaml`` (every `gcdata simulate` flag maps to one of them)."""

    task: str = "recon"
    trajectory: str = "zigzag"  # zigzag or circular, taken from the rendered views at 0 degrees elevation
    step_deg: float = 60.0
    random_views: int = 4  # rendered random views processed after the trajectory (at most as many as rendered)
    seed: int = 0  # seeds the surface samples of the coverage/Chamfer report
    force: bool = False
    report_samples: int = 50_000  # surface samples for the final Chamfer / coverage report (0: no report)
    coverage_threshold: float = 0.01
    progressive: ProgressiveConfig = field(default_factory=ProgressiveConfig)

    def validate(self) -> None:
        if self.task != "recon":
            raise ValueError(f"key 'task': only 'recon' is available, got {self.task!r}")
        if self.trajectory not in ("zigzag", "circular"):
            raise ValueError(f"key 'trajectory': must be 'zigzag' or 'circular', got {self.trajectory!r}")
        if self.random_views < 0:
            raise ValueError(f"key 'random_views': must be >= 0, got {self.random_views}")


def load_simulate_config(path=None, overrides: dict | None = None) -> SimulateConfig:
    return load_config(SimulateConfig, path if path is not None else CONFIG_DIR / "simulate.yaml", overrides)


class GroundTruthCompletion:
    """The simulator's completion model: returns the rendered ground truth of the step's view."""

    def __init__(self, asset: AssetDir, views_by_name: dict[str, dict]):
        self.asset = asset
        self.views = views_by_name

    def load(self, name: str) -> Completion:
        v = self.views[name]
        files, cam = v["files"], v["camera"]
        rgba = self.asset.read_rgba(files)
        depth, mask = self.asset.read_depth(files), self.asset.read_mask(files)
        for rel, arr in ((files.rgb, rgba), (files.depth, depth), (files.mask, mask)):
            if arr.shape[:2] != (cam.height, cam.width):
                raise LayoutError(f"{self.asset.root / rel}: {arr.shape[1]}x{arr.shape[0]} pixels but the camera of "
                                  f"view {name!r} in {self.asset.cameras_path} is {cam.width}x{cam.height}")
        return Completion(rgba[..., :3], depth, mask)

    def complete(self, step: StepInput) -> Completion:
        return self.load(step.view.name)


def trajectory_views(asset: AssetDir, cfg: SimulateConfig) -> tuple[View, list[View], dict[str, dict]]:
    """Anchor, the ordered step views and the raw view records of a rendered asset (LayoutError if any is missing)."""
    views = asset.views()
    by_name = {v["name"]: v for v in views}
    for v in views:  # decoding errors surface, named, when each view is read
        for rel in v["files"].to_dict().values():
            if not (asset.root / rel).is_file():
                raise LayoutError(f"{asset.root / rel}: file not found (view {v['name']!r} of {asset.cameras_path})")

    def find(az: float, el: float) -> dict:
        for v in views:
            if v["trajectory"] != "random" and abs(((v["azimuth_deg"] - az) + 180) % 360 - 180) < 1e-6 \
                    and abs(v["elevation_deg"] - el) < 1e-6:
                return v
        raise LayoutError(f"{asset.cameras_path}: no rendered view at azimuth {az:g}, elevation {el:g} needed by "
                          f"the {cfg.trajectory} trajectory (render with --trajectories {cfg.trajectory})")

    if cfg.trajectory == "zigzag":
        azimuths = zigzag_azimuths(cfg.step_deg)
    else:
        azimuths = [v.azimuth_deg for v in circular(cfg.step_deg)]
    chosen = [find(az, 0.0) for az in azimuths]
    rand = [v for v in views if v["trajectory"] == "random"][: cfg.random_views]
    if len(rand) < cfg.random_views:
        raise LayoutError(f"{asset.cameras_path}: {cfg.random_views} random views asked for, {len(rand)} rendered")

    def to_view(v: dict) -> View:
        return View(v["name"], v["camera"], float(v["azimuth_deg"]), float(v["elevation_deg"]), v["trajectory"])

    return to_view(chosen[0]), [to_view(v) for v in chosen[1:] + rand], by_name


def simulate_asset(render_asset: AssetDir, pairs: PairsDir, cfg: SimulateConfig) -> dict:
    """Run the loop on one rendered asset and write its pairs; returns its summary (CVCS per step etc.)."""
    from gceval.metrics.cvcs import CVCS_CONVENTION, cvcs

    t0 = time.perf_counter()
    meta = render_asset.meta()
    if meta.get("status") != "complete":
        raise LayoutError(f"{render_asset.meta_path}: asset render is not complete")
    anchor, steps, by_name = trajectory_views(render_asset, cfg)
    gt = GroundTruthCompletion(render_asset, by_name)
    anchor_gt = gt.load(anchor.name)
    engine = ProgressiveEngine(gt, cfg.progressive)
    out = pairs.asset(render_asset.asset_id)
    lines, stats = [], []
    anchor_files = by_name[anchor.name]["files"]
    def record(rec) -> tuple[dict, dict]:
        """Write one step's pair files and score it (runs on the writer thread, beside the next step)."""
        w = rec.warped
        target_files = by_name[rec.view.name]["files"]
        rel = out.write_step(rec.index, rec.view.name, w.rgb, w.depth, w.mask, {
            "R": rec.R.tolist(), "T": rec.T.tolist(), "convention": "x_target = R @ x_anchor + T (OpenCV camera axes)",
            "anchor_c2w_opencv": anchor.camera.c2w.tolist(), "target_c2w_opencv": rec.view.camera.c2w.tolist(),
            "K": rec.view.camera.intrinsics.K.tolist()})
        known = int(w.mask.sum())
        score = cvcs(rec.target.rgb, w.rgb, w.mask) if known else None
        d_ok = float(np.mean(np.abs(w.depth[w.mask] - rec.target.depth[w.mask]) < 1e-3)) if known else None
        on_bg = int((w.mask & ~rec.target.mask).sum())
        step_stats = {"step": rec.index, "view": rec.view.name, "azimuth_deg": rec.view.azimuth_deg,
                      "elevation_deg": rec.view.elevation_deg, "known_pixels": known, "cvcs": score,
                      "depth_within_1e-3": d_ok, "known_on_background": on_bg, "merged_pixels": int(rec.merged_mask.sum()),
                      "depth_scale": rec.depth_scale, "depth_shift": rec.depth_shift, "open_hole_pixels": rec.open_hole_px,
                      "clipped_far_pixels": rec.clipped_px, "outliers_removed": rec.outliers_removed,
                      "points_after": rec.points_after}
        line = {"asset": render_asset.asset_id, "task": cfg.task, "step": rec.index, "view": rec.view.name,
                **rel, "known_pixels": known,
                "anchor_rgb": pairs.rel(render_asset.root / anchor_files.rgb),
                "anchor_view": anchor.name,
                "target_rgb": pairs.rel(render_asset.root / target_files.rgb),
                "target_depth": pairs.rel(render_asset.root / target_files.depth),
                "target_mask": pairs.rel(render_asset.root / target_files.mask),
                "R": rec.R.tolist(), "T": rec.T.tolist(), "cvcs": score}
        return step_stats, line

    # PNG/EXR encoding and scoring release the GIL: one writer thread overlaps them with the next step's warp
    with ThreadPoolExecutor(max_workers=1) as writer:
        futures = [writer.submit(record, rec)
                   for rec in engine.run(anchor, anchor_gt.rgb, anchor_gt.depth, anchor_gt.mask, steps)]
        for f in futures:
            step_stats, line = f.result()
            stats.append(step_stats)
            lines.append(line)
    cloud = engine.cloud
    out.write_cloud(cloud.xyz, cloud.rgb, cloud.normal, cloud.step)
    report = None
    if cfg.report_samples > 0:
        report = cloud_report(meta, cloud.xyz, cfg)
    scored = [s for s in stats if s["cvcs"] is not None]
    weights = np.array([s["known_pixels"] for s in scored], dtype=np.float64)
    summary = {
        "status": "complete", "asset_id": render_asset.asset_id, "task": cfg.task, "render": str(render_asset.root),
        "anchor": anchor.name, "steps": stats,
        "cvcs_mean": float(np.mean([s["cvcs"] for s in scored])) if scored else None,
        "cvcs_pixel_weighted": float(np.sum(weights * [s["cvcs"] for s in scored]) / weights.sum()) if scored else None,
        "cvcs_convention": CVCS_CONVENTION, "points": len(cloud), "cloud_report": report,
        "settings": to_dict(cfg), "settings_fingerprint": fingerprint(settings_for_fingerprint(cfg)),
        "versions": {"gcdata": __version__}, "seed": cfg.seed,
    }
    out.write_pairs(lines)
    out.write_meta(summary)
    summary["seconds"] = time.perf_counter() - t0
    return summary


def settings_for_fingerprint(cfg: SimulateConfig) -> dict:
    d = to_dict(cfg)
    d.pop("force")
    return d


def cloud_report(render_meta: dict, xyz: np.ndarray, cfg: SimulateConfig) -> dict | None:
    """Chamfer (points vs the ground-truth mesh, normalised units) and coverage of the final cloud."""
    from gceval.metrics.chamfer import chamfer

    from .assets import AssetError
    from .normalize import asset_rng, load_normalised_asset

    try:
        v, f, _ = load_normalised_asset(render_meta).merged()
    except AssetError as e:
        return {"error": f"ground-truth mesh unavailable: {e}"}
    rng = asset_rng(cfg.seed, render_meta["asset_id"], "cloud-report")
    r = chamfer(xyz.astype(np.float64), (v, f), samples=cfg.report_samples, rng=rng, threshold=cfg.coverage_threshold)
    r["coverage"] = r["recall"]
    r["coverage_definition"] = f"fraction of {cfg.report_samples} surface samples within {cfg.coverage_threshold} of a point"
    r["seed"] = cfg.seed
    return r


def _summary_line(aid: str, r: dict) -> str | None:
    if r.get("cvcs_mean") is None:
        return None
    rep = r.get("cloud_report") or {}
    cov = f", chamfer {rep['chamfer']:.4f}, coverage {rep['coverage']:.3f}" if "chamfer" in rep else ""
    return f"{len(r['steps'])} steps, CVCS {r['cvcs_mean']:.4f}{cov}"


def simulate_dataset(render_dir: Path, out_dir: Path, cfg: SimulateConfig, show_progress: bool = True) -> BatchSummary:
    """Simulate every complete asset of a rendered dataset; failures are reported, never raised."""
    from tqdm import tqdm

    t0 = time.perf_counter()
    render_dir, out_dir = Path(render_dir), Path(out_dir)
    summary = BatchSummary(out_dir, "simulated", detail=_summary_line)
    pairs = PairsDir(out_dir)
    if not (render_dir / "index.json").is_file():
        summary.failed["(input)"] = f"{render_dir}: not a rendered dataset (no index.json; run `gcdata render` first)"
        return summary
    assets = sorted(p.parent for p in render_dir.glob("*/cameras.json")) + sorted(
        p.parent for p in render_dir.glob("*/meta.json") if not (p.parent / "cameras.json").exists())
    index = read_json(render_dir / "index.json")
    for aid, entry in sorted(index.get("assets", {}).items()):
        if entry.get("status") != "complete":
            summary.failed[aid] = f"render failed: {entry.get('reason', 'unknown')}"
    fp = fingerprint(settings_for_fingerprint(cfg))
    bar = tqdm(assets, desc="simulate", unit="asset", disable=not show_progress, file=sys.stderr)
    for adir_path in bar:
        adir = AssetDir(adir_path)
        aid = adir.asset_id
        done = pairs.asset(aid)
        if not cfg.force and done.is_complete() and done.meta().get("settings_fingerprint") == fp:
            summary.skipped.append(aid)
            summary.results[aid] = done.meta()
            continue
        try:
            r = simulate_asset(adir, pairs, cfg)
            summary.done.append(aid)
            summary.results[aid] = r
        except (LayoutError, ImageReadError, ValueError) as e:
            summary.failed[aid] = str(e)
            tqdm.write(f"FAILED {aid}: {e}", file=sys.stderr)
    pairs.write_index(sorted(summary.results))
    summary.seconds = time.perf_counter() - t0
    return summary
