"""D_0 networks (``d_0.onnx`` of weights folders) scored on the same validation views, garment by garment: how two
``benchmarks/d0_views.py`` trainings on different data are compared on common ground.

    .venv/bin/python benchmarks/d0_val_compare.py RENDER [RENDER...] --weights shipped DIR [DIR...]

RENDER: the renders of ``d0_views.py`` (``WORK/data_TAG/render``) with a ``val`` split; with ``--val-by garment``
its val garments are held back whole, and a network trained on other data may have trained on them (the table
marks nothing: pass renders whose val garments none of the networks trained on). Each val asset's front view is
scored by :func:`d0_views.view_d0_errors` (mean |D_0 - depth| at the render's resolution); a garment's figure is the
mean over its variants' views, and the summary is the mean over garments, so a garment with many variants counts
once. ``shipped``: the package's ``d_0.onnx``; ``A+B``: the mean of those networks' D_0 (an ensemble).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


class MeanModel:
    """Networks of one size called as one: the mean of their outputs (D_0 is linear in the output, so this is the
    mean of their D_0)."""

    def __init__(self, models: list):
        self.models, self.size = models, models[0].size
        assert all(m.size == self.size for m in models), "an ensemble of networks of one input size"

    def __call__(self, x):
        return np.mean([m(x) for m in self.models], axis=0)


def main() -> int:
    from d0_views import FRONT_VIEWS, view_d0_errors  # this folder's sibling script: one scoring of a D_0

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("renders", nargs="+", type=Path)
    ap.add_argument("--weights", nargs="+", required=True, help="weights folders with d_0.onnx; `shipped`: the "
                    "package's")
    ap.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    a = ap.parse_args()
    from gcdata.layout.render import RenderDir
    from gcdata.render.variant import setup_backend
    from gcdata.splits import read_groups, read_splits
    from gceval.completers.learned import load_model

    setup_backend()  # the prior is a Mitsuba ray cast of the input view's shape proxy
    models = {w: MeanModel([load_model("d_0", None if f == "shipped" else f) for f in w.split("+")])
              for w in a.weights}
    per_garment: dict[str, dict[str, list[float]]] = {}
    for render in a.renders:
        groups = read_groups(render)
        for aid in read_splits(render)["val"]:
            asset = RenderDir(render).asset(aid)
            views = [v for v in asset.views() if v.name in FRONT_VIEWS]
            if not views:
                raise SystemExit(f"{asset.root}: no front view (a d0_views.py render has front_000)")
            l1, _ = view_d0_errors(asset, views[0], models)
            rows = per_garment.setdefault(groups.get(aid, aid), {})
            for k, x in l1.items():
                rows.setdefault(k, []).append(x)
    names = ["prior", *a.weights]
    table = {g: {k: float(np.mean(rows[k])) for k in names} | {"views": len(rows["prior"])}
             for g, rows in sorted(per_garment.items())}
    print("| garment | views | " + " | ".join(names) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in names) + " |")
    for g, r in table.items():
        print(f"| {g} | {r['views']} | " + " | ".join(f"{r[k]:.4f}" for k in names) + " |")
    mean = {k: float(np.mean([r[k] for r in table.values()])) for k in names}
    print("| mean over garments | " + str(sum(r["views"] for r in table.values())) + " | "
          + " | ".join(f"{mean[k]:.4f}" for k in names) + " |")
    if a.out:
        a.out.write_text(json.dumps({"renders": [str(r) for r in a.renders], "garments": table, "mean": mean},
                                    indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
