"""An ensemble of D_0 networks (the mean of their D_0, one ONNX file by :func:`gceval.train.trainer.mean_onnx`)
scored on the held-out outfits as ``benchmarks/d0_views.py`` scores one network.

    .venv/bin/python benchmarks/d0_ensemble.py DIR DIR [DIR...] --out WEIGHTS --gt GT

DIR: weights folders holding a ``d_0.onnx`` (``shipped``: the package's), e.g. ``d0_views.py``'s
``WORK/weights_TAG`` of two seeds (``--seed``). WEIGHTS gets the mean ``d_0.onnx`` beside copies of the shipped
f_img and f_depth; the held-out input-view L1 and tilt per outfit are printed, the pipeline (``gceval run --method
ours --depth-estimator learned``, the rest classical) runs into ``WEIGHTS/eval``, and ``WEIGHTS/report.json``
holds them. The mean's L1 is never above its members' mean L1 (|mean of D_i - depth| <= mean of |D_i - depth|
at every pixel), which is why an ensemble is the safer pick among trainings whose scores differ by seed.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> int:
    from d0_views import score_held_out  # this folder's sibling script: one scoring of a D_0 network

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("members", nargs="+", help="weights folders with d_0.onnx; `shipped`: the package's")
    ap.add_argument("--out", type=Path, required=True, help="the ensemble's weights folder")
    ap.add_argument("--gt", type=Path, required=True, help="a protocol render of the shared assets (gceval run's "
                    "ground truth, e.g. RUNS/ground_truth of benchmarks/leaderboard.sh)")
    a = ap.parse_args()
    if len(a.members) < 2:
        ap.error("an ensemble needs at least two weights folders")
    from gcdata.render.variant import setup_backend
    from gceval.completers.learned import WEIGHTS_DIR
    from gceval.train.trainer import mean_onnx

    files = [(WEIGHTS_DIR if m == "shipped" else Path(m)) / "d_0.onnx" for m in a.members]
    for f in files:
        if not f.is_file():
            ap.error(f"{f}: file not found")
    a.out.mkdir(parents=True, exist_ok=True)
    for kind in ("f_img", "f_depth"):
        shutil.copy(WEIGHTS_DIR / f"{kind}.onnx", a.out / f"{kind}.onnx")
    mean_onnx(files, a.out / "d_0.onnx", {"members": [str(m) for m in a.members]})
    setup_backend()  # the prior is a Mitsuba ray cast of the input view's shape proxy
    errors, tilts, pipeline = score_held_out(a.gt, a.out, a.out / "eval", "d0-ensemble")
    report = {"members": a.members, "held_out_input_view_l1": errors, "held_out_input_view_tilt": tilts,
              "pipeline": pipeline}
    (a.out / "report.json").write_text(json.dumps(report, indent=2))
    print(a.out / "report.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
