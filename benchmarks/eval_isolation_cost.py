"""What running `gceval run`'s jobs in a worker process costs with `--workers 1` (the engine's ``Task.isolated``: a
method's segfault or sys.exit then fails its asset, not the run): the same small run (one embedded sample, 96 px,
`mirror`, re-evaluated with --force) timed with its job in this process and in one worker process, alternating.

    python benchmarks/eval_isolation_cost.py [--reps 3]

Prints each time and the median difference (seconds per run: one process start, imports, Mitsuba variant, LPIPS
weights); the cost is per run, not per asset (a worker takes up to `worker_max_jobs` assets).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SMALL = ["--resolution", "96", "--spp", "4", "--poisson-depth", "6", "--chamfer-samples", "5000",
         "--albedo-samples", "2", "--random-views", "1", "--quiet"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()

    import gceval.run as run
    from gceval.cli import main as gceval
    from gcdata.samples import write_samples

    with tempfile.TemporaryDirectory() as tmp:
        write_samples(Path(tmp) / "assets", names=["skirt"])
        base = ["run", "--method", "mirror", "--assets", f"{tmp}/assets", "--out", f"{tmp}/out", *SMALL]
        assert gceval(base) == 0  # the ground truth, and a warm-up
        times: dict[bool, list[float]] = {False: [], True: []}
        for _ in range(args.reps):
            for isolated in (False, True):
                run.EvalTask.isolated = isolated
                t = time.perf_counter()
                assert gceval(base + ["--force"]) == 0
                times[isolated].append(time.perf_counter() - t)
                print(f"{'worker process' if isolated else 'in process    '}: {times[isolated][-1]:.2f} s", flush=True)
        run.EvalTask.isolated = True
    a, b = statistics.median(times[False]), statistics.median(times[True])
    print(f"median in process {a:.2f} s, in a worker process {b:.2f} s: +{b - a:.2f} s per run")


if __name__ == "__main__":
    main()
