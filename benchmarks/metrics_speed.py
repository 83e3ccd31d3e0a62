"""Speed (and agreement) of the metrics: LPIPS per 512x512 pair, SSIM per pair, Chamfer 100k points vs a 50k-face mesh.

    PYTHONPATH=. python benchmarks/metrics_speed.py [--torch-python /tmp/venv-torch/bin/python]

Side by side in the same run: Chamfer against trimesh.proximity.closest_point (timed on a subset, scaled linearly;
near-surface and far point sets), LPIPS against the torch ``lpips`` package run in a separate interpreter (see
lpips_torch_ref.py) in alternating rounds, which also cross-checks the values on random images, SSIM against
scikit-image in alternating rounds. Prints a table and writes JSON to benchmarks/results/metrics_speed.json.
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
    ap.add_argument("--open3d-python", default=str(HERE / ".venv-o3d" / "bin" / "python"),
                    help="interpreter with open3d (benchmarks/peers/setup_open3d.sh)")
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

    # SSIM, alternating with skimage (paper settings)
    a64 = A[0].astype(np.float64)
    b64 = B[0].astype(np.float64)
    from skimage.metrics import structural_similarity

    def sk():
        return structural_similarity(a64, b64, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                     data_range=1.0, channel_axis=-1)

    ssim_diff = abs(ssim(a64, b64) - sk())
    t_ours, t_sk = [], []
    for _ in range(args.rounds):
        t_ours.append(best_of(lambda: ssim(a64, b64), args.repeat)[1])
        t_sk.append(best_of(sk, args.repeat)[1])
    sr = [s / o for o, s in zip(t_ours, t_sk)]
    res["ssim_s_per_pair"] = {"median": float(np.median(t_ours)), "skimage_median": float(np.median(t_sk)),
                              "speedup_vs_skimage": float(np.median(sr)), "abs_diff_vs_skimage": ssim_diff}
    rows.append(("SSIM 512x512 pair (ours)", float(np.median(t_ours)),
                 f"skimage {np.median(t_sk):.4f} s: {np.median(sr):.2f}x faster; |diff| {ssim_diff:.1e}"))

    # Chamfer: point-to-mesh distance, 100k points vs a 50k-face open, bumpy sphere (icosphere subdivision 6,
    # radius 1 +- 0.1, first 50k of its 81920 faces). "near": area-uniform surface samples + N(0, 0.01^2) per axis
    # (like predicted garment points, 1% of the size); "far": uniform in the cube [-2, 2]^3 (inside and outside).
    import trimesh
    sph = trimesh.creation.icosphere(subdivisions=6)
    v = sph.vertices * (1 + 0.1 * np.sin(5 * sph.vertices[:, :1]))
    f = sph.faces[:50000]
    mesh = trimesh.Trimesh(v, f, process=False)
    n_pts = 100_000
    cases = {
        "near": sample_surface(mesh, n_pts, np.random.default_rng(1)) + np.random.default_rng(2).normal(
            scale=0.01, size=(n_pts, 3)),
        "far": np.random.default_rng(3).uniform(-2, 2, size=(n_pts, 3)),
    }
    t = time.perf_counter()
    md = MeshDistance(v, f)
    t_build = time.perf_counter() - t
    res["chamfer_point_to_mesh"] = {"faces": len(f), "points": n_pts, "build_s": t_build,
                                    "point_distributions": {
                                        "near": "area-uniform samples on the mesh + N(0, 0.01^2) per axis",
                                        "far": "uniform in [-2, 2]^3 (mesh radius ~1): inside and outside"}}
    # trimesh builds its r-tree on first use: timed once, separately, and not scaled with the number of points
    t = time.perf_counter()
    mesh.triangles_tree
    t_tm_build = time.perf_counter() - t
    res["chamfer_point_to_mesh"]["trimesh_rtree_build_s"] = t_tm_build
    for name, pts in cases.items():
        sub = args.trimesh_subset if name == "near" else max(args.trimesh_subset // 5, 200)
        t = time.perf_counter()
        d = md(pts)
        t_ours = time.perf_counter() - t
        t = time.perf_counter()
        _, dt, _ = trimesh.proximity.closest_point(mesh, pts[:sub])
        t_tm = (time.perf_counter() - t) * len(pts) / sub
        dist = np.abs(d)
        res["chamfer_point_to_mesh"][name] = {
            "ours_query_s": t_ours, "trimesh_query_s_scaled": t_tm, "trimesh_subset": sub,
            "speedup_query": t_tm / t_ours, "speedup_incl_builds": (t_tm + t_tm_build) / (t_ours + t_build),
            "distance_percentiles_5_50_95": [float(x) for x in np.percentile(dist, [5, 50, 95])],
            "max_ours_minus_trimesh": float((d[:sub] - dt).max()),
            "max_trimesh_minus_ours": float((dt - d[:sub]).max())}
        rows.append((f"point-to-mesh 100k {name} pts vs {len(f)} faces", t_ours,
                     f"trimesh {t_tm:.2f} s (query timed on {sub} pts, scaled linearly): {t_tm / t_ours:.1f}x; "
                     f"incl. builds (ours {t_build:.2f} s, trimesh r-tree {t_tm_build:.2f} s): "
                     f"{(t_tm + t_tm_build) / (t_ours + t_build):.1f}x; dist p5/50/95 "
                     + "/".join(f"{x:.3f}" for x in np.percentile(dist, [5, 50, 95]))
                     + f"; ours-trimesh max {float((d[:sub] - dt).max()):.1e}"))

    # Open3D's RaycastingScene.compute_distance (Embree point queries, float32, both cores) on the same inputs, in a
    # separate interpreter, in alternating rounds with ours; values compared against ours (exact, float64)
    if Path(args.open3d_python).exists():
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            np.save(tmp / "v.npy", v)
            np.save(tmp / "f.npy", f)
            for name, pts in cases.items():
                np.save(tmp / f"{name}.npy", pts)
            peer = subprocess.Popen([args.open3d_python, str(HERE / "peers" / "open3d_distance.py")],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
            peer.stdin.write(json.dumps({"vertices": str(tmp / "v.npy"), "faces": str(tmp / "f.npy"), "out": str(tmp),
                                         "points": {n: str(tmp / f"{n}.npy") for n in cases}}) + "\n")
            peer.stdin.flush()
            assert peer.stdout.readline().strip() == "ready"
            for name, pts in cases.items():
                d_ours = md(pts)
                t_o3d, t_us = [], []
                for _ in range(args.rounds):
                    peer.stdin.write(name + "\n")
                    peer.stdin.flush()
                    t_o3d.append(float(peer.stdout.readline()))
                    t = time.perf_counter()
                    md(pts)
                    t_us.append(time.perf_counter() - t)
                ratio = float(np.median([a / b for a, b in zip(t_o3d, t_us)]))
                err = float(np.abs(np.load(tmp / f"{name}.npy") - d_ours).max())
                res["chamfer_point_to_mesh"][name].update({
                    "open3d_query_s_median": float(np.median(t_o3d)), "ours_query_s_median": float(np.median(t_us)),
                    "speedup_vs_open3d": ratio, "open3d_max_abs_error": err})
                rows.append((f"point-to-mesh 100k {name} pts: ours vs Open3D", float(np.median(t_us)),
                             f"Open3D RaycastingScene.compute_distance {np.median(t_o3d):.4f} s: {ratio:.2f}x "
                             f"(median of {args.rounds} alternating rounds); Open3D float32 error up to {err:.1e}"))
            peer.stdin.close()
            peer.wait()
    else:
        print(f"Open3D peer not set up ({args.open3d_python} missing): run benchmarks/peers/setup_open3d.sh",
              file=sys.stderr)

    res["load_avg_at_end"] = os.getloadavg()
    print(f"load average at start {res['machine']['load_avg_at_start']}, at end {res['load_avg_at_end']} "
          f"({os.cpu_count()} cpus)")
    print(f"{'benchmark':44s} {'seconds':>9s}  notes")
    for name, s, note in rows:
        print(f"{name:44s} {s:9.4f}  {note}")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "metrics_speed.json").write_text(json.dumps(res, indent=2))
    print(f"wrote {out / 'metrics_speed.json'}")


if __name__ == "__main__":
    main()
