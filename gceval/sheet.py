"""Contact sheets of a run (``RESULTS/NAME/sheet.png``): per asset, at the 12 reconstruction views and then the 6
novel views, the ground truth, the method's image and their per-pixel colour error (with a colour bar), each column
labelled with its view and angles and each method tile with that view's metrics; then the input view and the
method's mesh shaded by its normals (so geometry shows without its colours). Every tile of an asset is cropped to the
garment with one crop (the union of the ground truth's silhouettes), and tiles are framed and spaced apart."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from gcdata.drawing import GAP, colour_bar, colormap, crop, crop_box, text, tile
from gcdata.errors import GcdataError
from gcdata.imageio import read_png, write_png
from gcdata.layout.render import AssetDir

from .evaluate import composite, protocol_views
from .results import RunDir

TILE = 128
LABEL_W = 150  # the row-label column
HEAD_H = 36  # a column header: view name and angles
CAPTION_H = 50  # under a method tile: its metrics, a line each


def _geometry(mesh_path: Path, cameras: list, renderer=None) -> list[np.ndarray]:
    """The mesh shaded by its normals (facing ratio) from each camera: float RGBA images (the mesh loaded once, or
    ``renderer``: a :class:`~gcdata.render.scene.SceneRenderer` of that same file's mesh, the scoring's)."""
    from gcdata.exchange import load_asset
    from gcdata.render.scene import SceneRenderer

    renderer = renderer or SceneRenderer(load_asset(mesh_path))
    out = []
    for camera in cameras:
        _, mask, normals, _ = renderer.render_geometry(camera)
        shade = np.clip(-(normals @ camera.c2w[:3, 2]), 0, 1) * 0.8 + 0.2
        out.append(np.concatenate([np.repeat(shade[..., None], 3, -1) * np.array([0.75, 0.8, 0.9]), mask[..., None]],
                                  -1))
    return out


def _fmt(v, spec: str, none: str = "–") -> str:
    return none if v is None else format(v, spec)


def _section(title: str, views, truth: list, method: list, scores: list[str], box, bg: str) -> Image.Image:
    """Three labelled rows (ground truth | method | colour error) over the given views, with a colour bar."""
    n = len(views)
    bar = colour_bar(TILE, 0.0, 1.0, "colour error", cmap="magma", fmt="{:.1f}")
    width = LABEL_W + n * (TILE + GAP) + bar.width + GAP
    row_h = [TILE + GAP, TILE + CAPTION_H, TILE + GAP]
    im = Image.new("RGB", (width, 24 + HEAD_H + sum(row_h)), "white")
    d = ImageDraw.Draw(im)
    text(d, (4, 2), title, 15, bold=True)
    for j, v in enumerate(views):
        x = LABEL_W + j * (TILE + GAP)
        text(d, (x + 2, 24), v.name, 12)
        text(d, (x + 2, 24 + 16), f"az {v.azimuth_deg:g}°  el {v.elevation_deg:g}°", 12)
    y = 24 + HEAD_H
    labels = ["ground truth", "method", "|colour error|"]
    for i, label in enumerate(labels):
        text(d, (4, y + TILE // 2 - 9), label, 14)
        for j in range(n):
            x = LABEL_W + j * (TILE + GAP)
            # cropped before compositing (per pixel, so the same pixels; a fraction of the work)
            t, m = crop(truth[j], box), None if method[j] is None else crop(method[j], box)
            if i == 0:
                img = composite(t, bg)
            elif m is None:
                continue
            elif i == 1:
                img = composite(m, bg)
            else:
                err = np.linalg.norm(composite(m, bg) - composite(t, bg), axis=-1) / np.sqrt(3.0)
                img = colormap(err, 0.0, 1.0, cmap="magma")
            im.paste(tile(img, TILE), (x, y))
            if i == 1:
                for k, line in enumerate(scores[j].split("\n")):
                    text(d, (x + 2, y + TILE + 2 + 15 * k), line, 12)
        if i == 2:
            im.paste(bar, (LABEL_W + n * (TILE + GAP), y))
        y += row_h[i]
    return im


def asset_block(summary: dict, run: RunDir, gt_root: Path, aid: str, scene=None) -> Image.Image:
    """One asset's part of the sheet. ``scene``: a renderer of the asset's mesh file already built (the scoring's),
    else the file is loaded."""
    gt = AssetDir(Path(gt_root) / aid)
    res = run.asset(aid)
    from .protocol import protocol_of_summary

    protocol = protocol_of_summary(summary)
    inp, e12, e6 = protocol_views(gt, protocol)
    on = {t: set(protocol.table_keys(t)) for t in ("reconstruction", "nvs")}  # the metrics the tables report
    bg = (summary.get("protocol") or {}).get("background", "white")
    m = summary["assets"][aid]
    rec, nvs = m["reconstruction"], m["nvs"]
    f = lambda x: read_png(x).astype(np.float64) / 255.0 if x.is_file() else None
    truth = {v.name: gt.read_rgba(v.files).astype(np.float64) for v in e12 + e6}
    inp_rgba = gt.read_rgba(inp.files).astype(np.float64)
    box = crop_box([t[..., 3] for t in truth.values()] + [inp_rgba[..., 3]])
    psnr = lambda s: "∞" if s and s.get("psnr") is None else _fmt(s.get("psnr"), ".2f")

    def scores(table: dict, v, cvcs: bool = False) -> str:
        s = (table.get("per_view") or {}).get(v.name) or {}
        keys = on["nvs" if cvcs else "reconstruction"]
        lines = [("psnr", f"PSNR {psnr(s)} dB"), ("lpips", f"LPIPS {_fmt(s.get('lpips'), '.3f')}"),
                 ("cvcs", f"CVCS {_fmt(s.get('cvcs'), '.3f', '– (unseen)')}") if cvcs else
                 ("ssim", f"SSIM {_fmt(s.get('ssim'), '.3f')}")]
        return "\n".join(text_ for k, text_ in lines if k in keys)

    nvs_src = res.nvs_path if nvs.get("source") == "synthesized" else res.render_path
    parts = [
        _section(f"Reconstruction: the method's mesh rendered unlit at the {len(e12)} reconstruction views", e12,
                 [truth[v.name] for v in e12], [f(res.render_path(v.name)) for v in e12],
                 [scores(rec, v) for v in e12], box, bg),
        _section(f"Novel views ({nvs.get('source', '?')}) at the {len(e6)} novel views", e6, [truth[v.name] for v in e6],
                 [f(nvs_src(v.name)) for v in e6], [scores(nvs, v, cvcs=True) for v in e6], box, bg),
    ]
    geo = Image.new("RGB", (LABEL_W + 5 * (TILE + GAP), 24 + HEAD_H + TILE + GAP), "white")
    d = ImageDraw.Draw(geo)
    text(d, (4, 2), "The input, and the method's mesh shaded by its normals", 15, bold=True)
    cols = [("input", inp, inp_rgba)]
    if res.mesh_path.is_file():
        shown = e12[::max(1, len(e12) // 4)][:4]
        cols += [(f"mesh at {v.name}", v, img) for v, img in zip(shown, _geometry(res.mesh_path, [v.camera for v in shown], scene))]
    for j, (label, v, img) in enumerate(cols):
        x = LABEL_W + j * (TILE + GAP)
        text(d, (x + 2, 24), label, 12)
        text(d, (x + 2, 24 + 16), f"az {v.azimuth_deg:g}°  el {v.elevation_deg:g}°", 12)
        geo.paste(tile(composite(crop(img, box), bg), TILE), (x, 24 + HEAD_H))
    parts.append(geo)
    head_h = 46
    width = max(max(p.width for p in parts), 860)  # the score line above needs ~850 px however few the views
    block = Image.new("RGB", (width, head_h + sum(p.height + GAP for p in parts)), "white")
    d = ImageDraw.Draw(block)
    text(d, (4, 4), f"{summary['method']['name']} / {aid}", 18, bold=True)
    head = {"reconstruction": [("psnr", "PSNR", ".2f"), ("ssim", "SSIM", ".3f"), ("lpips", "LPIPS", ".3f"),
                               ("chamfer", "Chamfer", ".4f"), ("fscore", "F", ".3f")],
            "nvs": [("psnr", "PSNR", ".2f"), ("lpips", "LPIPS", ".3f"), ("cvcs", "CVCS", ".4f")]}
    line = lambda t, vals: "  ".join(f"{label} {_fmt(vals.get(k), f)}" for k, label, f in head[t] if k in on[t])
    text(d, (4, 26), f"reconstruction: {line('reconstruction', rec)}   |   novel views: {line('nvs', nvs)}", 13)
    y = head_h
    for p in parts:
        block.paste(p, (0, y))
        y += p.height + GAP
    return block


def _block(summary: dict, run: RunDir, gt_root: Path, aid: str) -> Image.Image:
    """An asset's block: the one its worker made beside the scoring (cleared whenever the asset is evaluated again),
    else made now."""
    path = run.asset(aid).sheet_path
    if path.is_file():
        try:
            return Image.fromarray(read_png(path))
        except GcdataError:
            pass  # a damaged block is made again
    return asset_block(summary, run, gt_root, aid)


def contact_sheet(run_dir: str | Path, gt_root: str | Path, out: str | Path | None = None,
                  assets: list[str] | None = None) -> Path:
    """One PNG for a run: a block per asset (see the module docstring); returns its path."""
    from gcdata.render.variant import choose_variant

    choose_variant()
    run = RunDir(run_dir)
    summary = run.summary()
    blocks = [_block(summary, run, Path(gt_root), aid) for aid in (assets or sorted(summary["assets"]))]
    sep = 3 * GAP
    sheet = Image.new("RGB", (max(b.width for b in blocks), sum(b.height for b in blocks) + sep * len(blocks)), "white")
    d = ImageDraw.Draw(sheet)
    y = 0
    for b in blocks:
        sheet.paste(b, (0, y))
        y += b.height + sep
        d.line((0, y - sep // 2, sheet.width, y - sep // 2), fill=(120, 120, 120), width=2)  # between assets
    out = Path(out) if out is not None else run.root / "sheet.png"
    write_png(out, np.asarray(sheet))
    return out
