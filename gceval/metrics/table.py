"""The metric table: every metric the protocol reports, once -- its key, label, direction, decimals, the tables
that report it, its convention and the function that computes it. The summary's keys and conventions, the
scorer's per-view metrics, the CLI's progress line and the report's tables all read this table (NerfBaselines keeps
its metric facts as data the same way).

To add an image metric: its function ``f(a, b, mask) -> float`` in ``gceval/metrics/`` and one :class:`MetricSpec`
here; the scorer computes it per view (:func:`gceval.metrics.image_metrics`) and a re-run scores it on finished
assets from their saved outputs, without running the method again. A geometry or consistency metric also needs its
value in the scorer's result (:func:`gceval.evaluate.score_outputs`).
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
TABLE_NAMES = ("reconstruction", "nvs")
IMAGE_KINDS = ("image",)


def spec(key: str) -> MetricSpec:
    """The spec of ``key`` (read at call time, so that a table extended at run time is seen everywhere)."""
    for m in METRICS:
        if m.key == key:
            return m
    raise KeyError(f"no metric {key!r} in the metric table (known: {', '.join(m.key for m in METRICS)})")


def image_metric_keys() -> tuple[str, ...]:
    """The image metrics computed per view, in table order."""
    return tuple(m.key for m in METRICS if m.kind in IMAGE_KINDS)


def metric_function(key: str):
    """The function a spec names (``module:function``), imported: an image metric's is called as
    ``f(a, b, mask)`` on two composited float (H, W, 3) images in [0, 1] and returns a float."""
    from importlib import import_module

    module, _, name = spec(key).function.partition(":")
    try:
        return getattr(import_module(module), name)
    except (ImportError, AttributeError) as e:
        raise ImportError(f"metric {key!r}: its function {spec(key).function!r} cannot be imported ({e})") from None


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
    return "-" if value is None else f"{value:.{spec(key).decimals}f}"
