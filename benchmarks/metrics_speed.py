"""Speed (and agreement) of the metrics: LPIPS per 512x512 pair, SSIM per pair, Chamfer 100k points vs a 50k-face mesh.

    PYTHONPATH=. python benchmarks/metrics_speed.py [--torch-python /tmp/venv-torch/bin/python]

Side by side in the same run: Chamfer against trimesh.proximity.closest_point (timed on a subset, scaled linearly),
LPIPS against the torch ``lpips`` package run in a separate interpreter (see lpips_torch_ref.py), which also cross-checks
the values on random images. Prints a table and writes JSON to benchmarks/results/metrics_speed.json.
"""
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
sys.path.insert(0, str(HERE.parent))

from gceval.metrics import LPIPS, MeshDistance, sample_surface, ssim  # noqa: E402
from gceval.metrics.lpips import find_weights  # noqa: E402


def best_of(f, n):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts), float(np.median(ts))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--torch-python", default="/tmp/venv-torch/bin/python")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--trimesh-subset", type=int, default=5000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "load_avg_at_start": os.getloadavg()}}
    rows = []

    # LPIPS: numpy and torch (a separate interpreter, idle while we time ours) in alternating rounds, so both see the
    # same machine load; the ratio is taken per round and its median reported.
    lp = LPIPS()
    A = rng.random((4, 512, 512, 3)).astype(np.float32)
    B = np.clip(A + 0.2 * rng.standard_normal(A.shape).astype(np.float32), 0, 1)
    lp(A[0], B[0])
    ours = [lp(a, b) for a, b in zip(A, B)]
    direct = lp.batch(A, B, direct=True)
    res["lpips_max_abs_diff_winograd_vs_direct_im2col"] = float(np.max(np.abs(np.array(ours) - direct)))
    proc = None
    if Path(args.torch_python).exists():
        tmpd = tempfile.TemporaryDirectory()
        np.save(f"{tmpd.name}/a.npy", A)
        np.save(f"{tmpd.name}/b.npy", B)
        cfg = {"a": f"{tmpd.name}/a.npy", "b": f"{tmpd.name}/b.npy", "weights": str(find_weights()),
               "threads": os.cpu_count(), "serve": True}
        proc = subprocess.Popen([args.torch_python, str(HERE / "lpips_torch_ref.py")], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        proc.stdin.write(json.dumps(cfg) + "\n")
        proc.stdin.flush()
        line = proc.stdout.readline()
        if not line:
            res["torch_error"] = proc.stderr.read().strip().splitlines()[-1:]
            proc = None
        else:
            torch_res = json.loads(line)
    t_np, t_torch, ratios = [], [], []
    for _ in range(args.rounds):
        time.sleep(0.2)  # let the other process's BLAS/OpenMP threads stop spinning
        tn = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            lp(A[0], B[0])
            tn.append(time.perf_counter() - t)
        t_np.append(float(np.median(tn)))
        if proc is not None:
            time.sleep(0.2)
            proc.stdin.write(f"{args.repeat}\n")
            proc.stdin.flush()
            t_torch.append(float(np.median(json.loads(proc.stdout.readline()))))
            ratios.append(t_torch[-1] / t_np[-1])
    res["lpips_numpy_s_per_pair"] = {"median": float(np.median(t_np)), "min": float(np.min(t_np)), "rounds": t_np}
    rows.append(("LPIPS 512x512 pair (numpy)", float(np.median(t_np)),
                 f"{args.rounds} rounds x {args.repeat} calls, median; vs direct im2col: max |diff| "
                 f"{res['lpips_max_abs_diff_winograd_vs_direct_im2col']:.1e}"))
    if proc is not None:
        proc.stdin.write("\n")
        proc.stdin.close()
        proc.wait()
        diff = float(np.max(np.abs(np.array(ours) - np.array(torch_res["values"]))))
        torch_res.update(max_abs_diff_vs_numpy=diff, seconds_per_pair=float(np.median(t_torch)), rounds=t_torch)
        res["lpips_torch"] = torch_res
        ratio = float(np.median(ratios))
        rows.append(("LPIPS 512x512 pair (torch lpips)", float(np.median(t_torch)),
                     f"torch/numpy time ratio {ratio:.2f} (median of per-round ratios, range "
                     f"{min(ratios):.2f}-{max(ratios):.2f}): numpy is {ratio:.2f}x torch speed; max |diff| {diff:.2e}"))
        res["lpips_speed_ratio_torch_over_numpy"] = ratio
        res["lpips_speed_ratio_rounds"] = ratios
    else:
        rows.append(("LPIPS torch reference", float("nan"), "not run: " + str(res.get("torch_error", "no torch python"))))

    # SSIM
    a64 = A[0].astype(np.float64)
    b64 = B[0].astype(np.float64)
    tmin, tmed = best_of(lambda: ssim(a64, b64), args.repeat)
    from skimage.metrics import structural_similarity
    smin, smed = best_of(lambda: structural_similarity(a64, b64, gaussian_weights=True, sigma=1.5,
                                                       use_sample_covariance=False, data_range=1.0,
                                                       channel_axis=-1), args.repeat)
    res["ssim_s_per_pair"] = {"median": tmed, "skimage_median": smed}
    rows.append(("SSIM 512x512 pair", tmed, f"skimage {smed:.4f} s"))

    # Chamfer: 100k points near a ~50k-face closed-ish surface
    import trimesh
    sph = trimesh.creation.icosphere(subdivisions=6)
    v = sph.vertices * (1 + 0.1 * np.sin(5 * sph.vertices[:, :1]))
    f = sph.faces[:50000]
    mesh = trimesh.Trimesh(v, f, process=False)
    pts = sample_surface(mesh, 100_000, np.random.default_rng(1)) + np.random.default_rng(2).normal(
        scale=0.01, size=(100_000, 3))
    t = time.perf_counter()
    d = MeshDistance(v, f)(pts)
    t_ours = time.perf_counter() - t
    sub = args.trimesh_subset
    t = time.perf_counter()
    _, dt, _ = trimesh.proximity.closest_point(mesh, pts[:sub])
    t_tm = (time.perf_counter() - t) * len(pts) / sub
    res["chamfer_point_to_mesh"] = {
        "points": len(pts), "faces": len(f), "ours_s": t_ours, "trimesh_s_scaled": t_tm, "trimesh_subset": sub,
        "speedup": t_tm / t_ours, "max_ours_minus_trimesh": float((d[:sub] - dt).max()),
        "max_trimesh_minus_ours": float((dt - d[:sub]).max())}
    rows.append((f"point-to-mesh 100k pts vs {len(f)} faces", t_ours,
                 f"trimesh {t_tm:.2f} s (timed on {sub}, scaled): {t_tm / t_ours:.1f}x"))

    res["load_avg_at_end"] = os.getloadavg()
    print(f"{'benchmark':42s} {'seconds':>9s}  notes")
    for name, s, note in rows:
        print(f"{name:42s} {s:9.4f}  {note}")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "metrics_speed.json").write_text(json.dumps(res, indent=2))
    print(f"wrote {out / 'metrics_speed.json'}")


if __name__ == "__main__":
    main()
