"""Render speed: gcdata (Mitsuba 3) against Blender Cycles (CPU) on the same normalised asset, cameras and spp.

Seconds per view for the full set -- RGB + z-depth + mask + normals, files written -- at 512^2, 32 spp, for the
zigzag views. Both renderers run in this one script, one after the other, on the same machine, so the ratio is
what counts. Cycles runs in its own venv (``benchmarks/peers/setup_cycles.sh``) via ``peers/cycles_render.py``.

    python benchmarks/render_speed.py [--asset PATH] [--resolution 512] [--spp 32] [--repeat 2]

Prints a table and writes benchmarks/results/render_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
DEFAULT_ASSET = ROOT / ".." / "shared" / "assets" / "garments" / "female_casualsuit01" / "female_casualsuit01.obj"
BPY_PYTHON = HERE / ".venv-bpy" / "bin" / "python"


def export_normalised_obj(asset, folder: Path) -> Path:
    """The normalised asset as OBJ + MTL + PNG textures (what Cycles imports), one material per part."""
    import trimesh
    from PIL import Image

    scene = trimesh.Scene()
    for i, p in enumerate(asset.parts):
        visual = None
        if p.uv is not None and p.material.texture is not None:
            mat = trimesh.visual.material.SimpleMaterial(image=Image.fromarray(p.material.texture), name=f"m{i}")
            visual = trimesh.visual.TextureVisuals(uv=p.uv, material=mat)
        elif p.vertex_colors is not None:
            visual = trimesh.visual.ColorVisuals(vertex_colors=np.clip(p.vertex_colors * 255, 0, 255).astype(np.uint8))
        scene.add_geometry(trimesh.Trimesh(p.vertices, p.faces, visual=visual, process=False), geom_name=f"part{i}")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "asset.obj"
    scene.export(path)
    return path


def run_ours(asset_path: Path, resolution: int, spp: int, out: Path, repeat: int) -> dict:
    from gcdata.camera import Intrinsics
    from gcdata.exchange import load_asset
    from gcdata.layout.render import AssetDir, view_files
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant
    from gcdata.trajectory import zigzag
    from gcdata.views import Rig

    variant = choose_variant()
    t0 = time.perf_counter()
    asset = load_asset(asset_path)
    m, _ = normalization_matrix(asset)
    normalised = asset.transformed(m)
    renderer = SceneRenderer(normalised, RenderSettings(spp=spp))
    intr = Intrinsics.from_fov(40.0, resolution)
    cams = [(v.name, v.camera) for v in zigzag(Rig(intr, 2.0), 60.0)]
    adir = AssetDir(out)
    warm = renderer.render_view(cams[0][1], seed=0)  # JIT compile, excluded like Cycles' warm-up render
    load_s = time.perf_counter() - t0
    per_view, rgb_s, geo_s = [], [], []
    for r in range(repeat):
        for name, cam in cams:
            t = time.perf_counter()
            v = renderer.render_view(cam, seed=1 + r)
            adir.write_view(view_files(name), v.rgba, v.depth, v.mask, v.normals)
            per_view.append(time.perf_counter() - t)
            rgb_s.append(v.rgb_seconds)
            geo_s.append(v.geometry_seconds)
    return {"variant": variant, "normalised": normalised, "cams": cams, "load_s": load_s,
            "per_view_s": per_view, "mean_s": float(np.mean(per_view)), "rgb_mean_s": float(np.mean(rgb_s)),
            "geometry_mean_s": float(np.mean(geo_s)), "warmup_s": warm.rgb_seconds + warm.geometry_seconds,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def run_cycles(normalised, cams, spp: int, work: Path, repeat: int) -> dict | None:
    if not BPY_PYTHON.is_file():
        print(f"Cycles peer not set up ({BPY_PYTHON} missing): run benchmarks/peers/setup_cycles.sh", file=sys.stderr)
        return None
    mesh = export_normalised_obj(normalised, work / "mesh")
    views = [{"name": f"{name}_r{r}", "c2w_opencv": cam.c2w.tolist(), "fov_x_deg": cam.intrinsics.fov_x_deg,
              "width": cam.width, "height": cam.height} for r in range(repeat) for name, cam in cams]
    (work / "cams.json").write_text(json.dumps({"views": views}))
    timings = work / "cycles.json"
    cmd = [str(BPY_PYTHON), str(HERE / "peers" / "cycles_render.py"), "--mesh", str(mesh), "--cameras",
           str(work / "cams.json"), "--spp", str(spp), "--out", str(work / "cycles"), "--timings", str(timings),
           "--threads", str(os.cpu_count() or 1)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout[-2000:], r.stderr[-2000:], file=sys.stderr)
        raise SystemExit("Cycles peer failed")
    return json.loads(timings.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--asset", type=Path, default=DEFAULT_ASSET)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=2, help="passes over the 6 zigzag views")
    args = ap.parse_args()
    asset = args.asset
    if not asset.is_file():
        from gcdata.samples import write_samples

        tmp_assets = Path(tempfile.mkdtemp()) / "samples"
        asset = write_samples(tmp_assets, names=["tshirt"])[0]
        print(f"{args.asset} not found; using the embedded sample {asset}", file=sys.stderr)
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        ours = run_ours(asset, args.resolution, args.spp, work / "ours", args.repeat)
        cycles = run_cycles(ours["normalised"], ours["cams"], args.spp, work, args.repeat)
    result = {
        "asset": str(asset), "resolution": args.resolution, "spp": args.spp, "views_timed": len(ours["per_view_s"]),
        "load_average_before": load, "load_average_after": os.getloadavg(), "cpu_count": os.cpu_count(),
        "ours": {k: ours[k] for k in ("variant", "load_s", "warmup_s", "mean_s", "rgb_mean_s", "geometry_mean_s",
                                      "per_view_s", "peak_rss_mb")},
        "geometry_share_of_rgb": ours["geometry_mean_s"] / ours["rgb_mean_s"],
    }
    print(f"asset {asset.name}  {args.resolution}^2  {args.spp} spp  {len(ours['per_view_s'])} views  "
          f"load avg {load[0]:.2f}")
    print(f"{'renderer':<28}{'s/view':>10}{'peak MB':>10}")
    print(f"{'gcdata (Mitsuba ' + ours['variant'] + ')':<28}{ours['mean_s']:>10.3f}{ours['peak_rss_mb']:>10.0f}")
    print(f"  RGB pass {ours['rgb_mean_s']:.3f} s, geometry pass {ours['geometry_mean_s']:.4f} s "
          f"({100 * result['geometry_share_of_rgb']:.1f}% of RGB)")
    if cycles:
        result["cycles"] = cycles
        result["speedup_vs_cycles"] = cycles["mean_s"] / ours["mean_s"]
        print(f"{'Blender Cycles ' + cycles.get('blender_version', ''):<28}{cycles['mean_s']:>10.3f}"
              f"{cycles.get('peak_rss_mb', float('nan')):>10.0f}")
        print(f"speed-up vs Cycles: {result['speedup_vs_cycles']:.2f}x (goal >= 2x); "
              f"geometry channels {100 * result['geometry_share_of_rgb']:.1f}% of RGB (goal < 10%)")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "render_speed.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
