"""`gcdata render --workers 2` against `--workers 1` on the same assets, in alternating rounds.

    python benchmarks/workers_speed.py [--assets DIR ...] [--rounds 2] [--resolution 512 --spp 32]

Each round renders the assets into a fresh folder with one worker (in process) and with two worker processes
(each with one render thread), as separate `gcdata render` commands, timed end to end (start-up included); the
ratio is taken per round and its median printed. Default assets: four shared outfits (or the embedded samples).
Writes benchmarks/results/workers_speed.json.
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
SHARED = ROOT / ".." / "shared" / "assets" / "garments"
DEFAULT = [SHARED / n for n in ("female_casualsuit01", "female_sportsuit01", "male_casualsuit02", "male_casualsuit04")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--assets", nargs="+", type=Path, default=None)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--spp", type=int, default=32)
    args = ap.parse_args()
    assets = args.assets or [p for p in DEFAULT if p.is_dir()]
    tmp = Path(tempfile.mkdtemp())
    if not assets:
        sys.path.insert(0, str(ROOT))
        from gcdata.samples import write_samples

        write_samples(tmp / "samples")
        assets = [tmp / "samples"]
    flags = ["--resolution", str(args.resolution), "--spp", str(args.spp), "--quiet"]
    times = {1: [], 2: []}
    try:
        for r in range(args.rounds):
            for w in (1, 2) if r % 2 == 0 else (2, 1):
                out = tmp / f"w{w}_r{r}"
                t = time.perf_counter()
                p = subprocess.run([sys.executable, "-m", "gcdata.cli", "render", *map(str, assets), str(out), *flags,
                                    "--workers", str(w)], cwd=ROOT, capture_output=True, text=True)
                times[w].append(time.perf_counter() - t)
                if p.returncode != 0:
                    raise SystemExit(p.stdout + p.stderr)
                shutil.rmtree(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ratios = [a / b for a, b in zip(times[1], times[2])]
    result = {"assets": [str(a) for a in assets], "cpus": os.cpu_count(), "settings": flags[:4], "seconds": times,
              "speedup_workers2_over_1": float(np.median(ratios)), "load_avg": os.getloadavg()}
    print(f"{len(assets)} inputs, {args.resolution} px, {args.spp} spp, {os.cpu_count()} cpus: workers 1 "
          f"{np.median(times[1]):.1f} s, workers 2 {np.median(times[2]):.1f} s -> {np.median(ratios):.2f}x "
          f"(goal >= 1.1; per round {', '.join(f'{x:.2f}' for x in ratios)})")
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "workers_speed.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
