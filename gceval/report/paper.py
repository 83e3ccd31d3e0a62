"""GarmentCrafter's published numbers (``paper.json`` beside this file, with its citation): shown in a separate
block, "reported on the authors' test set", never ranked with measured rows."""
from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources

#: the paper tables in the order the reports show them
PAPER_TABLES = ("reconstruction", "nvs", "ablation_trajectory", "ablation_step", "ablation_pnvs")
PAPER_COLUMNS = ("lpips", "psnr", "ssim", "chamfer", "cvcs")


@lru_cache(maxsize=1)
def _load() -> str:
    return resources.files(__package__).joinpath("paper.json").read_text(encoding="utf-8")


def paper_numbers() -> dict:
    """The published numbers: {citation, source, TABLE: [{method|variant, metric: value}]} (a fresh copy)."""
    return json.loads(_load())


def citation_line(paper: dict) -> str:
    c = paper["citation"]
    return f"{c['authors']}. {c['title']}. arXiv:{c['arxiv']}, {c['year']}."


def paper_cells(rows: list[dict], cols) -> list[list[str]]:
    """The values of a paper table as printed: each column with as many decimals as its most precise entry (JSON
    numbers drop trailing zeros: 0.1190 is stored as 0.119); '–' where the paper gives none."""
    def decimals(v) -> int:
        s = repr(float(v))
        return len(s.split(".")[1]) if "." in s and "e" not in s else 0

    dec = {c: max((decimals(r[c]) for r in rows if c in r), default=0) for c in cols}
    return [["–" if c not in r else f"{float(r[c]):.{dec[c]}f}" for c in cols] for r in rows]
