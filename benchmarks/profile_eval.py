"""Where the time of one `gceval run` asset goes: seconds per phase and the share spent in each library.

    python benchmarks/profile_eval.py [--asset PATH] [--methods mirror,oracle,ours] [--resolution 512] [--top N]

The asset's protocol ground truth is rendered once (cached under benchmarks/results/profile_eval/), then each
method's `evaluate_asset` (method + files + scoring, exactly what `gceval run` does per asset) runs under cProfile
in this process, after one warm-up `mirror` run that compiles the render kernels. Printed per method:

* phases (wall seconds, cumulative over the calls, so nested phases are shown under their parent): the initial
  depth D_0, the progressive loop with its warps, completions and merges, meshing, the synthesized novel views, the
  unlit renders of the reconstruction, the image metrics, CVCS, Chamfer and the files;
* the share of the main thread's time spent in the toolkit's Python, numpy/scipy, Mitsuba/Dr.Jit, pymeshlab,
  libigl, image codecs and the rest (cProfile's own time per function, classified by the module it belongs to).
  Work on other threads (the file writer, LPIPS's thread pool, Dr.Jit's own threads) shows as the time the main
  thread waits for it, under the phase that waits.

cProfile adds overhead to Python-heavy code (roughly 1.1-1.5x here); the phase shares, not the absolute seconds, are
what to read, and `timings` in each `metrics.json` of a plain `gceval run` gives the unprofiled totals.
Writes benchmarks/results/profile_eval.json.
"""
from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
DEFAULT_ASSET = ROOT / ".." / "shared" / "assets" / "garments" / "female_casualsuit01" / "female_casualsuit01.obj"

# phase -> (path fragment of the defining file, function name), reported as cumulative wall time; indented = nested
PHASES = [
    ("method: reconstruct", "gceval/methods/", "reconstruct"),
    ("  D_0 (depth estimator)", "gceval/completers/", "estimate"),
    ("  progressive loop steps", "gcdata/progressive/engine.py", "step"),
    ("    warps (splat)", "gcdata/progressive/splat.py", "splat"),
    ("    image completion", "gceval/completers/", "complete_image"),
    ("    depth completion", "gceval/completers/", "complete_depth"),
    ("    occlusion measure", "gcdata/progressive/measures.py", "unseen_occlusion"),
    ("    hole opening", "gcdata/progressive/measures.py", "open_holes"),
    ("  meshing (Screened Poisson)", "gceval/meshing.py", "poisson_mesh"),
    ("method: synthesize (novel views)", "gceval/methods/", "synthesize"),
    ("scoring: unlit renders", "gcdata/render/scene.py", "render_albedo"),
    ("scoring: image metrics", "gceval/metrics/__init__.py", "image_metrics"),
    ("  LPIPS", "gceval/metrics/lpips.py", "__call__"),
    ("  SSIM", "gceval/metrics/image.py", "ssim"),
    ("scoring: CVCS", "gceval/evaluate.py", "cvcs_or_none"),
    ("scoring: Chamfer + F-score", "gceval/metrics/chamfer.py", "chamfer"),
    ("files: PNG writes", "gcdata/imageio.py", "write_png"),
    ("files: PLY writes", "gcdata/exchange/ply.py", "write_colored_mesh"),
]

LIBRARIES = [  # (label, fragments of a profiled function's file or name), first match wins
    ("Mitsuba/Dr.Jit", ("mitsuba", "drjit")),
    ("pymeshlab", ("pymeshlab",)),
    ("libigl", ("/igl/", "igl.", "'igl")),
    ("image codecs (PIL, OpenEXR, zlib)", ("PIL", "OpenEXR", "zlib", "png")),
    ("numpy/scipy", ("numpy", "scipy")),
    ("waiting on threads (locks, futures)", ("acquire", "threading.py", "concurrent/futures", "'wait'")),
    ("toolkit Python (gcdata, gceval)", ("/gcdata/", "/gceval/")),
]


def classify(func: tuple) -> str:
    filename, _, name = func
    text = f"{filename} {name}"
    for label, frags in LIBRARIES:
        if any(f in text for f in frags):
            return label
    return "other (Python stdlib, builtins, trimesh)"


def phase_times(stats: pstats.Stats) -> dict[str, float]:
    out = {}
    for label, frag, name in PHASES:
        out[label] = sum(v[3] for (fn, _, fname), v in stats.stats.items()  # type: ignore[attr-defined]
                         if fname == name and frag in fn.replace("\\", "/"))
    return out


def library_shares(stats: pstats.Stats) -> dict[str, float]:
    total: dict[str, float] = {}
    for func, v in stats.stats.items():  # type: ignore[attr-defined]
        total[classify(func)] = total.get(classify(func), 0.0) + v[2]
    return dict(sorted(total.items(), key=lambda kv: -kv[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--asset", default=str(DEFAULT_ASSET))
    ap.add_argument("--methods", default="mirror,oracle,ours")
    ap.add_argument("--resolution", type=int, default=None, help="default: the protocol's")
    ap.add_argument("--top", type=int, default=0, help="also print the N functions with the most own time")
    args = ap.parse_args()
    asset = Path(args.asset).resolve()
    if not asset.is_file():
        sys.exit(f"{asset}: asset not found (the shared assets live in ../shared/assets)")

    from gcdata.layout.render import RenderDir
    from gcdata.render import load_render_config, render_dataset
    from gcdata.render.variant import choose_variant
    from gceval.config import load_eval_config
    from gceval.evaluate import evaluate_asset
    from gceval.methods import METHODS
    from gceval.results import RunDir

    work = HERE / "results" / "profile_eval"
    over = {"resolution": args.resolution} if args.resolution else {}
    cfg0 = load_eval_config(None, over)
    choose_variant()
    t = time.perf_counter()
    s = render_dataset([asset], work / "gt", load_render_config(None, cfg0.protocol.render_settings()),
                       show_progress=False)
    if not s.ok:
        sys.exit(s.text())
    gt_seconds = time.perf_counter() - t
    key = (s.done + s.skipped)[0]  # this asset's render (the folder may hold other assets profiled before)
    gt = RenderDir(work / "gt").asset(key)
    report = {"asset": asset.name, "resolution": cfg0.protocol.resolution, "ground_truth_render_s": gt_seconds,
              "methods": {}}
    print(f"asset {asset.name}, {cfg0.protocol.resolution} px; ground truth {'rendered' if s.done else 'cached'} "
          f"({gt_seconds:.1f} s)")
    for name in args.methods.split(","):
        cfg = load_eval_config(None, {**over, "method": name})
        if not report["methods"]:  # warm-up: compile the render kernels once, outside the profile
            evaluate_asset(gt, METHODS.build("mirror", cfg.options), "mirror", cfg,
                           RunDir(work / "warm").asset(gt.asset_id), "profile")
        method = METHODS.build(cfg.method, cfg.options)
        prof = cProfile.Profile()
        t = time.perf_counter()
        prof.enable()
        metrics = evaluate_asset(gt, method, name, cfg, RunDir(work / "runs" / name).asset(gt.asset_id), "profile")
        prof.disable()
        wall = time.perf_counter() - t
        stats = pstats.Stats(prof)
        phases, libs = phase_times(stats), library_shares(stats)
        own = sum(libs.values())
        print(f"\n== {name}: {wall:.1f} s profiled (its metrics.json timings: "
              f"{json.dumps(metrics['timings'])})")
        for label, sec in phases.items():
            if sec > 0:
                print(f"  {label:<40} {sec:8.2f} s  {100 * sec / wall:5.1f}%")
        print("  main thread's own time by library:")
        for label, sec in libs.items():
            print(f"    {label:<38} {sec:8.2f} s  {100 * sec / own:5.1f}%")
        if args.top:
            print(f"  top {args.top} functions by own time (s, calls):")
            rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:args.top]  # type: ignore[attr-defined]
            for (fn, line, fname), v in rows:
                print(f"    {v[2]:7.2f} s {v[1]:7d}  {Path(fn).name}:{line} {fname}")
        report["methods"][name] = {"wall_s": wall, "phases_s": phases, "library_s": libs,
                                   "metrics_timings": metrics["timings"]}
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "profile_eval.json").write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
