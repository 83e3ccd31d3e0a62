"""Cost of scoring one asset under the protocol, against rendering that asset's protocol ground truth.

    python benchmarks/eval_speed.py [--asset PATH] [--rounds 3]

Scoring = what the evaluator does beyond the method's own inference: render the method's mesh at the 12 + 6
protocol views, every image metric (LPIPS, PSNR, SSIM per view, CVCS), Chamfer and F-score, and the files. The
scored outputs are the oracle's, read back through `precomputed` (its inference is excluded). Meshing a point-only
prediction (Screened Poisson at the default depth) is timed separately. Ground truth = `gcdata render` of the asset
under the protocol (512 px, 24 spp multijitter, 18 views, every file). Each part runs in its own process, in alternating rounds,
after a warm-up that compiles the kernels; the ratio is per round, median reported, with each part's peak memory.
Writes benchmarks/results/eval_speed.json.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEFAULT_ASSET = ROOT / ".." / "shared" / "assets" / "garments" / "female_casualsuit01" / "female_casualsuit01.obj"

PART = r"""
import json, sys, time
from pathlib import Path
kind, work, asset = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
from gceval.config import load_eval_config
from gcdata.render.variant import choose_variant
choose_variant()
t = time.perf_counter()
if kind == "render":
    from gcdata.render import load_render_config, render_dataset
    cfg = load_eval_config()
    s = render_dataset([Path(asset)], work / "render_round", load_render_config(None, {**cfg.protocol.render_settings(), "force": True}), show_progress=False)
    assert s.ok, s.text()
    seconds = time.perf_counter() - t
else:
    from gceval.run import run_eval
    pred = work / ("pred_points" if kind == "meshing" else "pred")
    cfg = load_eval_config(None, {"method": "precomputed", "options.pred": str(pred), "data": str(work / "gt"),
                                  "out": str(work / "eval"), "name": kind, "force": True})
    s, doc = run_eval(cfg, show_progress=False)
    assert s.ok, s.text()
    m = json.loads((work / "eval" / kind / s.done[0] / "metrics.json").read_text())
    seconds = m["timings"]["scoring_s"]
# VmHWM, not ru_maxrss: Linux carries a parent's ru_maxrss into the child across fork and exec
hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:"))
print(json.dumps({"seconds": seconds, "peak_rss_mb": hwm / 1024.0}))
"""


def part(kind: str, work: Path, asset: Path) -> dict:
    r = subprocess.run([sys.executable, "-c", PART, kind, str(work), str(asset)], capture_output=True, text=True,
                       cwd=ROOT)
    if r.returncode != 0:
        raise SystemExit(f"{kind} failed:\n{r.stdout}\n{r.stderr}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--asset", type=Path, default=DEFAULT_ASSET)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from gceval.config import load_eval_config
    from gceval.run import run_eval

    asset = args.asset
    if not asset.is_file():
        from gcdata.samples import write_samples

        asset = write_samples(Path(tempfile.mkdtemp()) / "samples", names=["tshirt"])[0]
        print(f"{args.asset} not found; using the embedded sample {asset}", file=sys.stderr)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # the ground truth and the oracle's outputs to score (not timed)
        s, doc = run_eval(load_eval_config(None, {"method": "oracle", "assets": str(asset.parent), "out": str(work / "setup")}),
                          show_progress=False)
        assert s.ok, s.text()
        aid = s.done[0]
        shutil.copytree(work / "setup" / "ground_truth", work / "gt")
        shutil.copytree(work / "setup" / "oracle" / aid, work / "pred" / aid)
        (work / "pred_points" / aid).mkdir(parents=True)
        shutil.copy(work / "pred" / aid / "points.ply", work / "pred_points" / aid / "points.ply")
        rows = {"render": [], "scoring": [], "meshing": []}
        for _ in range(args.rounds):
            for kind in rows:
                rows[kind].append(part(kind, work, asset))
        oracle = doc["assets"][aid]["reconstruction"]
    med = {k: float(np.median([r["seconds"] for r in v])) for k, v in rows.items()}
    ratio = float(np.median([s["seconds"] / r["seconds"] for s, r in zip(rows["scoring"], rows["render"])]))
    ratio_m = float(np.median([s["seconds"] / r["seconds"] for s, r in zip(rows["meshing"], rows["render"])]))
    result = {"asset": str(asset), "cpus": os.cpu_count(), "rounds": rows, "median_s": med,
              "scoring_over_ground_truth_render": ratio, "point_only_scoring_over_ground_truth_render": ratio_m,
              "peak_rss_mb": {k: max(r["peak_rss_mb"] for r in v) for k, v in rows.items()},
              "oracle_scores": {k: oracle[k] for k in ("psnr", "ssim", "lpips", "chamfer", "fscore")}}
    print(f"asset {asset.name} ({os.cpu_count()} cpus), median of {args.rounds} alternating rounds:")
    print(f"  protocol ground truth render (18 views, 512 px, 24 spp multijitter, all files): {med['render']:.2f} s, "
          f"peak {result['peak_rss_mb']['render']:.0f} MB")
    print(f"  scoring a method's mesh (18 renders, all metrics, Chamfer): {med['scoring']:.2f} s, "
          f"peak {result['peak_rss_mb']['scoring']:.0f} MB -> scoring / ground truth = {ratio:.2f} (goal < 1)")
    print(f"  scoring a point-only prediction (+ Screened Poisson meshing): {med['meshing']:.2f} s -> "
          f"{ratio_m:.2f} of the ground truth render")
    print(f"  the scored oracle: PSNR {oracle['psnr']:.2f}, SSIM {oracle['ssim']:.3f}, LPIPS {oracle['lpips']:.3f}, "
          f"Chamfer {oracle['chamfer']:.5f}")
    out = HERE / "results"
    out.mkdir(exist_ok=True)
    (out / "eval_speed.json").write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
