"""The metric table: every metric the protocol reports, once -- its key, label, direction, decimals, the tables
that report it, its convention and the function that computes it. The summary's keys and conventions, the
scorer's per-view metrics, the CLI's progress line and the report's tables all read this table (NerfBaselines keeps
its metric facts as data the same way).

To add a metric: its function in ``gceval/metrics/``, one :class:`MetricSpec` here, and its value in the scorer's
result (:func:`gceval.evaluate.evaluate_asset`: an image metric of :data:`IMAGE_KINDS` is computed per view by
:func:`gceval.metrics.image_metrics` from its key).
"""
from __future__ import annotations

from typing import NamedTuple

from .chamfer import CHAMFER_CONVENTION
from .cvcs import CVCS_CONVENTION
from .image import PSNR_CONVENTION, SSIM_CONVENTION
from .lpips import LPIPS_CONVENTION

FSCORE_CONVENTION = ("F-score at the protocol's fscore_threshold (normalised units, strict <): harmonic mean of "
                     "precision (predicted points within the threshold of the ground truth) and recall (ground-truth "
                     "samples within it of the prediction), from the Chamfer distances")


class MetricSpec(NamedTuple):
    key: str  # the summary's key
    label: str  # column label in the reports
    direction: int  # +1: higher is better; -1: lower is better
    decimals: int  # digits printed in the reports
    tables: tuple[str, ...]  # the protocol tables reporting it: reconstruction, nvs
    kind: str  # image (per view, from images), geometry (the 3D outputs), consistency (the input warped)
    function: str  # module:function that computes it
    convention: str  # what exactly is computed (recorded in every summary)


METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("lpips", "LPIPS", -1, 4, ("reconstruction", "nvs"), "image", "gceval.metrics.lpips:LPIPS",
               LPIPS_CONVENTION),
    MetricSpec("psnr", "PSNR", +1, 2, ("reconstruction", "nvs"), "image", "gceval.metrics.image:psnr",
               PSNR_CONVENTION),
    MetricSpec("ssim", "SSIM", +1, 4, ("reconstruction", "nvs"), "image", "gceval.metrics.image:ssim",
               SSIM_CONVENTION),
    MetricSpec("chamfer", "Chamfer", -1, 4, ("reconstruction",), "geometry", "gceval.metrics.chamfer:chamfer",
               CHAMFER_CONVENTION),
    MetricSpec("fscore", "F-score", +1, 4, ("reconstruction",), "geometry", "gceval.metrics.chamfer:chamfer",
               FSCORE_CONVENTION),
    MetricSpec("cvcs", "CVCS", +1, 4, ("nvs",), "consistency", "gceval.metrics.cvcs:cvcs", CVCS_CONVENTION),
)
BY_KEY = {m.key: m for m in METRICS}
TABLE_NAMES = ("reconstruction", "nvs")
IMAGE_KINDS = ("image",)
#: the image metrics computed per view (in table order)
IMAGE_METRICS = tuple(m.key for m in METRICS if m.kind in IMAGE_KINDS)


def table_metrics(table: str) -> tuple[MetricSpec, ...]:
    """The metrics a table reports, in column order."""
    return tuple(m for m in METRICS if table in m.tables)


def table_keys(table: str) -> tuple[str, ...]:
    return tuple(m.key for m in table_metrics(table))


def conventions() -> dict[str, str]:
    """{key: convention} of every metric (the summary's ``protocol.metric_conventions``)."""
    return {m.key: m.convention for m in METRICS}


def format_value(key: str, value) -> str:
    """A value as the CLI prints it: the table's decimals, '-' for none."""
    return "-" if value is None else f"{value:.{BY_KEY[key].decimals}f}"
