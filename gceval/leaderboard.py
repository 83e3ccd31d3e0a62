"""The leaderboard's public names, kept at their old import path: the code lives in :mod:`gceval.report`
(statistics, tables, figures, the page); ``from gceval.leaderboard import bootstrap_ci, paired_test, ...`` goes on
working."""
from __future__ import annotations

from .report import *  # noqa: F401,F403  (the re-export is this module's purpose)
from .report import __all__  # noqa: F401
from .report.paper import paper_numbers as _paper_numbers
from .report.stats import _protocol_key  # noqa: F401
from .report.tables import CONVENTIONS  # noqa: F401

#: GarmentCrafter's published numbers (now in gceval/report/paper.json, with the citation)
PAPER = _paper_numbers()
