"""The leaderboard's figures, with matplotlib (static PNG and PDF for papers; the PNG is embedded in the page):

* a comparison figure per asset: the input | the ground truth | each method, at chosen views, every tile cropped to
  the garment (one crop per view, the same for every column), labelled with the view's angles and that view's
  PSNR / LPIPS;
* error maps per asset: per-pixel colour error and LPIPS's spatial map, per method and view, with a colour bar per
  kind (one scale for every method, so maps compare);
* metric against azimuth, per run, with the 95% bootstrap band over assets;
* cropped thumbnails for the per-asset table.

Images are the stored sRGB files composited over the protocol background, as they were scored.
"""
from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gcdata.drawing import crop, crop_box
from gcdata.imageio import composite_over, read_png

from .runs import Run

DPI = 120
#: a tile's edge in the comparison figures, inches (at DPI: 168 px)
TILE_IN = 1.4
#: a tile's longest side before matplotlib places it, px: its size in the PNG (the PDF's, at 100 dpi, is smaller)
TILE_PX = round(TILE_IN * DPI)
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


class AssetViews:
    """One asset's images at the protocol views: the ground truth and each run's, as the scorer saw them."""

    def __init__(self, gt_root: Path, asset: str, background: str = "white", protocol=None):
        from gcdata.layout.render import AssetDir

        from ..evaluate import protocol_views
        from ..protocol import DEFAULT_PROTOCOL, PROTOCOLS

        self.gt = AssetDir(Path(gt_root) / asset)
        self.asset, self.background = asset, background
        self.protocol = protocol or PROTOCOLS[DEFAULT_PROTOCOL]
        inp, e12, e6 = protocol_views(self.gt, self.protocol)
        self.input_view = inp
        self.views = {v.name: v for v in e12 + e6}

    def rgba(self, path: Path) -> np.ndarray:
        return read_png(path).astype(np.float64) / 255.0

    def on_background(self, rgba: np.ndarray) -> np.ndarray:
        if rgba.shape[2] == 3:
            return rgba
        return composite_over(rgba, self.background)

    def truth(self, view: str) -> np.ndarray:
        return self.rgba(self.gt.root / self.views[view].files.rgb)

    def input(self) -> np.ndarray:
        return self.rgba(self.gt.root / self.input_view.files.rgb)

    def method(self, run: Run, view: str) -> np.ndarray | None:
        """The run's image at ``view``: its synthesized novel view where it made one, else its mesh's render."""
        from ..results import RunDir

        res = RunDir(run.root).asset(self.asset)
        nvs = (run.summary["assets"].get(self.asset) or {}).get("nvs") or {}
        p = res.nvs_path(view) if self.protocol.table_of(view) == "nvs" and nvs.get("source") == "synthesized" else \
            res.render_path(view)
        return self.rgba(p) if p.is_file() else None

    def box(self, view: str, runs: Sequence[Run] = ()) -> tuple[int, int, int, int]:
        """The crop of ``view``: around the ground truth's silhouette there and the runs' images of it."""
        alphas = [self.truth(view)[..., 3]]
        for r in runs:
            m = self.method(r, view)
            if m is not None and m.shape[2] == 4:
                alphas.append(m[..., 3])
        return crop_box(alphas)


def _protocol(runs: list[Run]):
    from ..protocol import protocol_of_summary

    return protocol_of_summary(runs[0].summary) if runs else None


def view_scores(run: Run, asset: str, view: str) -> dict:
    """That view's per-view metrics of ``run`` ({psnr, lpips, ...}; empty if it has none)."""
    a = run.summary["assets"].get(asset) or {}
    from ..protocol import protocol_of_summary

    table = protocol_of_summary(run.summary).table_of(view) or "reconstruction"
    return ((a.get(table) or {}).get("per_view") or {}).get(view) or {}


def view_angles(run: Run, view: str) -> tuple[float, float] | None:
    views = (run.summary.get("protocol") or {}).get("views") or {}
    for kind in ("reconstruction", "nvs"):
        for v in views.get(kind) or []:
            if v.get("name") == view:
                return float(v["azimuth_deg"]), float(v["elevation_deg"])
    return None


def _label(view: str, angles) -> str:
    return f"{view}\naz {angles[0]:g}°, el {angles[1]:g}°" if angles else view


def _metric_line(s: dict) -> str:
    """A view's PSNR and LPIPS under its tile: those of the two the view was scored with (a protocol may report
    one only); PSNR recorded as null is an identical image (infinite)."""
    lines = []
    if "psnr" in s:
        lines.append(f"PSNR {'∞' if s['psnr'] is None else format(s['psnr'], '.2f')} dB")
    if s.get("lpips") is not None:
        lines.append(f"LPIPS {s['lpips']:.3f}")
    return "\n".join(lines) or "–"


def comparison_figure(runs: list[Run], gt_root: Path, asset: str, views: list[str], background: str = "white"):
    """input | ground truth | each run, one row per view in ``views``; a matplotlib Figure."""
    plt = _plt()
    av = AssetViews(gt_root, asset, background, _protocol(runs))
    cols = 2 + len(runs)
    fig, axes = plt.subplots(len(views), cols, figsize=(TILE_IN * cols + 0.6, (TILE_IN + 0.5) * len(views) + 0.6),
                             squeeze=False, layout="constrained")
    tiles: list[tuple[str, np.ndarray | None, str | None]]  # (title, image, metric line)
    for i, view in enumerate(views):
        box = av.box(view, runs)
        angles = view_angles(runs[0], view)
        inp = av.input_view
        tiles = [(f"input\naz {inp.azimuth_deg:g}°, el {inp.elevation_deg:g}°" if i == 0 else "",
                  av.input() if i == 0 else None, None),
                 ("ground truth" if i == 0 else "", av.truth(view), None)]
        tiles += [(r.name if i == 0 else "", av.method(r, view), _metric_line(view_scores(r, asset, view)))
                  for r in runs]
        for j, (title, img, scores) in enumerate(tiles):
            ax = axes[i, j]
            ax.set_xticks([]), ax.set_yticks([])
            for s in ax.spines.values():
                s.set_color("#999")
            if img is None:
                ax.axis("off")
                if j == 0 and title:
                    ax.set_title(title, fontsize=9)
                continue
            own = crop_box([img[..., 3]]) if j == 0 else box  # the input is another view: its own crop
            ax.imshow(tile_image(crop(av.on_background(img), own)), interpolation="lanczos")
            if title:
                ax.set_title(title, fontsize=9)
            if scores:
                ax.set_xlabel(scores, fontsize=8)
            if j == 1:
                ax.set_ylabel(_label(view, angles), fontsize=8.5)
    fig.suptitle(f"{asset}: the input, the ground truth and each method (tiles cropped to the garment)", fontsize=10)
    return fig


def tile_image(rgb: np.ndarray, px: int = TILE_PX, grow: bool = False) -> np.ndarray:
    """A cropped tile (float RGB in [0, 1]) shrunk with Lanczos so that its longest side is ``px``, as uint8 RGB
    (``grow``: a smaller one is enlarged to it too).

    matplotlib resamples every image it draws at each save (PNG and PDF) with a kernel as wide as the shrink, which
    was half of the report's figure time for 400 px crops; shrunk once here, its resampling is near the identity.
    A tile already at most ``px`` is only quantised (as matplotlib would)."""
    from PIL import Image

    u8 = np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)
    h, w = u8.shape[:2]
    if max(h, w) == px or (max(h, w) < px and not grow):
        return u8
    size = (max(1, round(w * px / max(h, w))), max(1, round(h * px / max(h, w))))
    return np.asarray(Image.fromarray(u8).resize(size, Image.Resampling.LANCZOS))


def error_maps(runs: list[Run], gt_root: Path, asset: str, views: list[str], background: str = "white") -> dict:
    """{(run, view): (colour error (H, W) in [0, 1], LPIPS spatial map (H, W))}, cropped like the comparison."""
    from ..metrics import default_lpips
    from ..metrics.lpips import spatial_map

    av = AssetViews(gt_root, asset, background, _protocol(runs))
    model = default_lpips()
    out = {}
    for view in views:
        box = av.box(view, runs)
        truth = av.on_background(av.truth(view))
        for r in runs:
            img = av.method(r, view)
            if img is None:
                continue
            pred = av.on_background(img)
            colour = np.linalg.norm(pred - truth, axis=-1) / np.sqrt(3.0)  # RGB distance, 1 = white vs black
            out[(r.name, view)] = (crop(colour, box), crop(spatial_map(pred, truth, model), box))
    return out


def error_map_figure(runs: list[Run], gt_root: Path, asset: str, views: list[str], background: str = "white"):
    """Two panels, per-pixel colour error and the LPIPS spatial map: a row per run, a column per view, each panel on
    one colour scale (with its colour bar) so that runs compare."""
    plt = _plt()
    maps = error_maps(runs, gt_root, asset, views, background)
    if not maps:
        return None
    lp_max = max(float(np.quantile(m[1], 0.995)) for m in maps.values()) or 1.0
    n = len(views)
    fig = plt.figure(figsize=(2 * (TILE_IN * n + 0.9) + 0.4, (TILE_IN + 0.2) * len(runs) + 1.0), layout="constrained")
    panels = fig.subfigures(1, 2, wspace=0.04)
    kinds = (("per-pixel colour error (RGB distance / √3)", "magma", 1.0), ("LPIPS spatial map", "viridis", lp_max))
    for j, (panel, (kind, cmap, vmax)) in enumerate(zip(panels, kinds)):
        axes = panel.subplots(len(runs), n, squeeze=False)
        im = None
        for i, r in enumerate(runs):
            for k, view in enumerate(views):
                ax = axes[i, k]
                ax.set_xticks([]), ax.set_yticks([])
                m = maps.get((r.name, view))
                if m is None:
                    ax.axis("off")
                    continue
                im = ax.imshow(m[j], cmap=cmap, vmin=0.0, vmax=vmax, interpolation="nearest")
                if i == 0:
                    angles = view_angles(r, view)
                    ax.set_title(f"az {angles[0]:g}°, el {angles[1]:g}°" if angles else view, fontsize=8.5)
                if k == 0:
                    ax.set_ylabel(r.name, fontsize=9)
        panel.suptitle(kind, fontsize=9.5)
        if im is not None:
            cb = panel.colorbar(im, ax=axes, shrink=0.85, aspect=25)
            cb.ax.tick_params(labelsize=7.5)
    fig.suptitle(f"{asset}: where each method differs from the ground truth", fontsize=10)
    return fig


def azimuth_figure(series: dict, ylabel: str, title: str, note: str, labels: dict | None = None):
    """Metric against azimuth per run: the mean line and its 95% bootstrap band over assets; ``labels``: legend
    text per run name (default the name)."""
    plt = _plt()
    labels = labels or {}
    if not series:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 3.4))
    for i, (name, pts) in enumerate(series.items()):
        c = COLOURS[i % len(COLOURS)]
        az, mean, lo, hi = (np.array(x) for x in zip(*pts))
        ax.fill_between(az, lo, hi, color=c, alpha=0.18, linewidth=0)
        ax.plot(az, mean, "-o", color=c, markersize=3.5, linewidth=1.6, label=labels.get(name, name))
    ax.set_xlabel(f"azimuth, degrees ({note})", fontsize=9)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.set_title(title, fontsize=10)
    ax.set_xticks(sorted({x for pts in series.values() for x, *_ in pts}))
    ax.tick_params(labelsize=8)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
    fig.tight_layout()
    return fig


def thumbnail(gt_root: Path, asset: str, size: int = 160, background: str = "white", protocol=None) -> np.ndarray:
    """The asset's input view cropped to the garment, ``size`` px square, uint8 RGB."""
    av = AssetViews(gt_root, asset, background, protocol)
    img = av.input()
    return tile_image(crop(av.on_background(img), crop_box([img[..., 3]])), size, grow=True)


def save(fig, stem: Path) -> dict:
    """The figure as STEM.png and STEM.pdf (no timestamps: same figure, same bytes); returns {png, pdf, png_bytes}."""
    from gcdata.imageio import write_bytes_atomic

    plt = _plt()
    out: dict[str, Any] = {}
    for ext, kw in (("png", {"dpi": DPI, "metadata": {"Software": None}}),
                    ("pdf", {"metadata": {"CreationDate": None, "Producer": None, "Creator": None}})):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, facecolor="white", **kw)
        write_bytes_atomic(stem.with_suffix(f".{ext}"), buf.getvalue())
        out[ext] = stem.with_suffix(f".{ext}")
        if ext == "png":
            out["png_bytes"] = buf.getvalue()
    plt.close(fig)
    return out
