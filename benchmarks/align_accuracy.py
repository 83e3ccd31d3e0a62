"""How well `--align similarity` undoes a similarity transform of a method's outputs, over many random transforms.

Makes the embedded samples' protocol ground truth at 64 px and the `mirror` floor's outputs on it, then for each
asset and trial moves mirror's points by a random similarity (scale log-uniform in [0.3, 3], a uniformly random
rotation or, every third trial, a Z-up / -Z-front axis turn followed by a random yaw, an offset uniform in [-5, 5]^3)
and aligns the moved copy to the ground truth (points only: the input-view tie-break, which needs the renderer, is
left out here, so front/back turns of a symmetric output count as misses). It reports per asset the recovered
transform against the alignment of the untransformed points (scale ratio, rotation error, how often within 1 degree:
a near-symmetric garment such as the skirt leaves the turn about its axis loosely determined) and what matters for
the scores: the Chamfer distance of the aligned copy relative to that of the aligned original.

    .venv/bin/python benchmarks/align_accuracy.py [--trials 12] [--out build/align_accuracy]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--out", type=Path, default=Path("build/align_accuracy"))
    args = ap.parse_args()

    from scipy.spatial.transform import Rotation

    from gcdata.camera import transform_points
    from gcdata.exchange import load_asset, load_point_cloud
    from gceval.align import estimate_similarity, similarity_parts
    from gceval.metrics import chamfer
    from gceval.config import load_eval_config
    from gceval.run import run_eval

    cfg = load_eval_config(None, {"method": "mirror", "out": str(args.out), "protocol.resolution": 64,
                                  "protocol.spp": 4, "protocol.chamfer_samples": 4000, "protocol.albedo_samples": 2})
    run_eval(cfg, show_progress=False)
    rng = np.random.default_rng(0)
    print(f"{'asset':12s} {'trials':>6s} {'within 1 deg':>12s} {'median rot err':>15s} {'max |scale-1|':>14s} "
          f"{'max |dChamfer|':>14s} {'s per trial':>11s}")
    cham = lambda p, gt: chamfer(p, gt, 4000, np.random.default_rng(2))["chamfer"]
    for aid in ("skirt", "trousers", "tshirt", "tshirt_glb"):
        pts = load_point_cloud(args.out / "mirror" / aid / "points.ply")
        gt = load_asset(args.out / "ground_truth" / aid / "mesh.glb").merged()[:2]
        ref = estimate_similarity(pts, gt, np.random.default_rng(1)).matrix
        c_ref = cham(transform_points(ref, pts), gt)
        errs, scales, secs, dch = [], [], [], []
        for t in range(args.trials):
            s = float(np.exp(rng.uniform(np.log(0.3), np.log(3.0))))
            if t % 3 == 0:
                r = Rotation.from_euler("y", rng.uniform(0, 360), degrees=True).as_matrix() @ \
                    Rotation.from_euler("x", [-90, 90, 180][t % 9 // 3], degrees=True).as_matrix()
            else:
                r = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
            m = np.eye(4)
            m[:3, :3], m[:3, 3] = s * r, rng.uniform(-5, 5, 3)
            moved = pts @ (s * r).T + m[:3, 3]
            t0 = time.perf_counter()
            est = estimate_similarity(moved, gt, np.random.default_rng(1)).matrix
            secs.append(time.perf_counter() - t0)
            both, want = similarity_parts(est @ m), similarity_parts(ref)
            d = np.array(both["rotation"]) @ np.array(want["rotation"]).T
            errs.append(float(np.degrees(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1)))))
            scales.append(both["scale"] / want["scale"])
            dch.append(cham(transform_points(est, moved), gt) / c_ref - 1)
        errs = np.array(errs)
        print(f"{aid:12s} {args.trials:6d} {int((errs < 1).sum()):12d} {np.median(errs):15.3f} "
              f"{np.max(np.abs(np.array(scales) - 1)):14.4f} {np.max(np.abs(dch)):14.2%} {np.mean(secs):11.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
