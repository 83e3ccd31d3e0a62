"""The leaderboard's public names, kept at their old import path: the code lives in :mod:`gceval.report`
(statistics, tables, figures, the page); ``from gceval.leaderboard import bootstrap_ci, paired_test, ...`` goes on
working."""
from __future__ import annotations

from .report import (ABLATIONS, DEFAULT_VIEWS, TABLE_TITLES, TABLES, Metric, Run, azimuth_series, bootstrap_ci,
                     build_leaderboard, build_table, caption, csv_text, find_runs, latex, latex_table, leaderboard,
                     load_run, markdown, paired_test, paper_numbers, safe_stem, strict_json, validate_summary,
                     write_reports)
from .report.stats import _protocol_key, apart_reasons, comparability
from .report.tables import CONVENTIONS

#: GarmentCrafter's published numbers (now in gceval/report/paper.json, with the citation)
PAPER = paper_numbers()

__all__ = ["ABLATIONS", "DEFAULT_VIEWS", "TABLE_TITLES", "TABLES", "Metric", "Run", "azimuth_series", "bootstrap_ci",
           "build_leaderboard", "build_table", "caption", "csv_text", "find_runs", "latex", "latex_table",
           "leaderboard", "load_run", "markdown", "paired_test", "paper_numbers", "safe_stem", "strict_json",
           "validate_summary", "write_reports", "PAPER", "CONVENTIONS", "_protocol_key", "apart_reasons",
           "comparability"]
