"""Contact sheets of simulated pairs: one row per step -- warped image, known mask, warped depth, anchor, ground truth;
for an edit, first the full garment, G' and the removed region, then per step the conditions and the edit region."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from .imageio import read_exr_channel, read_png, write_png
from .layout.pairs import PairAssetDir
from .layout.render import DEPTH_CHANNEL

TILE = 192


def _tile(a: np.ndarray) -> Image.Image:
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a * 255), 0, 255).astype(np.uint8)
    im = Image.fromarray(a)
    im.thumbnail((TILE, TILE))
    return im.convert("RGB")


def _on_white(rgba: np.ndarray) -> np.ndarray:
    if rgba.ndim == 2:
        return np.repeat(rgba[..., None], 3, -1)
    if rgba.shape[2] == 3:
        return rgba
    a = rgba[..., 3:4].astype(np.float32) / 255.0
    return (rgba[..., :3] * a + 255 * (1 - a)).astype(np.uint8)


def _depth_vis(d: np.ndarray) -> np.ndarray:
    fg = d > 0
    out = np.ones(d.shape + (3,), np.float32)
    if fg.any():
        lo, hi = np.quantile(d[fg], [0.01, 0.99])
        g = 1.0 - np.clip((d - lo) / max(hi - lo, 1e-6), 0, 1) * 0.85
        out[fg] = np.stack([g[fg] * 0.35, g[fg] * 0.6, g[fg]], -1)
    return out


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
    ``e0``...); returns its path."""
    from .layout import read_json

    d = Path(pair_asset_dir)
    adir = PairAssetDir(d.parent, d.name)
    if edit is None:
        lines = [l for l in adir.pairs() if l.get("task", "recon") == "recon"]
        cols = ["warped", "known mask", "warped depth", "anchor", "ground truth", "gt depth"]
    else:
        lines = [l for l in adir.pairs() if l.get("edit") == edit]
        cols = ["conditions I''", "known mask", "conditions D''", "edit region", "ground truth", "gt depth"]
    if not lines:
        from .errors import LayoutError

        raise LayoutError(f"{adir.pairs_path}: no {'reconstruction' if edit is None else 'edit ' + edit} pairs")
    head = 18
    top = 0 if edit is None else TILE + 2 * head
    sheet = Image.new("RGB", (TILE * len(cols), top + head + (TILE + head) * len(lines)), "white")
    draw = ImageDraw.Draw(sheet)
    if edit is not None:
        edir = d / "edits" / edit
        rec = read_json(edir / "edit.json")["summary"]
        anchor = read_png(adir.line_path(lines[0], "anchor_rgb"))
        region = read_png(_view_file(adir, f"edits/{edit}/region", lines[0]["anchor_view"])) > 127
        back = _farthest_from_front(lines)
        where = rec["region"].get("source", rec["region"].get("shape"))
        draw.text((4, 3), f"edit {edit}: {rec['kind']} ({where} {rec['region'].get('label', '')}), "
                          f"{rec['removed_faces']} faces, {100 * rec['visible_fraction']:.0f}% of the front view",
                  fill="black")
        tops = [("full garment", _on_white(anchor)), ("removed region", _overlay(anchor, region)),
                ("G' front", _on_white(read_png(_view_file(adir, f"edits/{edit}/known/rgb", lines[0]["anchor_view"])))),
                (f"G' {back['view']}",
                 _on_white(read_png(_view_file(adir, f"edits/{edit}/known/rgb", back["view"]))))]
        for j, (name, t) in enumerate(tops):
            draw.text((j * TILE + 4, head), name, fill="black")
            sheet.paste(_tile(t), (j * TILE, 2 * head))
    for j, c in enumerate(cols):
        draw.text((j * TILE + 4, top + 3), c, fill="black")
    for i, l in enumerate(lines):
        y = top + head + i * (TILE + head)
        cv = l.get("cvcs")
        draw.text((4, y + 2), f"step {l['step']}  {l['view']}  known {l.get('known_pixels', 0)} px"
                               + (f"  CVCS {cv:.4f}" if cv is not None else ""), fill="black")
        target = read_png(adir.line_path(l, "target_rgb"))
        tiles = [
            _on_white(read_png(adir.line_path(l, "warped_rgb"))),
            read_png(adir.line_path(l, "known_mask")),
            _depth_vis(read_exr_channel(adir.line_path(l, "warped_depth"), DEPTH_CHANNEL)),
            _on_white(read_png(adir.line_path(l, "anchor_rgb"))) if edit is None else
            _overlay(target, read_png(adir.line_path(l, "edit_mask")) > 127),
            _on_white(target),
            _depth_vis(read_exr_channel(adir.line_path(l, "target_depth"), DEPTH_CHANNEL)),
        ]
        for j, t in enumerate(tiles):
            sheet.paste(_tile(t), (j * TILE, y + head))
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
    head = 18
    cols = ["full garment", "removed region", "G' front", "G' from behind"]
    sheet = Image.new("RGB", (TILE * len(cols), head + (TILE + head) * len(rows)), "white")
    draw = ImageDraw.Draw(sheet)
    for j, c in enumerate(cols):
        draw.text((j * TILE + 4, 3), c, fill="black")
    for i, (d, eid, lines, rec) in enumerate(rows):
        y = head + i * (TILE + head)
        where = rec["region"].get("source", rec["region"].get("shape"))
        draw.text((4, y + 2), f"{d.name} {eid}: {rec['kind']} ({where} {rec['region'].get('label', '')}), "
                              f"{100 * rec['visible_fraction']:.0f}% of the front", fill="black")
        adir = PairAssetDir(d.parent, d.name)
        anchor = read_png(adir.line_path(lines[0], "anchor_rgb"))
        region = read_png(_view_file(adir, f"edits/{eid}/region", lines[0]["anchor_view"])) > 127
        back = _farthest_from_front(lines)
        tiles = [_on_white(anchor), _overlay(anchor, region),
                 _on_white(read_png(_view_file(adir, f"edits/{eid}/known/rgb", lines[0]["anchor_view"]))),
                 _on_white(read_png(_view_file(adir, f"edits/{eid}/known/rgb", back["view"])))]
        for j, t in enumerate(tiles):
            sheet.paste(_tile(t), (j * TILE, y + head))
    write_png(out, np.asarray(sheet))
    return Path(out)
