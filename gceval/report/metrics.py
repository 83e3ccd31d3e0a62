"""The report's tables: which metrics each shows, their labels, directions and decimals -- read from the one
metric table, :mod:`gceval.metrics.table`."""
from __future__ import annotations

from typing import NamedTuple

from ..metrics.table import TABLE_NAMES, table_metrics


class Metric(NamedTuple):
    key: str
    label: str
    direction: int  # +1: higher is better; -1: lower is better
    decimals: int


#: table -> its metrics, in column order
TABLES = {t: [Metric(m.key, m.label, m.direction, m.decimals) for m in table_metrics(t)] for t in TABLE_NAMES}
def table_title(table: str, protocol=None) -> str:
    """A table's title, with the number of views of its protocol (default: GarmentCrafter's 12 and 6)."""
    n = len(protocol.view_sets()[table].angles) if protocol is not None else {"reconstruction": 12, "nvs": 6}[table]
    return {"reconstruction": f"Reconstruction ({n} views; Chamfer and F-score in 3D)",
            "nvs": f"Novel-view synthesis ({n} views)"}[table]


TABLE_TITLES = {t: table_title(t) for t in ("reconstruction", "nvs")}  # the default protocol's
class Ablation(NamedTuple):
    """An ablation table: the runs of ``method`` whose recorded options (``summary.json`` ``method.options``) differ
    in ``option`` alone, labelled by its value -- whatever the runs are named."""

    method: str
    option: str


#: the paper's ablations: the trajectory (zigzag, circular) and its step (30, 60, 90, 120 degrees)
ABLATIONS = {"trajectory": Ablation("ours", "trajectory"), "step": Ablation("ours", "step_deg")}
