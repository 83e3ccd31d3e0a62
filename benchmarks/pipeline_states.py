"""f_depth trained on the pipeline's own states (DAgger): what the depth network sees inside `gceval run --method
ours --completer learned`, with the ground truth's depth at the same cameras as the target.

The shipped f_depth learned on `gcdata simulate` pairs, whose warped depth comes from the ground truth's depth and
whose colours and silhouette are the ground truth's. Inside the pipeline, D'_i is warped from the pipeline's own
cloud (which starts from the estimated D_0) and the colours and silhouette are f_img's. Gains on the pairs did not
carry to the pipeline (issue 20's component table: the depth completer limits it). This recipe records the
networks' inputs where the pipeline makes them and fine-tunes f_depth on them:

1. training garments: the ``train`` assets of ``benchmarks/learned_split.json``, the embedded sample garments and
   ``--variants`` `gcdata variants` of them (never a held-out outfit or a copy of one);
2. ``gceval run --method ours --completer learned`` on them at ``--resolution``, with recording plug-ins as the depth
   estimator and the depth completer (:class:`RecordingDepthEstimator`, :class:`RecordingDepthCompleter`: the
   learned completers, which also store f_depth's input and the ground truth's depth at the view; they declare
   ``uses_ground_truth``, so the run is marked as having seen it: it is data making, not a score);
3. a fine-tune of f_depth from the given weights on the recorded states (masked L1 on the garment pixels that the
   pipeline's silhouette and the ground truth's share; horizontal flips), validated on the states of garments held
   apart by asset; the ONNX export next to a copy of f_img, ready for ``--learned-weights`` and
   ``benchmarks/learned_vs_classical.py --weights``.

    .venv/bin/python benchmarks/pipeline_states.py [--work benchmarks/results/pipeline_states] [--variants 120]
        [--steps 1500] [--resolution 192]

Torch is needed for step 3 (the `train` extra). Each stage resumes: the run skips finished assets, the recorded
states are files (one per garment and camera: a run with other ``--weights`` re-records them in place), the fine-tune
keeps a checkpoint (in ``--out-name``: give a new one for other fine-tune settings).

Measured on 2026-12-18 (README, under the learned completers): the fine-tuned f_depth lowers the held-out Chamfer
below the classical completers' but costs 0.5-0.8 dB of reconstruction PSNR; its weights are not shipped.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from gceval.completers.learned import LearnedDepthCompleter, LearnedDepthEstimator, reference_depth, resize_masked
from gceval.completers.oracle import _truth
from train_completers import run  # the recipe's stage runner (this folder is on the path, as a script or plug-in)

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SPLIT = ROOT / "benchmarks" / "learned_split.json"
WEIGHTS = ROOT / "gceval" / "completers" / "weights"
STATES_ENV = "GC_PIPELINE_STATES"


# -- the plug-ins (run inside gceval's workers) ---------------------------------------------------------------------
# Each wraps the learned completers' ONNX model, so the completers themselves (gceval.completers.learned) build the
# network's input and compose its output exactly as in every other run; the wrapper sees the input it is given.
class _RecordingModel:
    """The f_depth model; each call also stores its input x (8,S,S) and the target (2,S,S) at the camera set by
    :meth:`at`: the ground truth's depth offset from z_ref there and the loss mask (the ground truth's garment and
    the pipeline's silhouette, both at S)."""

    def __init__(self, model):
        self.model, self.size = model, model.size
        self.anchor = self.camera = self.kind = None

    def at(self, anchor, camera, kind: str) -> None:
        self.anchor, self.camera, self.kind = anchor, camera, kind

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = Path(os.environ[STATES_ENV])
        asset = Path(self.anchor.ground_truth.asset_dir.root).name
        _, depth, mask = _truth(self.anchor).render(self.camera)
        d_s, m_s = resize_masked(depth, mask, self.size)
        loss_mask = m_s & (x[3] > 0.5)
        z = reference_depth(self.camera.c2w)
        y = np.stack([np.where(loss_mask, d_s - z, 0.0), loss_mask]).astype(np.float32)
        tag = hashlib.sha256(self.camera.c2w.tobytes()).hexdigest()[:10]
        folder = out / asset
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{self.kind}_{tag}.npz.tmp"
        with open(tmp, "wb") as f:
            np.savez(f, x=x.astype(np.float32), y=y)
        os.replace(tmp, folder / f"{self.kind}_{tag}.npz")
        return self.model(x)


class RecordingDepthEstimator(LearnedDepthEstimator):
    """The learned D_0, recording its input and the ground truth's depth of the input view."""

    uses_ground_truth = True

    def __init__(self, options=None):
        super().__init__(options)
        self.model = _RecordingModel(self.model)

    def estimate(self, anchor):
        self.model.at(anchor, anchor.camera, "d0")
        return super().estimate(anchor)


class RecordingDepthCompleter(LearnedDepthCompleter):
    """The learned depth completer, recording its input at each step and the ground truth's depth there."""

    uses_ground_truth = True

    def __init__(self, options=None):
        super().__init__(options)
        self.model = _RecordingModel(self.model)

    def complete_depth(self, step, rgb, mask):
        self.model.at(self.anchor, step.view.camera, "step")
        return super().complete_depth(step, rgb, mask)


class _SmoothedModel:
    """The f_depth model with its residual smoothed on the view's garment at the network's size (a masked Gaussian
    of ``sigma`` px): an experiment on whether the residual's pixel noise is what costs the colour metrics."""

    def __init__(self, model, sigma: float = 1.5):
        self.model, self.size, self.sigma = model, model.size, sigma

    def __call__(self, x: np.ndarray) -> np.ndarray:
        from scipy.ndimage import gaussian_filter

        y = self.model(x)
        m = (x[3] > 0.5).astype(np.float32)
        smooth = gaussian_filter(y[0] * m, self.sigma) / np.maximum(gaussian_filter(m, self.sigma), 1e-6)
        return np.where(m > 0, smooth, y[0])[None].astype(np.float32)


class SmoothedLearnedDepthEstimator(LearnedDepthEstimator):
    """The learned D_0 with its residual smoothed (:class:`_SmoothedModel`)."""

    def __init__(self, options=None):
        super().__init__(options)
        self.model = _SmoothedModel(self.model)


class SmoothedLearnedDepthCompleter(LearnedDepthCompleter):
    """The learned depth completer with its residual smoothed (:class:`_SmoothedModel`)."""

    def __init__(self, options=None):
        super().__init__(options)
        self.model = _SmoothedModel(self.model)


# -- the recipe -----------------------------------------------------------------------------------------------------
def make_garments(work: Path, assets: Path, variants: int, seed: int) -> tuple[Path, Path]:
    """(work/garments: the sample garments and the variants; work/sources_split.json: a splits file whose ``test``
    split, the one `gceval run` scores, is the train sources of the shared assets)."""
    from gcdata.samples import write_samples

    split = json.loads(SPLIT.read_text())
    index = {e["id"]: e for e in json.loads((assets / "index.json").read_text())}
    held = set(split["splits"]["test"]) | set(split.get("held_out_copies", []))
    train = [i for i in split["splits"]["train"] if i not in held]
    garments = work / "garments"
    garments.mkdir(parents=True, exist_ok=True)
    sources = [(assets / index[i]["path"]).resolve() for i in train]
    sources_split = work / "sources_split.json"
    sources_split.write_text(json.dumps({"schema": "gcdata-splits/1", "seed": 0, "fractions": {"val": 0, "test": 0},
                                         "splits": {"train": [], "val": [], "test": train}}, indent=1))
    samples = write_samples(garments / "samples", seed=seed, names=["tshirt", "trousers", "skirt"])
    if not (garments / "variants" / "variants.json").is_file():
        run([BIN / "gcdata", "variants", *sources, *samples, garments / "variants", "--count", variants,
             "--seed", seed], [])
    return garments, sources_split


# one input view, one view for each table and PSNR only: the run is data making, and scoring is its least use
STATES_PROTOCOL = """name: pipeline-states
description: data making for benchmarks/pipeline_states.py (the input view; one novel view; PSNR only)
citation: gceval toolkit, benchmarks/pipeline_states.py
input_view: rec1_000
reconstruction: {trajectory: rec1, angles: [[0, 0]], metrics: [psnr]}
nvs: {trajectory: nvs1, angles: [[180, 20]], metrics: [psnr]}
"""


def load_states(states: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    for folder in sorted(p for p in states.iterdir() if p.is_dir()):
        files = sorted(folder.glob("*.npz"))
        if not files:
            continue
        xs, ys = [], []
        for f in files:
            with np.load(f) as z:
                xs.append(z["x"])
                ys.append(z["y"])
        out[folder.name] = (np.stack(xs), np.stack(ys))
    return out


def depth_net_from_onnx(path: Path, widths):
    """The torch DepthNet with the weights of an exported f_depth.onnx, checked: the torch network's output equals
    onnxruntime's on a random input. Convolutions keep their state-dict names in the export; the GroupNorm scales and
    shifts become anonymous Mul/Add constants, in the order the network runs them (the state dict's order)."""
    import onnx
    import onnxruntime as ort
    import torch
    from onnx import numpy_helper

    from gceval.train.nets import DepthNet

    net = DepthNet(tuple(widths))
    inits = [(i.name, numpy_helper.to_array(i)) for i in onnx.load(str(path)).graph.initializer]
    named = dict(inits)
    anonymous = [v for k, v in inits if k.startswith("onnx::")]
    sd = net.state_dict()
    new, k_anon = {}, 0
    for k, v in sd.items():
        if k in named:
            src = named[k]
        else:  # a GroupNorm weight (Mul) or bias (Add), in order
            src = anonymous[k_anon]
            k_anon += 1
        if src.size != v.numel():
            raise SystemExit(f"{path}: {k} has {src.size} values, the DepthNet of widths {widths} {v.numel()}")
        new[k] = torch.from_numpy(np.array(src, np.float32).reshape(tuple(v.shape)))
    net.load_state_dict(new)
    x = np.random.default_rng(0).standard_normal((1, 8, 96, 96)).astype(np.float32)
    ref = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"x": x})[0]
    with torch.no_grad():
        got = net.eval()(torch.from_numpy(x)).numpy()
    err = float(np.abs(got - ref).max())
    if err > 1e-4:
        raise SystemExit(f"{path}: the torch network differs from the ONNX one by {err:.2e}")
    return net


def fine_tune(states: dict, weights: Path, out: Path, steps: int, lr: float, batch: int, seed: int,
              val_fraction: float, threads: int, grad_weight: float = 0.0, off_weight: float = 0.0) -> dict:
    import torch

    from gceval.completers.learned import compose_depth, load_model
    from gceval.train.trainer import export_onnx

    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(seed)
    meta = load_model("f_depth", weights).metadata
    size = int(meta["input_size"])
    sd_widths = (16, 32, 64, 128)  # the shipped networks' widths (their model card)
    net = depth_net_from_onnx(weights / "f_depth.onnx", sd_widths)
    # the split by asset: a garment's states are all train or all val (sources' variants are near-copies of them,
    # so val measures fitting the pipeline's states, not generalisation to new outfits: that is the held-out run's)
    ids = sorted(states)
    rng = np.random.default_rng(seed)
    val_ids = set(rng.choice(ids, max(1, int(round(val_fraction * len(ids)))), replace=False).tolist())
    cat = lambda keys, j: np.concatenate([states[k][j] for k in keys])
    tr = [k for k in ids if k not in val_ids]
    xt, yt, xv, yv = cat(tr, 0), cat(tr, 1), cat(sorted(val_ids), 0), cat(sorted(val_ids), 1)
    print(f"states: {len(xt)} train ({len(tr)} garments), {len(xv)} val ({len(val_ids)} garments); input {size} px, "
          f"widths {sd_widths}")
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "checkpoint.pt"
    start, history = 0, []
    if ckpt.is_file():
        st = torch.load(ckpt, weights_only=False)
        net.load_state_dict(st["net"])
        opt.load_state_dict(st["opt"])
        start, history = st["step"], st["history"]
        print(f"resumed at step {start}")

    def l1(x, y, r):
        m = y[:, 1]
        return ((compose_depth(x, r) - y[:, 0]).abs() * m).sum() / m.sum().clamp(min=1.0)

    def loss(x, y, with_net=True):
        r = net(x) if with_net else torch.zeros_like(x[:, :1])
        return l1(x, y, r)

    def train_loss(x, y):
        """masked L1, plus (grad_weight) the L1 of the depth's x and y differences against the ground truth's
        where both neighbours are garment (surface noise, which Poisson turns into a ragged mesh, costs here), plus
        (off_weight) the residual's size on the pipeline's garment pixels that the ground truth lacks (no target:
        kept near the classical base, not sent anywhere)."""
        r = net(x)
        total = l1(x, y, r)
        if grad_weight > 0:
            pred, gt, m = compose_depth(x, r), y[:, 0], y[:, 1]
            for dim in (-1, -2):
                mm = m.narrow(dim, 1, m.shape[dim] - 1) * m.narrow(dim, 0, m.shape[dim] - 1)
                dp = pred.diff(dim=dim) - gt.diff(dim=dim)
                total = total + grad_weight * (dp.abs() * mm).sum() / mm.sum().clamp(min=1.0)
        if off_weight > 0:
            off = (x[:, 3] > 0.5).float() * (1.0 - y[:, 1]) * (1.0 - x[:, 5])
            total = total + off_weight * (r[:, 0].abs() * off).sum() / off.sum().clamp(min=1.0)
        return total

    def val_loss(with_net=True):
        net.eval()
        tot, n = 0.0, 0
        with torch.no_grad():
            for i in range(0, len(xv), 16):
                x, y = torch.from_numpy(xv[i:i + 16]), torch.from_numpy(yv[i:i + 16])
                m = float(y[:, 1].sum())
                tot += float(loss(x, y, with_net)) * m
                n += m
        return tot / max(n, 1.0)

    before = {"classical_base": val_loss(False), "given_weights": val_loss(True)} if start == 0 else history[0]["val"]
    if start == 0:
        history.append({"step": 0, "val": before})
        print(f"val masked L1 before: classical base {before['classical_base']:.5f}, given weights "
              f"{before['given_weights']:.5f}")
    t0 = time.perf_counter()
    for step in range(start, steps):
        net.train()
        r = np.random.default_rng([seed, step])
        idx = r.integers(0, len(xt), batch)
        x, y = xt[idx].copy(), yt[idx].copy()
        flip = r.random(batch) < 0.5
        x[flip], y[flip] = x[flip][..., ::-1], y[flip][..., ::-1]
        for g in opt.param_groups:  # cosine decay from lr
            g["lr"] = lr * 0.5 * (1.0 + np.cos(np.pi * step / steps))
        lo = train_loss(torch.from_numpy(np.ascontiguousarray(x)), torch.from_numpy(np.ascontiguousarray(y)))
        opt.zero_grad(set_to_none=True)
        lo.backward()
        opt.step()
        if (step + 1) % 100 == 0 or step + 1 == steps:
            v = val_loss()
            history.append({"step": step + 1, "train": float(lo.detach()), "val": {"fine_tuned": v}})
            print(f"step {step + 1}/{steps}: train {float(lo.detach()):.5f}, val {v:.5f} "
                  f"({(time.perf_counter() - t0) / (step + 1 - start):.2f} s/step)", flush=True)
            torch.save({"net": net.state_dict(), "opt": opt.state_dict(), "step": step + 1, "history": history},
                       ckpt)
    export = out / "export"
    export.mkdir(parents=True, exist_ok=True)
    extra = {"steps": steps, "seed": seed, "validation": {"masked_l1_pipeline_states": history[-1]["val"]},
             "data_fingerprint": "pipeline-states:" + hashlib.sha256(",".join(ids).encode()).hexdigest()[:12],
             "fine_tuned_from": meta.get("data_fingerprint")}
    export_onnx(net, "f_depth", size, export / "f_depth.onnx", extra)
    import shutil

    shutil.copy(weights / "f_img.onnx", export / "f_img.onnx")
    doc = {"before": before, "after": history[-1]["val"], "train_states": int(len(xt)), "val_states": int(len(xv)),
           "train_garments": len(tr), "val_garments": sorted(val_ids), "steps": steps, "lr": lr, "batch": batch,
           "seed": seed, "widths": list(sd_widths), "grad_weight": grad_weight, "off_weight": off_weight, "train_s": round(time.perf_counter() - t0, 1),
           "history": history}
    (out / "fine_tune.json").write_text(json.dumps(doc, indent=2) + "\n")
    return doc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "results" / "pipeline_states")
    ap.add_argument("--assets", type=Path, default=ROOT.parent / "shared" / "assets")
    ap.add_argument("--variants", type=int, default=120)
    ap.add_argument("--resolution", type=int, default=192)
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--weights", type=Path, default=WEIGHTS, help="the weights the pipeline runs and f_depth starts from")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--val", type=float, default=0.08)
    ap.add_argument("--grad-weight", type=float, default=0.0, help="weight of the depth-gradient L1 term")
    ap.add_argument("--off-weight", type=float, default=0.0, help="weight of the residual on pixels the ground "
                    "truth lacks")
    ap.add_argument("--out-name", default="fine_tune", help="folder under --work for the fine-tune")
    ap.add_argument("--record-only", action="store_true")
    a = ap.parse_args()
    work = a.work.resolve()
    t0 = time.perf_counter()
    garments, sources_split = make_garments(work, a.assets.resolve(), a.variants, a.seed)
    protocol = work / "states_protocol.yaml"
    protocol.write_text(STATES_PROTOCOL)
    states = work / "states"
    env = {**os.environ, STATES_ENV: str(states),
           "PYTHONPATH": os.pathsep.join([str(ROOT / "benchmarks"), os.environ.get("PYTHONPATH", "")]).rstrip(":")}
    rec = 0.0
    for name, where in (("sources", ["--assets", a.assets.resolve(), "--split", sources_split]),
                        ("variants", ["--assets", garments])):
        rec += run([BIN / "gceval", "run", "--method", "ours", "--completer", "learned", "--learned-weights",
                    a.weights, "--depth-estimator", "pipeline_states:RecordingDepthEstimator",
                    "--depth-completer", "pipeline_states:RecordingDepthCompleter", *where, "--protocol", protocol,
                    "--poisson-depth", 5, "--color-subdivisions", 0,  # the mesh is not used: meshing is most of the time
                    "--resolution", a.resolution, "--spp", a.spp, "--out", work / "runs", "--name", name,
                    "--seed", a.seed, "--quiet"], [], env)
    loaded = load_states(states)
    print(f"recorded {sum(len(v[0]) for v in loaded.values())} states of {len(loaded)} garments "
          f"({rec / 60:.1f} min for the run)")
    if a.record_only:
        return 0
    doc = fine_tune(loaded, a.weights.resolve(), work / a.out_name, a.steps, a.lr, a.batch, a.seed, a.val,
                    a.threads, a.grad_weight, a.off_weight)
    print(f"val masked L1 on pipeline states: classical base {doc['before']['classical_base']:.5f}, given weights "
          f"{doc['before']['given_weights']:.5f}, fine-tuned {doc['after']['fine_tuned']:.5f}")
    print(f"weights -> {work / a.out_name / 'export'} ({(time.perf_counter() - t0) / 60:.1f} min in all)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
