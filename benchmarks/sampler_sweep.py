"""How the render and protocol defaults were chosen: noise against time for each of Mitsuba's samplers.

Part 1 (the render default): one 512 px view (zigzag +60°) of an outfit, each sampler at several counts, under the
sky and the uniform environment; PSNR of the sRGB image over white against that sampler's own ``--ref-spp`` image
(another seed), and the RGB pass's seconds (best of 3). Part 2 (the protocol's ground truth): two renders with
different seeds at the protocol's view (30°/20°) under the uniform environment, PSNR between them, for independent at
64 spp (the earlier choice) and multijitter at 16 and 24 spp, on four shared assets.

    python benchmarks/sampler_sweep.py [--part 1|2|both] [--ref-spp 2048]

Writes benchmarks/results/sampler_sweep.json.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
ASSETS = ROOT / ".." / "shared" / "assets"
OUTFIT = "garments/female_casualsuit01/female_casualsuit01.obj"
PROTOCOL_ASSETS = ("garments/male_elegantsuit01/male_elegantsuit01.obj", OUTFIT,
                   "garments/male_casualsuit01/male_casualsuit01.obj", "objects/spot/spot.obj")
CURVES = {"independent": (4, 8, 16, 32, 64), "stratified": (4, 16, 64), "multijitter": (4, 8, 16, 24, 32, 64),
          "orthogonal": (4, 9, 25), "ldsampler": (4, 16, 64)}
PROTOCOL_CHOICES = (("independent", 64), ("multijitter", 16), ("multijitter", 24))


def _normalised(rel: str):
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix

    a = load_asset(ASSETS / rel)
    return a.transformed(normalization_matrix(a)[0])


def _srgb(rgba):
    from gcdata.imageio import linear_to_srgb

    return linear_to_srgb(np.clip(rgba[..., :3] + 1.0 - rgba[..., 3:4], 0.0, 1.0))


def curves(ref_spp: int) -> list[dict]:
    from gcdata.camera import Intrinsics
    from gcdata.render.lighting import draw_lighting
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.trajectory import zigzag
    from gcdata.views import Rig

    asset = _normalised(OUTFIT)
    cam = [v.camera for v in zigzag(Rig(Intrinsics.from_fov(40.0, 512), 2.0), 60.0)][1]
    rows = []
    for light in ("sky", "uniform"):
        for sampler, counts in CURVES.items():
            r = SceneRenderer(asset, RenderSettings(spp=counts[0], sampler=sampler,
                                                    lighting=draw_lighting(light, 1.0, None, 0.0, None)))
            ref = _srgb(r.render_rgba(cam, seed=12345, spp=ref_spp))
            for spp in counts:
                r.render_rgba(cam, seed=1, spp=spp)  # compiled outside the timing
                times, errs = [], []
                for s in range(3):
                    t = time.perf_counter()
                    img = r.render_rgba(cam, seed=100 + s, spp=spp)
                    times.append(time.perf_counter() - t)
                    errs.append(np.mean((_srgb(img) - ref) ** 2))
                row = {"lighting": light, "sampler": sampler, "spp_requested": spp, "spp": r.effective_spp(spp),
                       "psnr_db": float(10 * np.log10(1.0 / np.mean(errs))), "rgb_s": min(times)}
                rows.append(row)
                print(f"{light:<8}{sampler:<12}{spp:>4} ({row['spp']:>3}) {row['psnr_db']:6.1f} dB {row['rgb_s']:7.3f} s",
                      flush=True)
    return rows


def protocol() -> list[dict]:
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.layout.render import encode_rgba
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gceval.config import ProtocolConfig
    from gceval.evaluate import composite
    from gceval.metrics import psnr

    p = ProtocolConfig()
    cam = orbit_camera(Intrinsics.from_fov(p.fov_deg, p.resolution), 30.0, 20.0, p.camera_distance)
    rows = []
    for rel in PROTOCOL_ASSETS:
        asset = _normalised(rel)
        for sampler, spp in PROTOCOL_CHOICES:
            r = SceneRenderer(asset, RenderSettings(spp=spp, sampler=sampler))
            r.render_rgba(cam, 0)
            t = time.perf_counter()
            img = [composite(encode_rgba(r.render_rgba(cam, seed)) / 255.0, "white") for seed in (1, 2)]
            row = {"asset": Path(rel).stem, "sampler": sampler, "spp": spp, "two_seed_psnr_db": float(psnr(*img)),
                   "rgb_s": (time.perf_counter() - t) / 2}
            rows.append(row)
            print(f"{row['asset']:<22}{sampler:<12}{spp:>4} {row['two_seed_psnr_db']:6.2f} dB {row['rgb_s']:7.3f} s",
                  flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--part", choices=("1", "2", "both"), default="both")
    ap.add_argument("--ref-spp", type=int, default=2048)
    args = ap.parse_args()
    if not (ASSETS / OUTFIT).is_file():
        raise SystemExit(f"{ASSETS / OUTFIT} not found: this sweep needs ../shared/assets")
    from gcdata.render.variant import choose_variant

    result = {"variant": choose_variant()}
    if args.part in ("1", "both"):
        print("part 1: noise/time per sampler (own reference at", args.ref_spp, "spp)")
        result["curves"] = curves(args.ref_spp)
    if args.part in ("2", "both"):
        print("part 2: protocol ground truth, two seeds")
        result["protocol"] = protocol()
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "sampler_sweep.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
