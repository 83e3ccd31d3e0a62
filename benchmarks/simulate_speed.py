"""Simulation speed: surfel splat of 1M points into 512^2, and a whole asset's simulation against rendering it.

Both the render and the simulation of the same asset run in this one script, one after the other (default render
settings: 512^2, 16 spp multijitter, zigzag + 4 random views; simulation with the default error-reduction measures and the
Chamfer report off, which is evaluation, not simulation). Goal: simulating an asset costs less than rendering it.

    python benchmarks/simulate_speed.py [--asset PATH] [--repeat 3]

Prints a table and writes benchmarks/results/simulate_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
DEFAULT_ASSET = ROOT / ".." / "shared" / "assets" / "garments" / "female_casualsuit01" / "female_casualsuit01.obj"


def splat_1m(asset_path: Path, repeat: int) -> dict:
    """1M surface points of the normalised asset, splatted into a 512^2 view (best of ``repeat``)."""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.geometry import sample_surface
    from gcdata.normalize import normalization_matrix
    from gcdata.progressive.splat import SplatSettings, splat

    a = load_asset(asset_path)
    m, _ = normalization_matrix(a)
    v, f, _ = a.transformed(m).merged()
    rng = np.random.default_rng(0)
    n = 1_000_000
    pts, fi = sample_surface((v, f), n, rng, return_faces=True)  # area-weighted, with their faces' normals
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    nrm = np.cross(tri[fi, 1] - tri[fi, 0], tri[fi, 2] - tri[fi, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    cam = orbit_camera(Intrinsics.from_fov(40.0, 512), 30.0, 10.0, 2.0)
    nrm[np.sum(nrm * (pts - cam.center), axis=1) > 0] *= -1  # face the camera (two-sided sheet)
    spacing = np.sqrt(area.sum() / n)  # mean point spacing on the surface
    radii = np.full(n, spacing, np.float32)
    cols = rng.random((n, 3)).astype(np.float32)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = splat(pts, cols, nrm, radii, cam, SplatSettings())
        best = min(best, time.perf_counter() - t0)
    # peer in the same run: the plain nearest-pixel z-buffer (np.minimum.at), no resampling or coverage test
    best_nn = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        uv, z = cam.project(pts)
        col, row = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
        ok = (z > 0) & (col >= 0) & (col < 512) & (row >= 0) & (row < 512)
        zb = np.full(512 * 512, np.inf)
        np.minimum.at(zb, row[ok] * 512 + col[ok], z[ok])
        best_nn = min(best_nn, time.perf_counter() - t0)
    return {"points": n, "seconds": best, "known_pixels": int(r.mask.sum()), "nearest_zbuffer_seconds": best_nn}


def asset_render_vs_simulate(asset_path: Path) -> dict:
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cfg = load_render_config()
        render_dataset([asset_path], tmp / "warm", load_render_config(None, {"resolution": 64, "spp": 1}),
                       show_progress=False)  # JIT kernels cached, imports done
        t0 = time.perf_counter()
        rs = render_dataset([asset_path], tmp / "render", cfg, show_progress=False)
        render_s = time.perf_counter() - t0
        assert rs.ok, rs.text()
        scfg = load_simulate_config(None, {"report_samples": 0})
        simulate_dataset(tmp / "warm", tmp / "warm_pairs", scfg, show_progress=False)
        t0 = time.perf_counter()
        ss = simulate_dataset(tmp / "render", tmp / "pairs", scfg, show_progress=False)
        sim_s = time.perf_counter() - t0
        assert ss.ok, ss.text()
        r = next(iter(ss.results.values()))
        return {"render_s": render_s, "simulate_s": sim_s, "views": len(r["steps"]) + 1, "steps": len(r["steps"]),
                "cvcs_mean": r["cvcs_mean"], "render_settings": cfg.output_settings()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--asset", type=Path, default=DEFAULT_ASSET)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    asset = args.asset
    if not asset.is_file():
        from gcdata.samples import write_samples

        asset = write_samples(Path(tempfile.mkdtemp()) / "samples", names=["tshirt"])[0]
        print(f"{args.asset} not found; using the embedded sample {asset}", file=sys.stderr)
    load = os.getloadavg()
    s = splat_1m(asset, args.repeat)
    a = asset_render_vs_simulate(asset)
    result = {"asset": str(asset), "load_average_before": load, "load_average_after": os.getloadavg(),
              "splat_1m": s, "asset_level": a, "simulate_over_render": a["simulate_s"] / a["render_s"],
              "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    print(f"asset {asset.name}, load avg {load[0]:.2f}")
    print(f"splat 1M points -> 512^2: {s['seconds']:.3f} s (plain nearest-pixel z-buffer: {s['nearest_zbuffer_seconds']:.3f} s), "
          f"{s['known_pixels']} known pixels")
    print(f"render asset ({a['views']} views, 512^2, 16 spp multijitter): {a['render_s']:.2f} s")
    print(f"simulate asset ({a['steps']} steps): {a['simulate_s']:.2f} s  -> simulate/render = "
          f"{result['simulate_over_render']:.2f} (goal < 1)")
    print(f"peak memory {result['peak_rss_mb']:.0f} MB")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "simulate_speed.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
