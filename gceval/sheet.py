"""Contact sheets of a run: per asset the input view, the 12 reconstruction views beside the ground truth, the
novel views beside theirs, and the method's mesh (normal-shaded, so geometry shows without its colours)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from gcdata.imageio import read_png, write_png
from gcdata.layout.render import AssetDir

from .evaluate import composite, protocol_views
from .results import RunDir

TILE = 128


def _tile(rgba: np.ndarray, background: str = "white") -> Image.Image:
    a = rgba.astype(np.float64) / 255.0 if rgba.dtype == np.uint8 else rgba
    if a.ndim == 3 and a.shape[2] == 3:
        a = np.concatenate([a, np.ones(a.shape[:2] + (1,))], -1)
    im = Image.fromarray(np.clip(np.rint(composite(a, background) * 255), 0, 255).astype(np.uint8))
    return im.resize((TILE, TILE), Image.LANCZOS)


def _geometry_tile(mesh_path: Path, camera) -> Image.Image:
    """The mesh shaded by its normals (facing ratio), from ``camera``."""
    from gcdata.exchange import load_asset
    from gcdata.render.scene import SceneRenderer

    _, mask, normals, _ = SceneRenderer(load_asset(mesh_path)).render_geometry(camera)
    view = camera.c2w[:3, 2]
    shade = np.clip(-(normals @ view), 0, 1) * 0.8 + 0.2
    rgba = np.concatenate([np.repeat(shade[..., None], 3, -1) * np.array([0.75, 0.8, 0.9]), mask[..., None]], -1)
    return _tile(rgba)


def contact_sheet(run_dir: str | Path, gt_root: str | Path, out: str | Path | None = None,
                  assets: list[str] | None = None) -> Path:
    """One PNG for a run: a block per asset (see the module docstring); returns its path."""
    from gcdata.render.variant import choose_variant

    choose_variant()
    run = RunDir(run_dir)
    summary = run.summary()
    ids = assets or sorted(summary["assets"])
    head = 16
    block_h = head + 4 * (TILE + head)
    sheet = Image.new("RGB", (TILE * 13, max(1, len(ids)) * block_h), "white")
    draw = ImageDraw.Draw(sheet)
    for b, aid in enumerate(ids):
        gt = AssetDir(Path(gt_root) / aid)
        res = run.asset(aid)
        inp, e12, e6 = protocol_views(gt)
        m = summary["assets"][aid]
        y = b * block_h
        r, n = m["reconstruction"], m["nvs"]
        f = lambda x, d: "-" if x is None else f"{x:.{d}f}"  # PSNR null: identical images (inf); CVCS null: none
        draw.text((4, y + 2), f"{summary['method']['name']} / {aid}: recon PSNR {f(r['psnr'], 2)} SSIM "
                              f"{f(r['ssim'], 3)} LPIPS {f(r['lpips'], 3)} Chamfer {f(r['chamfer'], 4)} | NVS "
                              f"({n['source']}) PSNR {f(n['psnr'], 2)} CVCS {f(n['cvcs'], 4)}", fill="black")
        rows = [("ground truth", [gt.read_rgba(v.files) for v in e12]),
                ("reconstruction", [read_png(res.render_path(v.name)) for v in e12])]
        nvs_src = res.nvs_path if n["source"] == "synthesized" else res.render_path
        rows.append(("NVS truth | method", [gt.read_rgba(v.files) for v in e6] + [read_png(nvs_src(v.name)) for v in e6]))
        for i, (label, tiles) in enumerate(rows):
            yy = y + head + i * (TILE + head)
            draw.text((4, yy + 2), label, fill="black")
            for j, t in enumerate(tiles):
                sheet.paste(_tile(t), (TILE * (j + 1), yy + head))
        yy = y + head + 3 * (TILE + head)
        draw.text((4, yy + 2), "input | mesh (shaded by normals) at eval12 views 0, 3, 6, 9", fill="black")
        sheet.paste(_tile(gt.read_rgba(inp.files)), (0, yy + head))
        mesh = res.mesh_path if res.mesh_path.is_file() else None
        if mesh is not None:
            for j, v in enumerate(e12[::3]):
                sheet.paste(_geometry_tile(mesh, v.camera), (TILE * (j + 1), yy + head))
    out = Path(out) if out is not None else run.root / "sheet.png"
    write_png(out, np.asarray(sheet))
    return out
