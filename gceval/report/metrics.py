"""The report's tables: which metrics each shows, their labels, directions and decimals (the summary's keys)."""
from __future__ import annotations

from typing import NamedTuple


class Metric(NamedTuple):
    key: str
    label: str
    direction: int  # +1: higher is better; -1: lower is better
    decimals: int


#: table -> its metrics, in column order
TABLES = {
    "reconstruction": [Metric("lpips", "LPIPS", -1, 4), Metric("psnr", "PSNR", +1, 2), Metric("ssim", "SSIM", +1, 4),
                       Metric("chamfer", "Chamfer", -1, 4), Metric("fscore", "F-score", +1, 4)],
    "nvs": [Metric("lpips", "LPIPS", -1, 4), Metric("psnr", "PSNR", +1, 2), Metric("ssim", "SSIM", +1, 4),
            Metric("cvcs", "CVCS", +1, 4)],
}
TABLE_TITLES = {"reconstruction": "Reconstruction (12 views; Chamfer and F-score in 3D)",
                "nvs": "Novel-view synthesis (6 views)"}
#: the ablation tables, built from runs named as `gceval run` names them (``ours`` is zigzag at 60 degrees)
ABLATIONS = {"trajectory": [("zigzag", "ours"), ("circular", "ours-circular")],
             "step": [("30", "ours-step30"), ("60", "ours"), ("90", "ours-step90"), ("120", "ours-step120")]}
