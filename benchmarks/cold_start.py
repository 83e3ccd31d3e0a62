"""Cold start: what the first render on a fresh machine pays for compiling Dr.Jit kernels, against a warm cache.

Each asset is rendered by ``gcdata render`` in a fresh process, first with an empty kernel cache (``--kernel-cache``
pointing at a new folder: every kernel is compiled by LLVM), then again with that cache filled (kernels loaded from
disk), alternating over ``--rounds``. Reported per asset: the command's wall time, the asset's own time from its
meta.json and the first view's RGB pass against the others' (the first view is where kernels are compiled).

    python benchmarks/cold_start.py [ASSET ...] [--rounds 2] [--spp 16]

Default assets: the embedded tshirt sample (three materials) and female_casualsuit01 (one textured material).
Writes benchmarks/results/cold_start.json.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
OUTFIT = ROOT / ".." / "shared" / "assets" / "garments" / "female_casualsuit01"


def render_once(asset_dir: Path, out: Path, cache: Path, spp: int) -> dict:
    cmd = [sys.executable, "-m", "gcdata.cli", "render", str(asset_dir), str(out), "--quiet", "--force",
           "--spp", str(spp), "--kernel-cache", str(cache)]
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"gcdata render failed: {r.stderr[-2000:]}")
    (meta_path,) = list(out.glob("*/meta.json"))
    meta = json.loads(meta_path.read_text())
    views = meta["timings"]["views"]
    return {"wall_s": wall, "asset_s": meta["timings"]["total_s"], "first_view_rgb_s": views[0]["rgb_s"],
            "other_views_rgb_s": float(np.mean([v["rgb_s"] for v in views[1:]])), "parts": len(meta["parts"]),
            "kernels_cached": len(list((cache / ".drjit").glob("*")))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("assets", nargs="*", type=Path)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--spp", type=int, default=16)
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="gc_cold_"))
    assets = list(args.assets)
    if not assets:
        from gcdata.samples import write_samples

        assets = [write_samples(work / "samples", names=["tshirt"])[0].parent]
        if OUTFIT.is_dir():
            assets.append(OUTFIT)
        else:
            print(f"{OUTFIT} missing: only the sample", file=sys.stderr)
    results = {}
    try:
        for a in assets:
            rows = {"cold": [], "warm": []}
            for r in range(args.rounds):
                cache = work / f"cache_{a.name}_{r}"
                rows["cold"].append(render_once(a, work / f"out_{a.name}", cache, args.spp))
                rows["warm"].append(render_once(a, work / f"out_{a.name}", cache, args.spp))
                shutil.rmtree(cache)
            results[a.name] = rows
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"{'asset':<22}{'parts':>6}{'':>6}{'command s':>11}{'asset s':>9}{'1st view RGB':>14}{'others':>9}{'kernels':>9}")
    for name, rows in results.items():
        for kind in ("cold", "warm"):
            med = {k: float(np.median([x[k] for x in rows[kind]])) for k in rows[kind][0]}
            print(f"{name:<22}{int(med['parts']):>6}{kind:>6}{med['wall_s']:>11.2f}{med['asset_s']:>9.2f}"
                  f"{med['first_view_rgb_s']:>14.3f}{med['other_views_rgb_s']:>9.3f}{int(med['kernels_cached']):>9}")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "cold_start.json").write_text(json.dumps({"spp": args.spp, "cpu_count": os.cpu_count(),
                                                     "results": results}, indent=1))


if __name__ == "__main__":
    main()
