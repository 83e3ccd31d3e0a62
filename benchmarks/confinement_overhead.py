"""What confining every index.jsonl path costs PairDataset (gcdata.paths.confine: one realpath per file read):
ms per pair with the confined reader against a plain join, one garment at 256 px, best of 5 passes.

    .venv/bin/python benchmarks/confinement_overhead.py [WORK_DIR]
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    from gcdata.dataset import PairDataset
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset

    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
    if not (root / "pairs/index.jsonl").exists():
        write_samples(root / "assets", names=["tshirt"])
        cfg = load_render_config(None, {"resolution": 256, "spp": 2, "random_views": 2})
        assert render_dataset([root / "assets"], root / "render", cfg, False).ok
        scfg = load_simulate_config(None, {"report_samples": 0, "random_views": 2})
        assert simulate_dataset(root / "render", root / "pairs", scfg, False).ok

    def per_pair(ds: PairDataset) -> float:
        best = float("inf")
        for _ in range(5):
            ds._anchor_key = None
            t = time.perf_counter()
            for i in range(len(ds)):
                ds[i]
            best = min(best, (time.perf_counter() - t) / len(ds))
        return best

    confined = PairDataset(root / "pairs", threads=1)
    plain = PairDataset(root / "pairs", threads=1)
    plain._path = lambda rel, key="path": plain.root / rel  # the unconfined join, for comparison only
    a, b = per_pair(confined), per_pair(plain)
    print(f"{len(confined)} pairs at 256 px: confined {a * 1e3:.2f} ms/pair, plain join {b * 1e3:.2f} ms/pair, "
          f"overhead {100 * (a / b - 1):+.1f}%")


if __name__ == "__main__":
    main()
