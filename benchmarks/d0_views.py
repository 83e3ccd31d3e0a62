"""A D_0 network alone (I_0 -> D_0, nothing known), trained on rendered views as input views, against the inflated
silhouette prior and the shipped D_0 on the held-out outfits' input views, then in the pipeline (issue 20's lead:
the component table says D_0 limits the reconstruction).

    .venv/bin/python benchmarks/d0_views.py [--views front|all] [--steps 600] [--variants 160]
        [--garments none|samples|all] [--real-share F] [--val-by asset|garment] [--work benchmarks/results/d0_views]
        [--gt DIR]

1. data (each stage resumes): the ``train`` sources of ``benchmarks/learned_split.json`` and sample garments
   (``--garments samples``: the embedded T-shirt, trousers and skirt; ``all``: every garment of
   ``gcdata.samples.GARMENT_NAMES``: long sleeves, shorts, a pencil skirt, a jacket, dresses, outfits; ``none``: the
   training outfits alone), ``gcdata variants`` (``--real-share F``: that fraction of them of the training outfits),
   ``gcdata render`` at 192 px under uniform light with random lighting, ``gcdata split`` (``--val-by asset``: 6% of
   the assets, variants of training garments; ``garment``: 15% of the garments, each with all its variants, trained
   on by none of them -- ``gcdata split --groups``);
2. samples: every view of the default trajectories (``--views all``), or the front view alone, posed as the
   protocol's input view (``--views front``: the render has only that view, azimuth 0, elevation 0, with the render's
   small random object rotation), at the networks' 96 px, with the classical prior as the base (as the learned D_0
   runs);
3. training: ``DepthNet`` (gceval/train/nets.py), masked L1 of the composed depth, batch 16, Adam 3e-3 with warm-up
   and cosine decay, horizontal flips, seed 0; exported to ONNX as ``d_0.onnx`` (the D_0 network
   ``LearnedDepthEstimator`` prefers where a weights folder has one) beside copies of the shipped f_img and f_depth;
4. the held-out outfits' input views (``--gt``: a protocol render of the shared assets, e.g. the leaderboard's):
   mean |D_0 - depth| on the garment for the prior, the shipped D_0 and this one, per outfit;
5. ``gceval run --method ours --depth-estimator learned --learned-weights ...`` (the rest classical) on them.
The data goes to WORK/data_VIEWS-GARMENTS-VARIANTSv[-realF]/ (one folder per data setting). Writes
WORK/report_TAG.json (TAG: views, garments, variants, steps); a finished training is kept (WORK/d0_TAG.pt),
so the same command run again (say with ``--ship``) only evaluates. torch comes from the ``train`` extra.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SIZE = 96
FRONT_VIEWS = ("front_000", "zigzag_000")  # the input view's name in a front-only render (zigzag_000: one made before view tables)


def run(cmd: list) -> None:
    print("$", " ".join(map(str, cmd)), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=ROOT)


def sample_garments(garments: str) -> list[str]:
    """The sample garments among the training sources (``all``: GARMENT_NAMES of this checkout; a report records
    them, since the list grew)."""
    from gcdata.samples import GARMENT_NAMES

    return {"none": [], "samples": ["tshirt", "trousers", "skirt"]}.get(garments, list(GARMENT_NAMES))


def make_data(work: Path, assets: Path, variants: int, views: str, garments: str,
              real_share: float | None = None, val_by: str = "asset") -> Path:
    """The render of the training views (each stage resumes). ``real_share``: that fraction of the variants from
    the shared training outfits and the rest from the sample garments (None: every source in turn, so the samples'
    share is their share of the sources)."""
    from gcdata.samples import write_samples

    split = json.loads((ROOT / "benchmarks" / "learned_split.json").read_text())
    index = {e["id"]: e for e in json.loads((assets / "index.json").read_text())}
    train_ids = split["splits"]["train"]
    assert not (set(split["splits"]["test"]) | set(split.get("held_out_copies", []))) & set(train_ids)
    inputs = [assets / index[i]["path"] for i in train_ids]
    garment_files = write_samples(work / "samples", seed=0, names=sample_garments(garments)) \
        if sample_garments(garments) else []
    groups = [(inputs + garment_files, variants, work / "variants")]
    if real_share is not None and garment_files:  # two draws, so the real outfits' share is set, not counted
        n_real = round(variants * real_share)
        groups = [(inputs, n_real, work / "variants"), (garment_files, variants - n_real, work / "variants_samples")]
    for sources, count, folder in groups:
        if count == 0:  # --real-share 0 or 1: one group only
            continue
        run([BIN / "gcdata", "variants", *sources, folder, "--count", count, "--seed", 0])
    inputs += garment_files
    poses = []
    if views == "front":  # the protocol's input view only: a view table of one (azimuth, elevation)
        (work / "front.yaml").write_text("trajectories: [front]\nview_tables:\n  front: [[0, 0]]\n")
        poses = ["--config", work / "front.yaml"]
    run([BIN / "gcdata", "render", *inputs, *[g[2] for g in groups if g[1]], work / "render", *poses, "--resolution", 192,
         "--spp", 8, "--lighting", "uniform", "--random-lighting", "--workers", 2, "--seed", 0, "--quiet"])
    by = ["--val", 0.06] if val_by == "asset" else \
        ["--val", 0.15, "--groups", *[g[2] / "variants.json" for g in groups if g[1]]]
    run([BIN / "gcdata", "split", work / "render", *by, "--test", 0, "--seed", 0, "--force"])
    return work / "render"


def d0_inputs(rgba: np.ndarray, camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the network's input at SIZE, the input view's mask, the prior's full-resolution depth): what
    LearnedDepthEstimator gives the network."""
    from gceval.completers import Anchor
    from gceval.completers.learned import _over_white, anchor_base, depth_net_inputs, reference_depth

    mask = rgba[..., 3] > 0.5
    base = anchor_base(Anchor(rgba, camera, seed=0, mask=mask))
    x = depth_net_inputs(SIZE, _over_white(rgba), mask, base, reference_depth(camera.c2w))
    return x.astype(np.float32), mask, base


def samples(render: Path, split: str, views: str) -> tuple[np.ndarray, np.ndarray]:
    from gcdata.layout.render import RenderDir
    from gcdata.splits import split_assets
    from gceval.completers.learned import reference_depth, resize_masked

    keep = set(split_assets(render, split))
    xs, ys = [], []
    for a in RenderDir(render).complete_assets():
        if a.root.name not in keep:
            continue
        for v in a.views():
            if views == "front" and v.name not in FRONT_VIEWS:
                continue
            rgba = a.read_rgba(v.files).astype(np.float32)
            x, _, _ = d0_inputs(rgba, v.camera)
            d_s, hit_s = resize_masked(a.read_depth(v.files), a.read_mask(v.files).astype(bool), SIZE)
            z = reference_depth(v.camera.c2w)
            xs.append(x)
            ys.append(np.stack([np.where(hit_s, d_s - z, 0.0), hit_s]).astype(np.float32))
    return np.stack(xs), np.stack(ys)


def train(X, Y, VX, VY, steps: int, log: list, seed: int = 0):
    import torch

    from gceval.completers.learned import compose_depth
    from gceval.train.nets import DepthNet

    torch.set_num_threads(2)
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    net = DepthNet()
    bs, lr, warm = 16, 3e-3, 50
    opt = torch.optim.Adam(net.parameters(), lr=lr)

    def loss(x, y):
        pred = compose_depth(x, net(x))
        m = y[:, 1]
        return ((pred - y[:, 0]).abs() * m).sum() / m.sum().clamp(min=1.0)

    def val() -> float:
        net.eval()
        with torch.no_grad():
            tot = sum(float(loss(torch.from_numpy(VX[i:i + 32]), torch.from_numpy(VY[i:i + 32]))) * len(VX[i:i + 32])
                      for i in range(0, len(VX), 32))
        net.train()
        return tot / len(VX)

    log.append({"step": 0, "val_masked_l1": val()})
    print(f"val masked L1 at step 0 (the prior): {log[-1]['val_masked_l1']:.5f}", flush=True)
    t = time.perf_counter()
    for step in range(steps):
        rng = np.random.default_rng([seed, step])
        idx, flip = rng.integers(0, len(X), bs), rng.random(bs) < 0.5
        x, y = X[idx].copy(), Y[idx].copy()
        x[flip], y[flip] = x[flip][..., ::-1], y[flip][..., ::-1]
        for g in opt.param_groups:
            g["lr"] = lr * (step + 1) / warm if step < warm else \
                lr * 0.5 * (1 + math.cos(math.pi * (step - warm) / max(1, steps - warm)))
        l = loss(torch.from_numpy(np.ascontiguousarray(x)), torch.from_numpy(np.ascontiguousarray(y)))
        opt.zero_grad()
        l.backward()
        opt.step()
        if (step + 1) % 100 == 0 or step + 1 == steps:
            log.append({"step": step + 1, "train_masked_l1": float(l.detach()), "val_masked_l1": val(),
                        "s_per_step": (time.perf_counter() - t) / (step + 1)})
            print(f"step {step + 1}: train {log[-1]['train_masked_l1']:.5f}, val {log[-1]['val_masked_l1']:.5f} "
                  f"({log[-1]['s_per_step']:.2f} s/step)", flush=True)
    return net


def view_d0_errors(a, view, models: dict) -> tuple[dict, dict]:
    """Mean |D_0 - depth| on the garment pixels of one rendered view (where the prior is defined), for the prior and
    each of ``models`` ({name: a D_0 network}), and the tilt of D_0 - depth there: the slope down the image of its
    least-squares plane, normalised depth units per image height (negative: D_0 too near at the bottom, too far at
    the top)."""
    from gceval.completers.learned import _over_white, predict_depth

    rgba = a.read_rgba(view.files).astype(np.float32)
    depth, hit = a.read_depth(view.files), a.read_mask(view.files).astype(bool)
    _, mask, base = d0_inputs(rgba, view.camera)
    m = hit & mask & (base > 0)
    yy, xx = np.nonzero(m)
    plane = np.stack([np.ones(len(yy)), xx / m.shape[1], yy / m.shape[0]], 1)
    d0 = {"prior": base, **{k: predict_depth(model, view.camera, _over_white(rgba), mask, base)
                            for k, model in models.items()}}
    l1 = {k: float(np.abs(d - depth)[m].mean()) for k, d in d0.items()}
    tilt = {k: float(np.linalg.lstsq(plane, (d - depth)[m], rcond=None)[0][2]) for k, d in d0.items()}
    return l1, tilt


def held_out_errors(gt: Path, weights: Path) -> tuple[dict, dict]:
    """:func:`view_d0_errors` of the prior, the shipped network and this one on each held-out outfit's input view."""
    from gcdata.layout.render import RenderDir
    from gceval.completers.learned import load_model
    from gceval.protocol import DEFAULT_PROTOCOL, get_protocol

    view = get_protocol(DEFAULT_PROTOCOL).input_view
    held = json.loads((ROOT / "benchmarks" / "learned_split.json").read_text())["splits"]["test"]
    models = {"shipped": load_model("f_depth", None), "this": load_model("d_0", str(weights))}
    out, tilt = {}, {}
    for aid in held:
        a = RenderDir(gt).asset(aid)
        out[aid], tilt[aid] = view_d0_errors(a, a.view(view), models)
        print(aid, "L1", {k: round(x, 4) for k, x in out[aid].items()},
              "tilt", {k: round(x, 3) for k, x in tilt[aid].items()}, flush=True)
    return out, tilt


def score_held_out(gt: Path, weights: Path, eval_dir: Path, name: str) -> tuple[dict, dict, dict]:
    """A weights folder's D_0 on the held-out outfits: :func:`held_out_errors`, then ``gceval run --method ours
    --depth-estimator learned`` (the rest classical) into ``eval_dir/name``; its per-outfit PSNR, Chamfer, F-score."""
    errors, tilts = held_out_errors(gt, weights)
    run([BIN / "gceval", "run", "--method", "ours", "--depth-estimator", "learned", "--learned-weights", weights,
         "--data", gt, "--split", ROOT / "benchmarks" / "learned_split.json", "--out", eval_dir, "--name", name,
         "--quiet"])
    summary = json.loads((eval_dir / name / "summary.json").read_text())
    return errors, tilts, {aid: {"psnr": r["reconstruction"]["psnr"], "chamfer": r["reconstruction"]["chamfer"],
                                 "fscore": r["reconstruction"]["fscore"]}
                           for aid, r in summary["assets"].items() if r.get("status") == "complete"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--views", choices=("front", "all"), default="front")
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--variants", type=int, default=160)
    ap.add_argument("--seed", type=int, default=0, help="the training's seed (its initial weights and batches)")
    ap.add_argument("--garments", choices=("none", "samples", "all"), default="samples",
                    help="the sample garments among the sources: none (the real training outfits alone), the "
                         "embedded three, or every training garment")
    ap.add_argument("--real-share", type=float, default=None,
                    help="the fraction of the variants drawn from the shared training outfits, the rest from the "
                         "sample garments (default: every source in turn)")
    ap.add_argument("--val-by", choices=("asset", "garment"), default="asset",
                    help="the validation split: 6%% of the assets (variants of training garments; the shipped "
                         "D_0's), or 15%% of the garments with all their variants (garments never trained on)")
    ap.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "results" / "d0_views")
    ap.add_argument("--assets", type=Path, default=ROOT.parent / "shared" / "assets")
    ap.add_argument("--gt", type=Path, required=True, help="a protocol render of the shared assets (gceval run's "
                    "ground truth, e.g. RUNS/ground_truth of benchmarks/leaderboard.sh)")
    ap.add_argument("--ship", action="store_true", help="copy d_0.onnx into the package's weights and add its "
                    "section to the model card (gceval/completers/weights/)")
    a = ap.parse_args()
    if a.real_share is not None and not 0.0 <= a.real_share <= 1.0:
        ap.error(f"--real-share {a.real_share}: a fraction in [0, 1]")
    t_all = time.perf_counter()
    from gcdata.render.variant import setup_backend
    from gcdata.splits import split_groups
    from gceval.train.trainer import export_onnx

    work = a.work.resolve()
    tag = f"{a.views}-{a.garments}-{a.variants}v" + (f"-real{a.real_share:g}" if a.real_share is not None else "")
    # one data folder per data setting: a render takes every variant in its folders, so two settings must not share
    render = make_data(work / f"data_{tag}", a.assets, a.variants, a.views, a.garments, a.real_share, a.val_by)
    tag += "-valgarment" if a.val_by == "garment" else ""  # the data are the same; the split (and what trains) not
    setup_backend()  # the prior is a Mitsuba ray cast of the input view's shape proxy
    cache = work / f"samples_{tag}.npz"
    if not cache.is_file():
        X, Y = samples(render, "train", a.views)
        VX, VY = samples(render, "val", a.views)
        np.savez(cache, X=X, Y=Y, VX=VX, VY=VY)
    z = np.load(cache)
    X, Y, VX, VY = z["X"], z["Y"], z["VX"], z["VY"]
    print(f"{len(X)} training views, {len(VX)} validation views ({a.views})", flush=True)
    tag += f"-{a.steps}s" + (f"-seed{a.seed}" if a.seed else "")
    trained = work / f"d0_{tag}.pt"  # a finished training is kept: a re-run (e.g. with --ship) does not redo it
    import torch

    from gceval.completers.learned import WEIGHTS_DIR
    from gceval.train.nets import DepthNet

    if trained.is_file():
        state = torch.load(trained, weights_only=True)
        net = DepthNet()
        net.load_state_dict(state["net"])
        log, train_s = state["log"], state["train_s"]
        print(f"trained network read from {trained}", flush=True)
    else:
        log = []
        t_train = time.perf_counter()
        net = train(X, Y, VX, VY, a.steps, log, a.seed)
        train_s = time.perf_counter() - t_train
        torch.save({"net": net.state_dict(), "log": log, "train_s": train_s}, str(trained) + ".tmp")
        Path(str(trained) + ".tmp").replace(trained)
    weights = work / f"weights_{tag}"
    weights.mkdir(exist_ok=True)
    for kind in ("f_img", "f_depth"):
        shutil.copy(WEIGHTS_DIR / f"{kind}.onnx", weights / f"{kind}.onnx")
    export_onnx(net, "d_0", SIZE, weights / "d_0.onnx")
    errors, tilts, pipeline = score_held_out(a.gt, weights, work / "eval", f"d0-{tag}")
    report = {"views": a.views, "garments": a.garments, "sample_garments": sample_garments(a.garments),
              "variants": a.variants, "real_share": a.real_share, "steps": a.steps, "training_views": len(X),
              "validation_views": len(VX), "val_by": a.val_by,
              "validation_garments": split_groups(render, "val"),
              "log": log, "held_out_input_view_l1": errors,
              "held_out_input_view_tilt": tilts,
              "pipeline": pipeline}
    (work / f"report_{tag}.json").write_text(json.dumps(report, indent=2))
    print(work / f"report_{tag}.json")
    if a.ship:
        ship(a, work, weights, net, log, errors, len(X), len(VX), train_s, time.perf_counter() - t_all)
    return 0


def ship(a, work: Path, weights: Path, net, log: list, errors: dict, n_train: int, n_val: int, train_s: float,
         total_s: float) -> None:
    """d_0.onnx into the package's weights, its entry (``d_0``) into model_card.json and MODEL_CARD.md rewritten."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from train_completers import model_card_markdown

    from gceval.completers.learned import WEIGHTS_DIR as WEIGHTS

    from gceval.train.trainer import machine

    split = json.loads((ROOT / "benchmarks" / "learned_split.json").read_text())
    entry = {"parameters": sum(p.numel() for p in net.parameters()), "input_size": SIZE,
             "training": {"steps": a.steps, "seed": a.seed, "batch_size": 16, "lr": 3e-3, "train_views": n_train,
                          "val_views": n_val, "train_s": round(train_s, 1),
                          "val_masked_l1_prior": log[0]["val_masked_l1"], "val_masked_l1": log[-1]["val_masked_l1"]},
             "data": {"views": a.views, "garments": a.garments, "sample_garments": sample_garments(a.garments),
                      "variants": a.variants, "real_share": a.real_share, "render_resolution": 192,
                      "spp": 8, "lighting": "uniform, --random-lighting",
                      "sources": split["splits"]["train"], "held_out": sorted(set(split["splits"]["test"])
                                                                              | set(split.get("held_out_copies", [])))},
             "held_out_input_view_l1": errors, "machine": machine(),
             "recipe": {"command": "benchmarks/d0_views.py " + " ".join(
                 x if not x.startswith("/") else Path(x).name for x in sys.argv[1:]), "total_wall_s": round(total_s, 1)}}
    card = json.loads((WEIGHTS / "model_card.json").read_text())
    card["d_0"] = entry
    shutil.copy(weights / "d_0.onnx", WEIGHTS / "d_0.onnx")
    (WEIGHTS / "model_card.json").write_text(json.dumps(card, indent=2, sort_keys=True) + "\n")
    (WEIGHTS / "MODEL_CARD.md").write_text(model_card_markdown(card))
    print(f"shipped {WEIGHTS / 'd_0.onnx'} and its model card entry")


if __name__ == "__main__":
    sys.exit(main())
