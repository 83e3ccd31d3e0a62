"""Contact sheets of simulated pairs: one row per step -- warped image, known mask, warped depth, anchor, ground truth;
for an edit, first the full garment, G' and the removed region, then per step the conditions and the edit region."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .drawing import GAP, colormap, colour_bar, crop, crop_box, text, tile, to_rgb8
from .imageio import read_exr_channel, read_png, write_png
from .layout.pairs import PairAssetDir
from .layout.render import DEPTH_CHANNEL

TILE = 192
LABEL_H = 22  # a row's label line
HEAD_H = 24  # the column headers


def _tile(a: np.ndarray) -> Image.Image:
    return tile(a, TILE)


def _on_white(rgba: np.ndarray) -> np.ndarray:
    return to_rgb8(rgba)


def depth_range(*depths: np.ndarray) -> tuple[float, float]:
    """The 1st and 99th percentiles of the foreground (depth > 0) of ``depths``: one colour scale for a row."""
    fg = np.concatenate([d[d > 0].ravel() for d in depths])
    if fg.size == 0:
        return 0.0, 1.0
    lo, hi = np.quantile(fg, [0.01, 0.99])
    return float(lo), float(max(hi, lo + 1e-6))


def _depth_vis(d: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Depth through viridis over [lo, hi] (near dark, far bright); no depth (0) white."""
    return colormap(d, lo, hi, valid=d > 0, cmap="viridis")


def _angles(c2w) -> str:
    """Azimuth and elevation of a camera looking at the garment centre (the frame's origin; docs/conventions.md:
    azimuth 0 sees the front from +Z, positive towards +X)."""
    c = np.asarray(c2w, np.float64)[:3, 3]
    az = np.degrees(np.arctan2(c[0], c[2]))
    el = np.degrees(np.arcsin(np.clip(c[1] / max(np.linalg.norm(c), 1e-12), -1, 1)))
    return f"az {az:.0f}°  el {el:.0f}°"


def _farthest_from_front(lines: list[dict]) -> dict:
    """The pair line whose camera looks most against the anchor's (the garment seen from behind)."""
    fwd = np.asarray(lines[0]["anchor_c2w_opencv"])[:3, 2]
    return min(lines, key=lambda l: float(np.asarray(l["target_c2w_opencv"])[:3, 2] @ fwd))


def _overlay(rgba: np.ndarray, region: np.ndarray) -> np.ndarray:
    """The image on white with ``region`` tinted red."""
    im = _on_white(rgba).astype(np.float32)
    im[region] = 0.45 * im[region] + 0.55 * np.array([230.0, 30.0, 30.0])
    return im.astype(np.uint8)


def _view_file(adir: PairAssetDir, sub: str, view) -> Path:
    """``ASSET/SUB/VIEW.png`` for a view name read from pairs.jsonl, confined to the asset's folder."""
    from .paths import confine

    return confine(adir.root, f"{sub}/{view}.png", f"{adir.pairs_path}: view")


def contact_sheet(pair_asset_dir: str | Path, out: str | Path | None = None, edit: str | None = None) -> Path:
    """Write a PNG contact sheet of every reconstruction step of one simulated asset, or of one ``edit`` (its id,
    ``e0``...); returns its path. Each row: its step, view and angles, then the tiles under their column headers,
    cropped to the garment (one crop per row), the two depths on one colour scale with its colour bar."""
    from .layout import read_json

    d = Path(pair_asset_dir)
    adir = PairAssetDir(d.parent, d.name)
    if edit is None:
        lines = [l for l in adir.pairs() if l.get("task", "recon") == "recon"]
        cols = ["warped I'", "known mask", "warped depth", "anchor", "ground truth", "gt depth"]
    else:
        lines = [l for l in adir.pairs() if l.get("edit") == edit]
        cols = ["conditions I''", "known mask", "conditions D''", "edit region", "ground truth", "gt depth"]
    if not lines:
        from .errors import LayoutError

        raise LayoutError(f"{adir.pairs_path}: no {'reconstruction' if edit is None else 'edit ' + edit} pairs")
    bar_w = colour_bar(TILE, 0.0, 1.0, "depth").width
    width = (TILE + GAP) * len(cols) + bar_w
    row_h = LABEL_H + TILE + GAP
    top = 0 if edit is None else LABEL_H + HEAD_H + TILE + 2 * GAP
    sheet = Image.new("RGB", (width, top + HEAD_H + row_h * len(lines)), "white")
    draw = ImageDraw.Draw(sheet)
    if edit is not None:
        edir = d / "edits" / edit
        rec = read_json(edir / "edit.json")["summary"]
        anchor = read_png(adir.line_path(lines[0], "anchor_rgb"))
        region = read_png(_view_file(adir, f"edits/{edit}/region", lines[0]["anchor_view"])) > 127
        back = _farthest_from_front(lines)
        where = rec["region"].get("source", rec["region"].get("shape"))
        text(draw, (4, 2), f"edit {edit}: {rec['kind']} ({where} {rec['region'].get('label', '')}), "
                           f"{rec['removed_faces']} faces, {100 * rec['visible_fraction']:.0f}% of the front view",
             14, bold=True)
        front = read_png(_view_file(adir, f"edits/{edit}/known/rgb", lines[0]["anchor_view"]))
        behind = read_png(_view_file(adir, f"edits/{edit}/known/rgb", back["view"]))
        box = crop_box([anchor[..., 3]])
        tops = [("full garment", _on_white(anchor)), ("removed region", _overlay(anchor, region)),
                ("G' front", _on_white(front)), (f"G' {back['view']}", _on_white(behind))]
        for j, (name, t) in enumerate(tops):
            text(draw, (j * (TILE + GAP) + 2, LABEL_H + 2), name, 13)
            sheet.paste(_tile(crop(t, box) if t.shape[:2] == anchor.shape[:2] else t),
                        (j * (TILE + GAP), LABEL_H + HEAD_H))
    for j, c in enumerate(cols):
        text(draw, (j * (TILE + GAP) + 2, top + 3), c, 14, bold=True)
    for i, l in enumerate(lines):
        y = top + HEAD_H + i * row_h
        cv = l.get("cvcs")
        text(draw, (4, y + 2), f"step {l['step']}: {l['view']} ({_angles(l['target_c2w_opencv'])}), from "
                               f"{l.get('anchor_view', '?')}; known {l.get('known_pixels', 0)} px"
                               + (f"; CVCS {cv:.4f}" if cv is not None else ""), 13)
        target = read_png(adir.line_path(l, "target_rgb"))
        anchor_rgba = read_png(adir.line_path(l, "anchor_rgb"))
        warped_depth = read_exr_channel(adir.line_path(l, "warped_depth"), DEPTH_CHANNEL)
        target_depth = read_exr_channel(adir.line_path(l, "target_depth"), DEPTH_CHANNEL)
        lo, hi = depth_range(warped_depth, target_depth)
        box = crop_box([target[..., 3], warped_depth])
        tiles = [
            _on_white(read_png(adir.line_path(l, "warped_rgb"))),
            read_png(adir.line_path(l, "known_mask")),
            _depth_vis(warped_depth, lo, hi),
            _on_white(anchor_rgba) if edit is None else _overlay(target, read_png(adir.line_path(l, "edit_mask")) > 127),
            _on_white(target),
            _depth_vis(target_depth, lo, hi),
        ]
        for j, t in enumerate(tiles):
            # the anchor is another view: its own crop; every other tile is of the target view
            b = crop_box([anchor_rgba[..., 3]]) if (j == 3 and edit is None) else box
            sheet.paste(_tile(crop(t, b)), (j * (TILE + GAP), y + LABEL_H))
        sheet.paste(colour_bar(TILE, lo, hi, "depth (units)"), (len(cols) * (TILE + GAP), y + LABEL_H))
    out = Path(out) if out is not None else d / "preview.png"
    write_png(out, np.asarray(sheet))
    return out


def edits_overview(pair_asset_dirs: list[str | Path], out: str | Path) -> Path:
    """One row per edit of the given simulated assets: the full garment, the removed region, G' from the front and
    from the view facing most away from it; returns the PNG's path."""
    from .layout import read_json

    rows = []
    for d in map(Path, pair_asset_dirs):
        adir = PairAssetDir(d.parent, d.name)
        lines = [l for l in adir.pairs() if l.get("task") == "edit"]
        for eid in sorted({l["edit"] for l in lines}):
            mine = [l for l in lines if l["edit"] == eid]
            rows.append((d, eid, mine, read_json(d / "edits" / eid / "edit.json")["summary"]))
    cols = ["full garment", "removed region", "G' front", "G' from behind"]
    sheet = Image.new("RGB", ((TILE + GAP) * len(cols), HEAD_H + (LABEL_H + TILE + GAP) * len(rows)), "white")
    draw = ImageDraw.Draw(sheet)
    for j, c in enumerate(cols):
        text(draw, (j * (TILE + GAP) + 2, 3), c, 14, bold=True)
    for i, (d, eid, lines, rec) in enumerate(rows):
        y = HEAD_H + i * (LABEL_H + TILE + GAP)
        where = rec["region"].get("source", rec["region"].get("shape"))
        text(draw, (4, y + 2), f"{d.name} {eid}: {rec['kind']} ({where} {rec['region'].get('label', '')}), "
                               f"{100 * rec['visible_fraction']:.0f}% of the front", 13)
        adir = PairAssetDir(d.parent, d.name)
        anchor = read_png(adir.line_path(lines[0], "anchor_rgb"))
        region = read_png(_view_file(adir, f"edits/{eid}/region", lines[0]["anchor_view"])) > 127
        back = _farthest_from_front(lines)
        tiles = [_on_white(anchor), _overlay(anchor, region),
                 _on_white(read_png(_view_file(adir, f"edits/{eid}/known/rgb", lines[0]["anchor_view"]))),
                 _on_white(read_png(_view_file(adir, f"edits/{eid}/known/rgb", back["view"])))]
        box = crop_box([anchor[..., 3]])
        for j, t in enumerate(tiles):
            sheet.paste(_tile(crop(t, box)), (j * (TILE + GAP), y + LABEL_H))
    write_png(out, np.asarray(sheet))
    return Path(out)
