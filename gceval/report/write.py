"""Writing the reports of a leaderboard into one folder (nothing outside it: file names are built from run and asset
names through :func:`.runs.safe_stem`, and every path is checked to lie inside the folder)."""
from __future__ import annotations

from pathlib import Path
from typing import cast

from gcdata.engine import Job, Task

from .metrics import TABLES
from .figures import _protocol, azimuth_figure, comparison_figure, error_map_figure, save, thumbnail
from .page import data_uri, html_page
from .runs import Run, child, inside, safe_stem
from .stats import azimuth_series, strict_json
from .tables import csv_text, fmt, latex, markdown
from .viewer import VIEWER_JS, import_map, three_version, viewer_meshes


#: the comparison figures' default views: :func:`default_views` (none named)
DEFAULT_VIEWS: tuple = ()
AZIMUTH_METRICS = (("psnr", "PSNR (dB)"), ("ssim", "SSIM"), ("lpips", "LPIPS"))
_DIRECTION = {m.key: "higher is better" if m.direction > 0 else "lower is better" for m in TABLES["reconstruction"]}


def _gt_root(runs: list[Run], gt_root) -> Path | None:
    if gt_root:
        return Path(gt_root)
    gi = (runs[0].summary.get("inputs") or {}).get("ground_truth")
    return Path(gi) if isinstance(gi, str) and gi else None


def default_views(protocol) -> list[str]:
    """The comparison figures' views when none are named: every other novel view from the second (the default
    protocol's eval6_001, eval6_003, eval6_005: azimuth 60, 180 -- the back -- and 300), all of them when fewer
    than four."""
    names = protocol.nvs.names
    return names[1::2] if len(names) >= 4 else names


def _check_views(runs: list[Run], views) -> list[str]:
    from gcdata.errors import ConfigError

    from ..protocol import protocol_of_summary

    protocol = protocol_of_summary(runs[0].summary)
    if not views:
        return default_views(protocol)
    known = set(protocol.view_names())
    bad = [v for v in views if v not in known]
    if bad:
        raise ConfigError(f"key 'views': {', '.join(bad)} not among the protocol's views ({', '.join(sorted(known))})")
    return list(views)


def write_reports(board: dict, runs: list[Run], out_dir: str | Path, gt_root: str | Path | None = None,
                  views=(), ci: str = "pm", viewer_asset: str | None = None,
                  figure_assets: int | None = None, workers: int = 1, show_progress: bool = False) -> dict:
    """leaderboard.{json,csv,md,tex,html} in ``out_dir`` and the figures (PNG and PDF) in ``out_dir/figures``;
    returns {kind: path}. ``views``: the comparison figures' views (none: :func:`default_views`); ``ci``: LaTeX CI style (pm or brackets);
    ``viewer_asset``: the asset of the 3D viewer (default the first common one); ``figure_assets``: at most this many
    comparison figures (default: one per common asset); ``workers``: processes drawing the per-asset figures
    (:class:`AssetFigures` through the engine; 1: in this process, 0: one per core). An asset whose figures fail
    is left out of the page and named on stderr; the rest of the report is written."""
    from gcdata.imageio import ensure_dir, write_text_atomic

    out = ensure_dir(out_dir)
    figs = ensure_dir(inside(out, out / "figures"))
    common = board["common_assets"]
    gt = _gt_root(runs, gt_root)
    have_gt = gt is not None and gt.is_dir()
    truth = cast(Path, gt)  # read below only where have_gt
    has_truth = lambda a: have_gt and child(truth, a) is not None and (truth / a / "meta.json").is_file()
    views = _check_views(runs, views) if have_gt else []  # (figures are drawn only from a ground truth)
    bg = (board["protocol"] or {}).get("background", "white")
    order = [row["run"] for row in board["tables"]["reconstruction"]["rows"]]
    by_name = {r.name: r for r in runs}
    main_runs = [by_name[n] for n in order if n in by_name]
    figures: dict[str, list] = {"comparisons": [], "azimuth": []}
    md_images = {}
    if have_gt and common and views:
        drawn = [a for a in (common[:figure_assets] if figure_assets else common) if has_truth(a)]
        made = draw_asset_figures(AssetFigures(main_runs, truth, views, bg, out), drawn, workers, show_progress)
        for asset in drawn:  # in the board's order, whichever worker finished first
            if asset not in made:
                continue
            cmp_png, e_png = made[asset]["compare"], made[asset]["errors"]
            figures["comparisons"].append({"asset": asset, "png": data_uri((out / cmp_png).read_bytes()),
                                           "errors": data_uri((out / e_png).read_bytes()) if e_png else None})
            md_images[f"{asset}: input, ground truth, each method"] = cmp_png
            if e_png:
                md_images[f"{asset}: error maps"] = e_png
    for metric, label in AZIMUTH_METRICS:
        series = azimuth_series(main_runs, "reconstruction", metric, common)
        fig = azimuth_figure(series, f"{label}, {_DIRECTION[metric]}", f"Reconstruction {label} against azimuth (mean over {len(common)} "
                                            "assets, 95% band)", "0 = the input view, ±180 = the back",
                             {r.name: f"{r.name} (upper bound)" for r in main_runs if r.upper_bound})
        if fig is not None:
            az = save(fig, inside(out, figs / f"azimuth_{metric}"))
            figures["azimuth"].append({"metric": metric, "png": data_uri(az["png_bytes"])})
            md_images[f"reconstruction {metric} against azimuth"] = f"figures/azimuth_{metric}.png"
    viewer = None
    v_asset = viewer_asset or (common[0] if common else None)
    if v_asset is not None and child(gt or Path("."), v_asset) is not None:
        items, note = viewer_meshes(main_runs, gt if have_gt else None, v_asset)
        viewer = None if not items and not note else {"asset": v_asset, "meshes": items, "note": note, "importmap": import_map() if items else "",
                  "script": VIEWER_JS, "three": three_version()}
    assets = []
    for a in sorted(set().union(*(r.assets for r in runs))):
        thumb = data_uri(_png(thumbnail(truth, a, background=bg, protocol=_protocol(runs)))) if has_truth(a) else None
        cells = []
        for r in runs:
            p, c = r.values["reconstruction"]["psnr"].get(a), r.values["reconstruction"]["chamfer"].get(a)
            cells.append({"text": f"{fmt(p, 2)} / {fmt(c, 4)}" if p is not None or c is not None else "–",
                          "v": repr(p) if p is not None else ""})
        assets.append({"name": a, "thumb": thumb, "cells": cells,
                       "mark": "" if a in common else "not in every run"})
    paths = {k: inside(out, out / f"leaderboard.{k}") for k in ("json", "csv", "md", "tex", "html")}
    write_text_atomic(paths["json"], strict_json(board))
    write_text_atomic(paths["csv"], csv_text(board))
    write_text_atomic(paths["md"], markdown(board, md_images))
    write_text_atomic(paths["tex"], latex(board, ci))
    write_text_atomic(paths["html"], html_page(board, figures, viewer, assets))
    return paths


class AssetFigures(Task):
    """One asset's comparison figure and error maps (PNG and PDF under ``out/figures``), a job of the engine: the
    figures of different assets share nothing, so the report draws them in worker processes (matplotlib and the LPIPS
    maps are single-threaded Python and numpy). Its result names the PNGs, relative to ``out``."""

    verb = "drawn"

    def __init__(self, runs: list[Run], truth: Path, views: list[str], background: str, out: Path):
        self.runs, self.truth, self.views, self.background, self.out = runs, truth, views, background, out

    def run(self, job: Job, progress) -> dict:
        asset, figs = job.key, self.out / "figures"
        stem = safe_stem(asset)
        save(comparison_figure(self.runs, self.truth, asset, self.views, self.background),
             inside(self.out, figs / f"compare_{stem}"))
        e_fig = error_map_figure(self.runs, self.truth, asset, self.views, self.background)
        if e_fig is not None:
            save(e_fig, inside(self.out, figs / f"errors_{stem}"))
        return {"compare": f"figures/compare_{stem}.png",
                "errors": f"figures/errors_{stem}.png" if e_fig is not None else None}


def draw_asset_figures(task: AssetFigures, assets: list[str], workers: int, show_progress: bool) -> dict:
    """{asset: AssetFigures' result} for the assets whose figures were drawn (the engine names each failure on stderr,
    with or without progress)."""
    from gcdata.engine import EngineOptions, run_batch

    jobs = [Job(a, str(task.truth / a)) for a in assets]
    summary = run_batch(jobs, task, EngineOptions(workers=workers, worker_max_jobs=0), task.out / "figures",
                        show_progress=show_progress)
    return summary.results


def _png(image) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", compress_level=6)
    return buf.getvalue()
