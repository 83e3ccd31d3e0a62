"""Throughput of the two engines: `gcdata render` and `gcdata simulate --task recon,edit` on the same assets with 1
and 2 workers, locally and on a Ray instance started on this machine; Ray's overhead as a ratio; and, from the
measured per-asset CPU time, the time the paper's dataset would take on a 64-core cluster.

    python benchmarks/engine_speed.py [ASSET_DIR ...] [--resolution 512]

Default assets: four shared outfits (the embedded samples without ../shared). Writes
benchmarks/results/engine_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
SHARED = ROOT / ".." / "shared" / "assets" / "garments"
DEFAULT = ("female_casualsuit01", "male_casualsuit01", "male_worksuit01", "female_sportsuit01")
PAPER_TRAIN_ASSETS, PAPER_TEST_ASSETS, CLUSTER_CORES = 4300, 150, 64


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("assets", nargs="*", type=Path)
    ap.add_argument("--resolution", type=int, default=512)
    args = ap.parse_args()
    import ray

    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    work = Path(tempfile.mkdtemp(prefix="gc_engine_"))
    assets = list(args.assets) or [SHARED / a for a in DEFAULT if (SHARED / a).is_dir()]
    if not assets:
        from gcdata.samples import write_samples

        assets = [work / "samples"]
        write_samples(assets[0])
        print("../shared/assets missing: the embedded samples", file=sys.stderr)
    rows = {}
    try:
        # warm: variant probe, kernel cache, imports -- paid once by both engines alike
        render_dataset(assets[:1], work / "warm", load_render_config(None, {"resolution": 64, "spp": 1}),
                       show_progress=False)
        t = time.perf_counter()
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False, configure_logging=False)
        ray_start = time.perf_counter() - t
        for engine in ("local", "ray"):
            for workers in (1, 2):
                key = f"{engine}-{workers}"
                rcfg = load_render_config(None, {"resolution": args.resolution, "engine": engine, "workers": workers})
                scfg = load_simulate_config(None, {"task": "recon,edit", "engine": engine, "workers": workers,
                                                   "report_samples": 0})
                t0 = time.perf_counter()
                s = render_dataset(assets, work / key / "render", rcfg, show_progress=False)
                t1 = time.perf_counter()
                sim = simulate_dataset(work / key / "render", work / key / "pairs", scfg, show_progress=False)
                t2 = time.perf_counter()
                assert s.ok and sim.ok, s.text() + sim.text()
                n = len(s.done)
                rows[key] = {"assets": n, "render_s": t1 - t0, "simulate_s": t2 - t1,
                             "assets_per_min": 60.0 * n / (t2 - t0)}
                print(f"{key:<9} {n} assets: render {t1 - t0:6.1f} s, simulate (recon + 2 edits) {t2 - t1:6.1f} s, "
                      f"{rows[key]['assets_per_min']:5.2f} assets/min", flush=True)
        ray.shutdown()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    cores = os.cpu_count() or 1
    overhead = {w: rows[f"local-{w}"]["assets_per_min"] / rows[f"ray-{w}"]["assets_per_min"] for w in (1, 2)}
    # CPU seconds per asset: the 2-worker local run keeps every core busy
    best = rows["local-2"]
    cpu_s = cores * (best["render_s"] + best["simulate_s"]) / best["assets"]
    # Ray's overhead taken as measured but never below 1 (a cluster adds scheduling and a shared filesystem)
    eta_h = {n: n * cpu_s * max(1.0, overhead[2]) / CLUSTER_CORES / 3600 for n in (PAPER_TRAIN_ASSETS, PAPER_TEST_ASSETS)}
    print(f"Ray instance start {ray_start:.1f} s (once per run); local/Ray throughput: 1 worker {overhead[1]:.2f}x, "
          f"2 workers {overhead[2]:.2f}x")
    print(f"per asset ({args.resolution} px, 10 views, recon pairs + 2 edits): {cpu_s:.1f} CPU s; on {CLUSTER_CORES} "
          f"cores with Ray's measured overhead: {PAPER_TRAIN_ASSETS} assets {eta_h[PAPER_TRAIN_ASSETS]:.1f} h, "
          f"{PAPER_TEST_ASSETS} {eta_h[PAPER_TEST_ASSETS] * 60:.1f} min (data only; evaluation not included)")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "engine_speed.json").write_text(json.dumps({"cores": cores, "resolution": args.resolution, "rows": rows,
                                                       "ray_start_s": ray_start, "overhead": overhead,
                                                       "cpu_s_per_asset": cpu_s, "cluster_hours": eta_h}, indent=1))


if __name__ == "__main__":
    main()
