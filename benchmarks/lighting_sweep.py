"""How the sky preset was chosen: shape cue against noise and time, on shared outfits stripped of their materials.

For each candidate (the uniform environment; sky gradients with key lobes of several widths and weights; the
default with MIS emitter sampling instead of cosine sampling) one 512 px view per outfit is rendered at 32 spp and
at 1024 spp: the luminance spread inside the mask of the clean image (the shape cue), the PSNR of the 32-spp image
against the clean one inside the mask (the noise), and the seconds per 32-spp view, side by side in one run.

    PYTHONPATH=. .venv/bin/python benchmarks/lighting_sweep.py [--assets ../shared/assets]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--assets", type=Path, default=Path("../shared/assets"))
    ap.add_argument("--resolution", type=int, default=512)
    args = ap.parse_args()
    import mitsuba as mi
    import trimesh

    from gcdata.asset import GarmentAsset, Material, MeshPart
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.layout.render import encode_rgba
    from gcdata.normalize import normalization_matrix
    from gcdata.render import lighting as L
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant

    choose_variant()
    cam = orbit_camera(Intrinsics.from_fov(40.0, args.resolution), 30.0, 0.0, 2.0)
    # (label, kind, key weight, key exponent, sky bottom, MIS)
    candidates = [("uniform", "uniform", 0, 1, 0, False), ("gradient only", "sky", 0.0, 1, 0.25, False),
                  ("default: cosine key w1.5", "sky", L.KEY_WEIGHT, L.KEY_EXPONENT, L.SKY_BOTTOM, False),
                  ("key^2 w1.5", "sky", 1.5, 2, 0.2, False), ("key^8 w2", "sky", 2.0, 8, 0.25, False),
                  ("default with MIS", "sky", L.KEY_WEIGHT, L.KEY_EXPONENT, L.SKY_BOTTOM, True)]
    saved = (L.KEY_WEIGHT, L.KEY_EXPONENT, L.SKY_BOTTOM)
    print(f"{'lighting':28s} {'outfit':20s} {'lum std':>8s} {'p95-p5':>7s} {'PSNR@32':>8s} {'s/view':>7s}")
    for name in ("male_elegantsuit01", "female_casualsuit01", "male_casualsuit02"):
        m = trimesh.load(args.assets / f"garments/{name}/{name}.obj", process=False, force="mesh")
        part = MeshPart("body", np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64), Material("default"))
        asset = GarmentAsset(name, Path(name), "obj", [part])
        mat, _ = normalization_matrix(asset)
        asset = asset.transformed(mat)
        for label, kind, kw, ex, bottom, mis in candidates:
            L.KEY_WEIGHT, L.KEY_EXPONENT, L.SKY_BOTTOM = kw, ex, bottom
            r = SceneRenderer(asset, RenderSettings(spp=32, lighting=L.Lighting(kind)))
            if mis:
                d = {"type": "scene", "env": L.emitter(L.Lighting(kind)),
                     "integrator": {"type": "direct", "hide_emitters": True, "emitter_samples": 1, "bsdf_samples": 1}}
                for s in r.scene.shapes():
                    d[s.id()] = s
                r.scene = mi.load_dict(d)
            _, mask, _, _ = r.render_geometry(cam)
            r.render_rgba(cam, 0)  # compile
            t0 = time.perf_counter()
            noisy = encode_rgba(r.render_rgba(cam, 1))
            dt = time.perf_counter() - t0
            clean = encode_rgba(r.render_rgba(cam, 2, spp=1024))
            lum = (clean[..., :3].astype(np.float64) @ [0.2126, 0.7152, 0.0722])[mask]
            err = (noisy[..., :3].astype(np.float64) - clean[..., :3]) / 255.0
            psnr = 10 * np.log10(1.0 / np.mean(err[mask] ** 2))
            print(f"{label:28s} {name:20s} {lum.std():8.1f} {np.percentile(lum, 95) - np.percentile(lum, 5):7.1f} "
                  f"{psnr:8.1f} {dt:7.3f}")
    L.KEY_WEIGHT, L.KEY_EXPONENT, L.SKY_BOTTOM = saved


if __name__ == "__main__":
    main()
