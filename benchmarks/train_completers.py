"""The recipe of the shipped learned completers: training data from nothing but what the project may use, training,
export, and the model card -- into ``gceval/completers/weights/``.

    .venv/bin/python benchmarks/train_completers.py [--work benchmarks/results/train_completers] [--steps N] ...

1. sources: the ``train`` assets of ``benchmarks/learned_split.json`` (the split of the shared assets, decided once,
   by asset; its ``test`` outfits and every format copy of them are never used here) and the embedded sample
   garments (``gcdata samples``: T-shirt, trousers, skirt; ``--garments all``: every garment and outfit it makes);
2. ``gcdata variants``: ``--variants`` garments made from those (procedural fabrics, smooth deformations, plane cuts);
3. ``gcdata render`` of sources and variants at ``--resolution`` under uniform light with ``--random-lighting``
   (the protocol's ground truth is lit uniformly), random object rotations (the render default, 5 degrees);
4. ``gcdata split`` (the val split: ``--val-by asset``, 6% of the assets, variants of training garments, as the
   shipped weights were validated; ``garment``: 20% of the garments, each with every variant of it, none trained
   on -- ``gcdata split --groups``), ``gcdata simulate`` (reconstruction pairs);
5. ``gceval train-completers`` (configs/train.yaml, the flags below), the ONNX export; the pairs' classical bases
   come from the inflated-silhouette prior (the shipped f_img and f_depth), or with ``--base-front d0`` from the
   prior whose front is the shipped D_0 network's (``d_0.onnx``, made by ``benchmarks/d0_views.py --ship``), as
   `ours --completer learned` gives them at inference;
6. the ONNX files, ``MODEL_CARD.md`` and ``model_card.json`` into the package.

Each stage is the toolkit's own command and resumes (a killed recipe re-run continues); the card records every
stage's wall time and the machine.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SPLIT = ROOT / "benchmarks" / "learned_split.json"
WEIGHTS = ROOT / "gceval" / "completers" / "weights"


def run(cmd: list, log: list, env: dict | None = None) -> float:
    """Run one stage (a toolkit command) from the checkout, echoed; its wall time appended to ``log``."""
    t = time.perf_counter()
    print("$", " ".join(map(str, cmd)), flush=True)
    subprocess.run([str(c) for c in cmd], check=True, cwd=ROOT, env=env)
    dt = time.perf_counter() - t
    log.append({"command": " ".join(map(str, cmd)), "wall_s": round(dt, 1)})
    return dt


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", type=Path, default=ROOT / "benchmarks" / "results" / "train_completers")
    ap.add_argument("--assets", type=Path, default=ROOT.parent / "shared" / "assets")
    ap.add_argument("--variants", type=int, default=80)
    ap.add_argument("--resolution", type=int, default=192)
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--garments", choices=("samples", "all"), default="samples",
                    help="the sample garments among the sources: the T-shirt, trousers and skirt (the shipped "
                         "weights'), or every garment and outfit of `gcdata samples` (as d0_views.py --garments all)")
    ap.add_argument("--base-front", choices=("inflation", "d0"), default="inflation",
                    help="the prior's front in the bases: the inflated silhouette's or the shipped d_0.onnx's D_0")
    ap.add_argument("--val-by", choices=("asset", "garment"), default="asset",
                    help="the validation split: 6%% of the assets (the shipped weights'), or 20%% of the garments "
                         "with every variant of them (garments never trained on)")
    ap.add_argument("--train-args", default="", help="more `gceval train-completers` flags, one string")
    ap.add_argument("--no-ship", action="store_true", help="leave the package's weights as they are")
    ap.add_argument("--note", default="", help="a line for the model card (e.g. what an earlier, resumed run did)")
    a = ap.parse_args()
    t_all = time.perf_counter()
    work = a.work.resolve()
    log: list = []
    split = json.loads(SPLIT.read_text())
    index = {e["id"]: e for e in json.loads((a.assets / "index.json").read_text())}
    train_ids = split["splits"]["train"]
    held_out = set(split["splits"]["test"]) | set(split.get("held_out_copies", []))
    assert not held_out & set(train_ids), "a held-out asset in the train list"
    sources = [a.assets / index[i]["path"] for i in train_ids]
    from gcdata.samples import write_samples
    from gcdata.splits import split_groups

    from d0_views import sample_garments  # this folder's sibling script: one list of the sample garments

    samples = write_samples(work / "samples", seed=a.seed, names=sample_garments(a.garments))
    inputs = sources + samples
    run([BIN / "gcdata", "variants", *inputs, work / "variants", "--count", a.variants, "--seed", a.seed], log)
    # --no-rays-in-box: whole-frame rays, as when the shipped weights were made (rays through the box, the render
    # default since, draw other noise: the same recipe would give other bytes of data and of weights)
    run([BIN / "gcdata", "render", *inputs, work / "variants", work / "render", "--resolution", a.resolution,
         "--spp", a.spp, "--lighting", "uniform", "--random-lighting", "--no-rays-in-box", "--workers", a.workers,
         "--seed", a.seed, "--quiet"], log)
    # --force: the split is drawn again (seeded: the same assets give the same split) when --variants grows
    by = ["--val", 0.06] if a.val_by == "asset" else ["--val", 0.2, "--groups", work / "variants" / "variants.json"]
    run([BIN / "gcdata", "split", work / "render", *by, "--test", 0, "--seed", a.seed, "--force"], log)
    run([BIN / "gcdata", "simulate", work / "render", work / "pairs", "--report-samples", 0, "--workers", a.workers,
         "--quiet"], log)
    run([BIN / "gceval", "train-completers", work / "pairs", "--out", work / "run", "--steps", a.steps,
         "--device", a.device, "--seed", a.seed, "--base-front", a.base_front, *a.train_args.split()], log)
    total = time.perf_counter() - t_all
    doc = json.loads((work / "run" / "export" / "training.json").read_text())
    rendered = sorted(p.parent.name for p in (work / "render").glob("*/meta.json"))
    card = {"schema": "gceval-model-card/1", "networks": doc["parameters"], "format": doc["format"],
            "input_size": doc["config"]["input_size"], "training": {k: doc[k] for k in (
                "steps", "seed", "train_pairs", "train_assets", "anchor_views", "val_pairs", "train_s", "validation",
                "final_train", "data_fingerprint", "base")}, "validation_classical": doc.get("validation_classical"),
            "config": doc["config"], "machine": doc["machine"],
            "data": {"sources": [str(p.relative_to(a.assets)) if a.assets in p.parents else p.name for p in sources]
                     + [f"gcdata samples: {p.parent.name}" for p in samples],
                     "variants": a.variants, "render_resolution": a.resolution, "spp": a.spp,
                     "lighting": "uniform, --random-lighting", "rendered_assets": len(rendered),
                     "split_file": str(SPLIT.relative_to(ROOT)), "held_out": sorted(held_out),
                     **({"val_by": "garment", "validation_garments": split_groups(work / "render", "val")}
                        if a.val_by == "garment" else {})},
            "recipe": {"command": "benchmarks/train_completers.py " + " ".join(
                x for i, x in enumerate(sys.argv[1:]) if x != "--note" and (i == 0 or sys.argv[i] != "--note")),
                "stages": log,
                       "total_wall_s": round(total, 1), "note": a.note}}
    shipped = WEIGHTS / "model_card.json"
    if not a.no_ship and shipped.is_file() and "d_0" in json.loads(shipped.read_text()):
        card["d_0"] = json.loads(shipped.read_text())["d_0"]  # the D_0 network's own recipe (d0_views.py) stays
    (work / "model_card.json").write_text(json.dumps(card, indent=2, sort_keys=True) + "\n")
    md = model_card_markdown(card)
    (work / "MODEL_CARD.md").write_text(md)
    shutil.copy(work / "run" / "loss_curve.png", work / "loss_curve.png")
    if not a.no_ship:
        WEIGHTS.mkdir(exist_ok=True)
        for m in ("f_img", "f_depth"):
            shutil.copy(work / "run" / "export" / f"{m}.onnx", WEIGHTS / f"{m}.onnx")
        shutil.copy(work / "model_card.json", WEIGHTS / "model_card.json")
        (WEIGHTS / "MODEL_CARD.md").write_text(md)
        shutil.copy(work / "run" / "loss_curve.png", ROOT / "docs" / "learned_loss_curve.png")
    print(md)
    print(f"recipe: {total / 60:.1f} min end to end")
    return 0


def model_card_markdown(card: dict) -> str:
    t, d, m = card["training"], card["data"], card["machine"]
    val = t["validation"] or {}
    lines = [
        "# Model card: gceval's learned completers (f_img, f_depth)", "",
        "Small fully convolutional U-Nets (`gceval/train/nets.py`) run with onnxruntime by "
        "`gceval run --method ours --completer learned` (`gceval/completers/learned.py`). Each network corrects "
        "the classical completer: the classical answer for the view (the shape prior's colours, silhouette and "
        "depth; " + _base_words(t.get("base", "inflation")) + ") is an input, and the network's output is a "
        "residual added to it where nothing is known; the output head starts at zero, so step 0 is the classical "
        "completer.", "",
        f"- Networks: f_img {card['networks'].get('f_img', 0):,} parameters, f_depth "
        f"{card['networks'].get('f_depth', 0):,}; internal size {card['input_size']} px; format {card['format']}.",
        f"- Data: {t['train_pairs']} training pairs from {t['train_assets']} garments ({t['anchor_views']} anchor "
        f"views for D_0), {t['val_pairs']} validation pairs; rendered at {d['render_resolution']} px, {d['spp']} spp, "
        f"{d['lighting']}. Sources: {', '.join(d['sources'])}; plus {d['variants']} `gcdata variants` of them.",
        f"- Never trained on (split `{d['split_file']}`, by asset): {', '.join(d['held_out'])}.",
        f"- Training: {t['steps']} steps per network, seed {t['seed']}, batch {card['config']['batch_size']}, "
        f"lr {card['config']['lr']}, device {card['config']['device']}; {t['train_s'] / 60:.1f} min of training.",
        f"- Machine: {m['platform']}, {m['cpus']} CPUs, torch {m['torch']}"
        + (f", GPU {m['cuda']}" if m.get("cuda") else "") + ".",
        f"- Recipe: `{card['recipe']['command']}`, {card['recipe']['total_wall_s'] / 60:.1f} min end to end "
        "(data, training, export; stages that an earlier run finished are skipped and take seconds)."
        + (f" {card['recipe']['note']}" if card["recipe"].get("note") else ""), "",
        "Validation losses (the val split's pairs; " + (
            f"val garments: {', '.join(d['validation_garments'])}, each with every variant of it, none trained on"
            if d.get("val_by") == "garment" else "val garments are variants of training sources") + "), before training "
        "(step 0: the classical completers) and after:", "",
        "| network | loss | classical (step 0) | trained |", "| --- | --- | --- | --- |"]
    base = card.get("validation_classical") or {}
    for net, losses in val.items():
        if isinstance(losses, dict):
            b = base.get(net) or {}
            lines += [f"| {net} | {k} | {b[k]:.4f} | {v:.4f} |" if k in b else f"| {net} | {k} | – | {v:.4f} |"
                      for k, v in losses.items()]
    if card.get("scored"):  # pipeline scores added by hand from a benchmark's output (a list of markdown lines)
        lines += [""] + card["scored"]
    lines += ["", "Stages (wall time):", ""]
    lines += [f"- `{s['command'].replace(str(ROOT) + '/', '')}`: {s['wall_s']:.0f} s" for s in card["recipe"]["stages"]]
    if "d_0" in card:
        lines += [""] + d0_card_markdown(card["d_0"])
    return "\n".join(lines) + "\n"


def _base_words(base: str) -> str:
    """The prior's front the bases were made with (training.json's ``base``)."""
    if base == "inflation":
        return "its front the inflated silhouette's"
    return (f"its front the input view's D_0 from the D_0 network below (`d_0.onnx`, sha256 {base.split(':')[-1]}...), "
            "as `--completer learned` makes it")


def d0_card_markdown(e: dict) -> list[str]:
    """The D_0 network's section (``d_0.onnx``, made by benchmarks/d0_views.py)."""
    t, d, m = e["training"], e["data"], e["machine"]
    lines = [
        "## D_0: a network for the input view's depth (`d_0.onnx`)", "",
        "f_depth's architecture and channel layout, trained for D_0 alone: the input view's colours and mask with "
        "nothing known, correcting the inflated silhouette's front (`LearnedDepthEstimator` runs it where the "
        "weights folder holds it; f_depth still completes the other views).", "",
        f"- Network: {e['parameters']:,} parameters; internal size {e['input_size']} px.",
        f"- Data: {t['train_views']} training and {t['val_views']} validation input views (`--views {d['views']}`: "
        f"the front view alone, posed as the protocol's input view), one per garment: the split's train sources "
        f"({', '.join(d['sources'])}), the sample garments (`--garments {d['garments']}`) and {d['variants']} "
        f"`gcdata variants` of them; rendered at {d['render_resolution']} px, {d['spp']} spp, {d['lighting']}.",
        f"- Never trained on: {', '.join(d['held_out'])}.",
        f"- Training: {t['steps']} steps, seed {t['seed']}, batch {t['batch_size']}, Adam lr {t['lr']} (warm-up, "
        f"cosine), masked L1 of the composed depth; {t['train_s'] / 60:.1f} min of training. Validation masked L1: "
        f"{t['val_masked_l1_prior']:.4f} (the prior) -> {t['val_masked_l1']:.4f}.",
        f"- Machine: {m['platform']}, {m['cpus']} CPUs, torch {m['torch']}"
        + (f", GPU {m['cuda']}" if m.get("cuda") else "") + ".",
        f"- Recipe: `{e['recipe']['command']}`, {e['recipe']['total_wall_s'] / 60:.1f} min end to end (stages an "
        "earlier run of the same command finished, the training included, are skipped and take seconds).", "",
        "Mean |D_0 - depth| on the held-out outfits' input views (never trained on):", "",
        "| outfit | the prior | f_depth as D_0 | d_0 |", "| --- | --- | --- | --- |"]
    lines += [f"| {k} | {v['prior']:.4f} | {v['shipped']:.4f} | {v['this']:.4f} |"
              for k, v in e["held_out_input_view_l1"].items()]
    return lines + ([""] + e["scored"] if e.get("scored") else [])


if __name__ == "__main__":
    sys.exit(main())
