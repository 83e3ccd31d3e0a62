"""`gceval leaderboard`: benchmark reports from any number of `gceval run` results.

* :mod:`.runs` -- reading a run (summary.json validated against its schema), safe file names;
* :mod:`.stats` -- means, bootstrap CIs, ranks on the common subset, paired tests (what a reader can trust is listed
  there);
* :mod:`.tables` -- Markdown, CSV and LaTeX (booktabs) tables, each cell escaped for its format;
* :mod:`.figures` -- matplotlib figures (comparison per asset, error maps, metric against azimuth), PNG and PDF;
* :mod:`.page` / ``templates/`` -- the self-contained HTML page (jinja2), with the 3D viewer of :mod:`.viewer`;
* ``paper.json`` -- GarmentCrafter's published numbers with their citation (:mod:`.paper`), never ranked.
"""
from __future__ import annotations

from pathlib import Path

from .metrics import ABLATIONS, TABLE_TITLES, TABLES, Metric
from .paper import paper_numbers
from .runs import Run, find_runs, load_run, safe_stem, validate_summary
from .stats import azimuth_series, bootstrap_ci, build_leaderboard, build_table, paired_test, strict_json
from .tables import caption, csv_text, latex, latex_table, markdown
from .write import DEFAULT_VIEWS, write_reports

__all__ = ["ABLATIONS", "TABLE_TITLES", "TABLES", "Metric", "paper_numbers", "Run", "find_runs", "load_run",
           "safe_stem", "validate_summary", "azimuth_series", "bootstrap_ci", "build_leaderboard", "build_table",
           "paired_test", "strict_json", "caption", "csv_text", "latex", "latex_table", "markdown", "DEFAULT_VIEWS",
           "write_reports", "leaderboard"]


def leaderboard(paths: list[str | Path], out_dir: str | Path, seed: int = 0, n_boot: int = 2000,
                gt_root: str | Path | None = None, **options) -> dict:
    """Read the runs under ``paths`` and write the reports into ``out_dir``; returns {kind: path}. ``options``: those
    of :func:`write_reports` (views, ci, viewer_asset, figure_assets)."""
    runs = find_runs(paths)
    board = build_leaderboard(runs, seed, n_boot)
    return write_reports(board, runs, out_dir, gt_root, **options)
