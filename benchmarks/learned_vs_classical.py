"""`ours` with the learned completers against `ours` with the classical ones and against `mirror`, side by side, on
the held-out outfits of ``benchmarks/learned_split.json`` (never trained on, not even deformed).

    .venv/bin/python benchmarks/learned_vs_classical.py [--resolution 512] [--out benchmarks/results/learned] \
        [--weights DIR] [--oracle-components]

Runs ``gceval run --method ours --completer learned``, ``--completer classical`` and ``--method mirror`` (one shared
protocol ground truth; each run resumes), then prints per asset and on average the reconstruction PSNR / LPIPS /
Chamfer / F-score and the novel-view PSNR / LPIPS, the paired tests of the leaderboard
(:func:`gceval.leaderboard.paired_test`: sign-flip permutation and sign test, two-sided) of learned against
classical and against mirror, the per-asset method time ratio learned / classical, and the issue's goals, each met
or not. ``--oracle-components`` adds the component table: `ours` with one learned completer swapped for the oracle's
at a time.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
METRICS = [("reconstruction", "psnr", "recon PSNR", +1, 2), ("reconstruction", "lpips", "recon LPIPS", -1, 4),
           ("reconstruction", "chamfer", "Chamfer", -1, 5), ("reconstruction", "fscore", "F-score", +1, 3),
           ("nvs", "psnr", "NVS PSNR", +1, 2),
           ("nvs", "lpips", "NVS LPIPS", -1, 4)]


def gceval_run(name: str, args: list, common: list) -> Path:
    cmd = [str(BIN / "gceval"), "run", *map(str, args), *map(str, common), "--name", name, "--quiet"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=False)
    return Path(str(common[common.index("--out") + 1])) / name / "summary.json"


def per_asset(summary: dict, assets: list[str]) -> dict:
    out = {}
    for table, metric, *_ in METRICS:
        out[(table, metric)] = np.array([summary["assets"][a][table][metric] for a in assets], np.float64)
    out["time"] = np.array([summary["assets"][a]["timings"]["method_s"] for a in assets], np.float64)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "learned")
    ap.add_argument("--assets", type=Path, default=ROOT.parent / "shared" / "assets")
    ap.add_argument("--weights", default=None, help="folder of f_img.onnx, f_depth.onnx (default: the shipped ones)")
    ap.add_argument("--oracle-components", action="store_true", help="also the component table (slow)")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    from gceval.leaderboard import paired_test

    split = ROOT / "benchmarks" / "learned_split.json"
    held = json.loads(split.read_text())["splits"]["test"]
    out = a.out / f"r{a.resolution}"
    common = ["--assets", a.assets, "--split", split, "--resolution", a.resolution, "--out", out, "--seed", a.seed]
    weights = ["--learned-weights", a.weights] if a.weights else []
    runs = {"learned": gceval_run("ours-learned", ["--method", "ours", "--completer", "learned", *weights], common),
            "classical": gceval_run("ours-classical", ["--method", "ours", "--completer", "classical"], common),
            "mirror": gceval_run("mirror", ["--method", "mirror"], common)}
    if a.oracle_components:
        for flag, short in (("--depth-estimator", "D0"), ("--image-completer", "img"), ("--depth-completer", "depth")):
            runs[f"learned, oracle {short}"] = gceval_run(
                f"ours-learned-oracle-{short}", ["--method", "ours", "--completer", "learned", *weights, flag, "oracle"],
                common)
    docs = {k: json.loads(p.read_text()) for k, p in runs.items()}
    assets = [x for x in held if all(d["assets"].get(x, {}).get("status") == "complete" for d in docs.values())]
    missing = sorted(set(held) - set(assets))
    vals = {k: per_asset(d, assets) for k, d in docs.items()}
    print(f"\nheld-out assets: {len(assets)} of {len(held)} complete at {a.resolution} px"
          + (f" (incomplete in some run: {', '.join(missing)})" if missing else ""))
    head = f"{'asset':<22}{'run':<24}" + "".join(f"{lab:>12}" for _, _, lab, _, _ in METRICS) + f"{'method s':>10}"
    print(head)
    for i, x in enumerate(assets):
        for k in runs:
            v = vals[k]
            print(f"{x:<22}{k:<24}" + "".join(f"{v[(t, m)][i]:>12.{d}f}" for t, m, _, _, d in METRICS)
                  + f"{v['time'][i]:>10.1f}")
    print()
    for k in runs:
        v = vals[k]
        print(f"{'mean':<22}{k:<24}" + "".join(f"{v[(t, m)].mean():>12.{d}f}" for t, m, _, _, d in METRICS)
              + f"{v['time'].mean():>10.1f}")
    rng = np.random.default_rng(a.seed)
    print("\npaired tests (two-sided; learned minus other; permutation p / sign p):")
    tests = {}
    for other in ("classical", "mirror"):
        parts = []
        for t, m, lab, sign, d in METRICS:
            r = paired_test(vals["learned"][(t, m)], vals[other][(t, m)], rng)
            tests[(other, t, m)] = r
            parts.append(f"{lab} {r['mean_difference']:+.{d}f} (p {r['p_permutation']:.3f} / {r['p_sign']:.3f})")
        print(f"  vs {other}: " + "; ".join(parts))
    ratio = vals["learned"]["time"] / vals["classical"]["time"]
    print("\nmethod time learned / classical per asset: " + ", ".join(f"{x} {r:.2f}" for x, r in zip(assets, ratio))
          + f"; max {ratio.max():.2f}, mean {ratio.mean():.2f}")
    L, C = vals["learned"], vals["classical"]
    goals = [
        ("Chamfer <= 0.7x classical", L[("reconstruction", "chamfer")].mean()
         <= 0.7 * C[("reconstruction", "chamfer")].mean(),
         f"{L[('reconstruction', 'chamfer')].mean() / C[('reconstruction', 'chamfer')].mean():.2f}x"),
        ("recon PSNR >= classical + 1 dB", L[("reconstruction", "psnr")].mean() >= C[("reconstruction", "psnr")].mean() + 1,
         f"{L[('reconstruction', 'psnr')].mean() - C[('reconstruction', 'psnr')].mean():+.2f} dB"),
        ("NVS PSNR >= classical + 1 dB", L[("nvs", "psnr")].mean() >= C[("nvs", "psnr")].mean() + 1,
         f"{L[('nvs', 'psnr')].mean() - C[('nvs', 'psnr')].mean():+.2f} dB"),
        ("NVS LPIPS below classical", L[("nvs", "lpips")].mean() < C[("nvs", "lpips")].mean(),
         f"{L[('nvs', 'lpips')].mean() - C[('nvs', 'lpips')].mean():+.4f}"),
        ("better than mirror on every metric, p < 0.05", all(
            sign * tests[("mirror", t, m)]["mean_difference"] > 0 and tests[("mirror", t, m)]["p_permutation"] < 0.05
            for t, m, _, sign, _ in METRICS), ", ".join(
            f"{lab} p {tests[('mirror', t, m)]['p_permutation']:.3f}" for t, m, lab, _, _ in METRICS)),
        ("method time <= 2x classical per asset", bool(ratio.max() <= 2.0), f"max {ratio.max():.2f}x"),
    ]
    print("\ngoals (issue 20):")
    for name, ok, detail in goals:
        print(f"  [{'met' if ok else 'NOT met'}] {name}: {detail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
