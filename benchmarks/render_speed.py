"""Render speed: gcdata (Mitsuba 3) against Blender Cycles (CPU), at equal samples per pixel and at equal noise.

Both renderers draw the same normalised asset from the same cameras (the first ``--views`` zigzag views, 512^2), one
after the other in this one script on the same machine, so the ratios are what counts. Per view each one renders
RGB plus the geometry channels and writes its files, all inside the timing: gcdata an sRGB PNG, a z-depth EXR, a mask
PNG and a normals EXR (``gcdata render``'s own loop: files written while the next view renders); Cycles
(``peers/cycles_render.py``, its own venv from ``peers/setup_cycles.sh``) a PNG and a multilayer EXR with image,
depth, normal and alpha, under the same constant white environment.

Noise: each renderer against its *own* reference of the same views at ``--ref-spp`` (its error, not the other's
bias): PSNR of the linear RGB over white, sRGB-encoded, in floats (no 8-bit rounding), over all the views. Time to
reach 42, 48 and 52 dB is interpolated on each renderer's measured (PSNR, log time) curve.

gcdata runs as ``gcdata render`` renders by default, ``SAMPLER+box`` (``rays_in_box``: rays only through the
garment's projected bounding box; Cycles is given no such window), and with rays through the whole frame, as Cycles
casts them (``gcdata render --no-rays-in-box``, the protocol's ground truth).

    python benchmarks/render_speed.py [--asset PATH] [--views 3] [--spps 4,8,16,32,64] [--ref-spp 1024]
        [--samplers multijitter+box,multijitter,independent]

Prints both tables and writes benchmarks/results/render_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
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
LEVELS_DB = (42.0, 48.0, 52.0)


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


def srgb_over_white(rgba_linear_premult: np.ndarray) -> np.ndarray:
    """Linear premultiplied RGBA -> sRGB floats of the image over white (what the noise is measured on)."""
    from gcdata.imageio import linear_to_srgb

    rgba = np.asarray(rgba_linear_premult, np.float64)
    return linear_to_srgb(np.clip(rgba[..., :3] + (1.0 - rgba[..., 3:4]), 0.0, 1.0))


def psnr_views(images: list[np.ndarray], refs: list[np.ndarray]) -> float:
    mse = np.mean([np.mean((a - b) ** 2) for a, b in zip(images, refs)])
    return float(10 * np.log10(1.0 / max(mse, 1e-20)))


# -- gcdata ----------------------------------------------------------------------------------------------------------
def run_ours(normalised, cams, sampler: str, spps: list[int], ref_spp: int, out: Path) -> dict:
    """Per spp: seconds per view for the whole view (RGB, geometry, files; written behind the next render, as
    ``gcdata render`` does), the RGB pass alone, and the PSNR against a ``ref_spp`` render of the same sampler."""
    from gcdata.imageio import WriteBehind
    from gcdata.layout.render import AssetDir, view_files
    from gcdata.render.job import VIEW_WRITES_IN_FLIGHT
    from gcdata.render.lighting import Lighting
    from gcdata.render.scene import RenderSettings, SceneRenderer

    name, _, option = sampler.partition("+")  # "multijitter+box": that sampler with rays only through the box
    renderer = SceneRenderer(normalised, RenderSettings(spp=spps[0], sampler=name, lighting=Lighting("uniform"),
                                                        rays_in_box=option == "box"))
    refs = [srgb_over_white(renderer.render_rgba(cam, seed=10_000 + i, spp=ref_spp)) for i, (_, cam) in enumerate(cams)]
    renderer.render_view(cams[0][1], seed=0)  # kernels compiled (excluded, like Cycles' warm-up render)
    rows = []
    for spp in spps:
        adir = AssetDir(out / f"{sampler}_{spp}")
        renderer.render_view(cams[0][1], seed=1, spp=spp)  # this count's kernel compiled outside the timing
        images, rgb_s = [], []
        t = time.perf_counter()
        with WriteBehind(VIEW_WRITES_IN_FLIGHT) as writer:
            for i, (name, cam) in enumerate(cams):
                v = renderer.render_view(cam, seed=100 + i, spp=spp)
                writer.submit(adir.write_layers, view_files(name), v.layers)
                rgb_s.append(v.seconds["rgb"])
                images.append(v.rgba)
        per_view = (time.perf_counter() - t) / len(cams)
        rows.append({"spp": renderer.effective_spp(spp), "spp_requested": spp, "view_s": per_view,
                     "rgb_s": float(np.mean(rgb_s)), "psnr_db": psnr_views([srgb_over_white(x) for x in images], refs)})
    return {"sampler": sampler, "ref_spp": renderer.effective_spp(ref_spp), "rows": rows}


def sequential_write_ratio(normalised, cams, spp: int, out: Path, rays_in_box: bool = False) -> dict:
    """The same loop with the files written in line (the old way), against written behind the next render, one view
    or (``gcdata render``'s way) two in flight: seconds per view."""
    from gcdata.imageio import WriteBehind
    from gcdata.layout.render import AssetDir, view_files
    from gcdata.render.lighting import Lighting
    from gcdata.render.scene import RenderSettings, SceneRenderer

    renderer = SceneRenderer(normalised, RenderSettings(spp=spp, lighting=Lighting("uniform"), rays_in_box=rays_in_box))
    renderer.render_view(cams[0][1], seed=0)
    adir = AssetDir(out / "writes")
    res: dict[str, list[float]] = {"inline": [], "behind": [], "behind2": [], "rgb": []}
    for _ in range(3):  # alternating rounds
        t = time.perf_counter()
        for name, cam in cams:
            v = renderer.render_view(cam, seed=1)
            adir.write_layers(view_files(name), v.layers)
            res["rgb"].append(v.seconds["rgb"])
        res["inline"].append((time.perf_counter() - t) / len(cams))
        for key, in_flight in (("behind", 1), ("behind2", 2)):
            t = time.perf_counter()
            with WriteBehind(in_flight) as w:
                for name, cam in cams:
                    v = renderer.render_view(cam, seed=1)
                    w.submit(adir.write_layers, view_files(name), v.layers)
            res[key].append((time.perf_counter() - t) / len(cams))
    return {"spp": spp, "rays_in_box": rays_in_box, **{f"{k}_s": float(np.median(v)) for k, v in res.items()}}


# -- Cycles ----------------------------------------------------------------------------------------------------------
def run_cycles_once(mesh: Path, cams, spp: int, work: Path, seed: int = 0) -> tuple[dict, list[np.ndarray]]:
    """One Cycles process rendering ``cams`` at ``spp`` (a reference uses another seed: same-seed Sobol samples
    would be shared with it)."""
    import OpenEXR

    views = [{"name": name, "c2w_opencv": cam.c2w.tolist(), "fov_x_deg": cam.intrinsics.fov_x_deg,
              "width": cam.width, "height": cam.height} for name, cam in cams]
    folder = work / f"cycles_{spp}_{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "cams.json").write_text(json.dumps({"views": views}))
    cmd = [str(BPY_PYTHON), str(HERE / "peers" / "cycles_render.py"), "--mesh", str(mesh), "--cameras",
           str(folder / "cams.json"), "--spp", str(spp), "--out", str(folder / "out"), "--timings",
           str(folder / "t.json"), "--threads", str(os.cpu_count() or 1), "--seed", str(seed)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout[-2000:], r.stderr[-2000:], file=sys.stderr)
        raise SystemExit("Cycles peer failed")
    images = []
    for name, _ in cams:
        with OpenEXR.File(str(folder / "out" / f"{name}.exr")) as f:
            images.append(np.asarray(f.channels()["Image"].pixels, np.float64))  # linear RGBA, premultiplied
    return json.loads((folder / "t.json").read_text()), images


def run_cycles(normalised, cams, spps: list[int], ref_spp: int, work: Path) -> dict | None:
    if not BPY_PYTHON.is_file():
        print(f"Cycles peer not set up ({BPY_PYTHON} missing): run benchmarks/peers/setup_cycles.sh", file=sys.stderr)
        return None
    mesh = export_normalised_obj(normalised, work / "mesh")
    _, ref_images = run_cycles_once(mesh, cams, ref_spp, work, seed=1)
    refs = [srgb_over_white(x) for x in ref_images]
    rows, version = [], None
    for spp in spps:
        t, images = run_cycles_once(mesh, cams, spp, work)
        version = t.get("blender_version")
        rows.append({"spp": spp, "view_s": t["mean_s"], "psnr_db": psnr_views([srgb_over_white(x) for x in images], refs)})
    return {"blender_version": version, "ref_spp": ref_spp, "rows": rows}


# -- comparison ------------------------------------------------------------------------------------------------------
def time_to_reach(rows: list[dict], level: float) -> tuple[float | None, str]:
    """Seconds per view to reach ``level`` dB, interpolated on (PSNR, log seconds) between the measured counts:
    (s, 'interpolated'), (s, 'at most': the lowest count is already cleaner), or (None, 'not reached')."""
    pts = sorted((r["psnr_db"], r["view_s"]) for r in rows)
    if level <= pts[0][0]:
        return min(r["view_s"] for r in rows), "at most"
    for (p0, t0), (p1, t1) in zip(pts, pts[1:]):
        if p0 <= level <= p1:
            f = (level - p0) / (p1 - p0) if p1 > p0 else 0.0
            return float(np.exp(np.log(t0) + f * (np.log(t1) - np.log(t0)))), "interpolated"
    return None, "not reached"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--asset", type=Path, default=DEFAULT_ASSET)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--views", type=int, default=3, help="the first N zigzag views")
    ap.add_argument("--spps", default="4,8,16,32,64")
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--samplers", default="multijitter+box,multijitter,independent",
                    help="gcdata samplers (SAMPLER+box: with rays_in_box); the first, with or without +box, compared")
    args = ap.parse_args()
    spps = [int(x) for x in args.spps.split(",")]
    from gcdata.camera import Intrinsics
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render.variant import choose_variant
    from gcdata.trajectory import zigzag
    from gcdata.views import Rig

    asset_path = args.asset
    if not asset_path.is_file():
        from gcdata.samples import write_samples

        asset_path = write_samples(Path(tempfile.mkdtemp()) / "samples", names=["tshirt"])[0]
        print(f"{args.asset} not found; using the embedded sample {asset_path}", file=sys.stderr)
    variant = choose_variant()
    asset = load_asset(asset_path)
    normalised = asset.transformed(normalization_matrix(asset)[0])
    cams = [(v.name, v.camera) for v in zigzag(Rig(Intrinsics.from_fov(40.0, args.resolution), 2.0), 60.0)][:args.views]
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        ours = {s: run_ours(normalised, cams, s, spps, args.ref_spp, work / "ours") for s in args.samplers.split(",")}
        writes = [sequential_write_ratio(normalised, cams, spp, work / "ours", box) for spp, box in ((16, False), (4, True))]
        cycles = run_cycles(normalised, cams, spps, args.ref_spp, work)
    main_sampler = args.samplers.split(",")[0]
    result = {"asset": str(asset_path), "resolution": args.resolution, "views": [n for n, _ in cams],
              "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(), "processor": platform.processor(),
                          "load_average_before": load, "load_average_after": os.getloadavg()},
              "variant": variant, "ours": ours, "writes": writes, "cycles": cycles}

    print(f"asset {asset_path.name}  {args.resolution}^2  views {', '.join(n for n, _ in cams)}  "
          f"({os.cpu_count()} cores, load {load[0]:.2f}; Mitsuba {variant})")
    for w in writes:
        print(f"\nwrites ({w['spp']} spp{', rays in the box' if w['rays_in_box'] else ''}): {w['inline_s']:.3f} s/view "
              f"written in line, {w['behind_s']:.3f} one view written behind the next render "
              f"({w['inline_s'] / w['behind_s']:.2f}x), {w['behind2_s']:.3f} two ({w['inline_s'] / w['behind2_s']:.2f}x); "
              f"RGB pass alone {w['rgb_s']:.3f} s")
    print("\nequal spp: seconds per view (RGB + geometry + files) and PSNR against each renderer's own reference")
    head = f"{'spp':>5}" + "".join(f"{'gcdata ' + s:>28}" for s in ours) + (f"{'Cycles':>22}{'ratio':>8}" if cycles else "")
    print(head)
    for i, spp in enumerate(spps):
        line = f"{spp:>5}"
        for s, o in ours.items():
            r = o["rows"][i]
            line += f"{r['view_s']:>12.3f} s {r['psnr_db']:>5.1f} dB ({r['spp']:>3})"
        if cycles:
            c = cycles["rows"][i]
            line += f"{c['view_s']:>12.3f} s {c['psnr_db']:>5.1f} dB{c['view_s'] / ours[main_sampler]['rows'][i]['view_s']:>7.2f}x"
        print(line)
    equal_noise: dict = {}
    family = main_sampler.partition("+")[0]
    compared = [main_sampler] + [s for s in ours if s.partition("+")[0] == family and s != main_sampler]
    for sampler in compared if cycles else []:
        print(f"\nequal noise: seconds per view to reach a PSNR (gcdata {sampler}; goal >= 5x at each)")
        print(f"{'PSNR':>6}{'gcdata':>14}{'Cycles':>14}{'speed-up':>10}")
        table = equal_noise.setdefault(sampler, {})
        for level in LEVELS_DB:
            to, ko = time_to_reach(ours[sampler]["rows"], level)
            tc, kc = time_to_reach(cycles["rows"], level)
            ratio = tc / to if to and tc else None
            table[str(level)] = {"gcdata_s": to, "gcdata_how": ko, "cycles_s": tc, "cycles_how": kc,
                                 "speedup": ratio}
            fmt = lambda t, k: "not reached" if t is None else f"{'<=' if k == 'at most' else ''}{t:.3f} s"
            print(f"{level:>6.0f}{fmt(to, ko):>14}{fmt(tc, kc):>14}{(f'{ratio:.2f}x' if ratio else '-'):>10}")
    if cycles:
        result["equal_noise"] = equal_noise
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "render_speed.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
