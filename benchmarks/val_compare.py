"""Two or more weights folders' f_img and f_depth (ONNX, as shipped) scored on the same validation pairs, with the
trainer's own losses: how two trainings on different data are compared on common ground.

    .venv/bin/python benchmarks/val_compare.py PAIRS [PAIRS...] --weights shipped DIR [DIR...] \
        [--base-front inflation|d0] [--limit 96]

PAIRS: `gcdata simulate` folders with a ``val`` split (e.g. a recipe's ``WORK/pairs``); ``shipped`` names the
package's weights. The pairs are brought to the networks' layouts with their classical bases by
:func:`gceval.train.trainer.load_samples` (``--base-front d0``: the bases from the shipped D_0 network's front, as
``ours --completer learned`` makes them); the losses are :meth:`_Trainer.losses_on`'s, so a folder's figures equal
the validation losses its training recorded on the same pairs. Needs the ``train`` extra (torch, for the losses).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


class OnnxAsTorch:
    """An ONNX network called like the torch one in the trainer's loss code (a batch tensor in, a tensor out)."""

    def __init__(self, model):
        self.model = model

    def eval(self):
        return self

    def __call__(self, x):
        import torch

        return torch.from_numpy(np.stack([self.model(xi) for xi in x.numpy()]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("pairs", nargs="+", type=Path)
    ap.add_argument("--weights", nargs="+", required=True, help="weights folders; `shipped`: the package's")
    ap.add_argument("--base-front", choices=("inflation", "d0"), default="inflation")
    ap.add_argument("--limit", type=int, default=96, help="validation pairs used (the first of the val split)")
    a = ap.parse_args()
    from gcdata.config import load_config
    from gceval.completers.learned import load_model
    from gceval.train.trainer import TrainConfig, _Trainer, load_samples

    data = load_samples(a.pairs, "val", 96, a.limit, a.base_front)
    if data is None:
        raise SystemExit(f"{', '.join(map(str, a.pairs))}: no validation pairs")
    cfg = load_config(TrainConfig, None, {"out": "unused", "base_front": a.base_front})
    print(f"{data.n_pairs} val pairs, {data.n_anchors} anchor views, bases: {a.base_front}")
    results = {}
    for w in a.weights:
        folder = None if w == "shipped" else w
        tr = _Trainer(cfg, data, None)
        tr.models = {m: OnnxAsTorch(load_model(m, folder)) for m in ("f_img", "f_depth")}  # type: ignore[misc]
        results[w] = tr.losses_on(data)
        print(w, json.dumps(results[w]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
