"""`gceval run --method ours` (or another method) per asset: this tree against an earlier commit of the toolkit,
side by side in one script, with every metric's change.

    python benchmarks/pipeline_speed.py [--method ours] [--before a579b72] [--assets DIR] [--rounds 1]

Peers, each a plain `gceval run` with its defaults in its own process on the same assets (default: the embedded
samples, at the protocol's 512 px), both given one copy of the same ground-truth render:

* ``before``: the toolkit at ``--before`` (default a579b72, the last commit before issue 25's changes), checked out
  with `git worktree` under the results folder and run from there with this venv;
* ``after``: this tree (issue 25: `ours` meshes at Poisson depth 8 with one colour subdivision, the evaluator keeps
  depth 9 for point-only methods, one worker process per core, the contact sheet loads each mesh once).

Printed: wall seconds per asset of each peer (the whole command's wall time over its assets: what a user waits),
their ratio per round (median over rounds; the peers alternate), the method's own seconds per asset
(``timings.method_s``), and per asset every metric's change between the peers. Writes
benchmarks/results/pipeline_speed_METHOD.json.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PEERS = ("before", "after")
METRICS = [("reconstruction", k) for k in ("psnr", "ssim", "lpips", "chamfer", "fscore")] + \
          [("nvs", k) for k in ("psnr", "ssim", "lpips", "cvcs")]


def gceval(tree: Path, *args: str) -> None:
    """`gceval ARGS` with the toolkit of ``tree`` (this venv's dependencies)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    subprocess.run([sys.executable, "-c", "import sys; from gceval.cli import main; sys.exit(main())", *args],
                   check=True, stdout=subprocess.DEVNULL, cwd=tree, env=env)


def checkout(ref: str, out: Path) -> Path:
    """A `git worktree` of ``ref`` under ``out`` (made once)."""
    tree = out / f"tree-{ref}"
    if not (tree / "gceval").is_dir():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--force", str(tree), ref], check=True,
                       stdout=subprocess.DEVNULL)
    return tree


def run_peer(name: str, tree: Path, method: str, assets: list[str], out: Path) -> tuple[float, dict]:
    results = out / name
    shutil.rmtree(results, ignore_errors=True)
    shutil.copytree(out / "shared" / "ground_truth", results / "ground_truth")  # the one ground truth, not timed
    t = time.perf_counter()
    gceval(tree, "run", "--method", method, "--name", method, "--out", str(results), *assets)
    wall = time.perf_counter() - t
    per_asset = {m.parent.name: json.loads(m.read_text()) for m in (results / method).glob("*/metrics.json")}
    return wall, per_asset


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--method", default="ours")
    ap.add_argument("--before", default="a579b72", help="the earlier commit (a git ref of this repository)")
    ap.add_argument("--assets", default=None, help="folder of garment files (default: the embedded samples)")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--out", default=str(HERE / "results" / "pipeline_speed"))
    args = ap.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    assets = ["--assets", str(Path(args.assets).resolve())] if args.assets else []
    trees = {"before": checkout(args.before, out), "after": ROOT}
    # the ground truth once (a mirror run renders it into shared/ground_truth; its scores are not used)
    if not (out / "shared" / "ground_truth" / "index.json").is_file():
        gceval(ROOT, "run", "--method", "mirror", "--out", str(out / "shared"), *assets)
    rounds = []
    for r in range(args.rounds):
        order = list(PEERS) if r % 2 == 0 else list(PEERS)[::-1]
        got = {name: run_peer(name, trees[name], args.method, assets, out) for name in order}
        rounds.append(got)
        n = len(got["before"][1])
        print(f"round {r + 1}: before {got['before'][0] / n:.1f} s/asset, after {got['after'][0] / n:.1f} s/asset "
              f"({got['before'][0] / got['after'][0]:.2f}x), {n} assets", flush=True)
    last = rounds[-1]
    before, after = last["before"][1], last["after"][1]
    n = len(before)
    changes = {}
    for asset in sorted(before):
        changes[asset] = {f"{p}.{k}": round(float(after[asset][p][k]) - float(before[asset][p][k]), 6)
                          for p, k in METRICS if before[asset][p].get(k) is not None}
    ratio = float(np.median([g["before"][0] / g["after"][0] for g in rounds]))
    res = {"method": args.method, "assets": n, "cpu_count": os.cpu_count(), "before": args.before,
           "wall_s_per_asset": {k: round(float(np.median([g[k][0] for g in rounds])) / n, 2) for k in PEERS},
           "method_s_per_asset": {k: round(float(np.mean([m["timings"]["method_s"] for m in last[k][1].values()])), 2)
                                  for k in PEERS},
           "speedup_median": round(ratio, 3), "metric_change_after_minus_before": changes}
    print(f"{args.method}: {res['wall_s_per_asset']['before']} -> {res['wall_s_per_asset']['after']} s per asset "
          f"(wall; {ratio:.2f}x, median of {len(rounds)} round(s)); method alone {res['method_s_per_asset']['before']}"
          f" -> {res['method_s_per_asset']['after']} s per asset")
    for asset, ch in changes.items():
        print(f"  {asset}: " + ", ".join(f"{k} {v:+.4f}" for k, v in ch.items()))
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / f"pipeline_speed_{args.method}.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
