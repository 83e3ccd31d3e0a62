"""Learned completers: training on a tiny pairs set (loss falls, seeded, resumable), ONNX export equal to torch, the
torch LPIPS equal to the numpy one, onnxruntime inference behind the completer interfaces, bad weights and bad
PAIRS named in one line, and the garment variants generator."""
from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcdata.config import load_config

ROOT = Path(__file__).resolve().parents[1]
TINY = {"input_size": 32, "widths": [8, 16, 32], "steps": 24, "batch_size": 4, "log_every": 100, "checkpoint_every": 5,
        "val_every": 100, "max_val_pairs": 8, "warmup_steps": 5, "threads": 1, "lr": 0.01}


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    """The embedded samples rendered at 48 px (zigzag + 2 random views) and simulated; one asset is val."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset
    from gcdata.splits import SplitConfig, write_dataset_splits

    root = tmp_path_factory.mktemp("learned")
    write_samples(root / "assets", names=["tshirt", "trousers", "skirt"])
    cfg = load_render_config(None, {"resolution": 48, "spp": 2, "random_views": 2, "lighting": "uniform"})
    assert render_dataset([root / "assets"], root / "render", cfg, show_progress=False).ok
    write_dataset_splits(root / "render", SplitConfig(val=0.34, test=0.0))
    s = simulate_dataset(root / "render", root / "pairs", load_simulate_config(None, {"report_samples": 0, "random_views": 2}),
                         show_progress=False)
    assert s.ok
    return root / "pairs"


def _cfg(out, **kw):
    from gceval.train.trainer import TrainConfig

    return load_config(TrainConfig, None, {**TINY, "out": str(out), **kw})


def _weights(run: Path) -> dict:
    import torch

    st = torch.load(run / "checkpoint.pt", weights_only=False)
    return {f"{m}.{k}": v for m, sd in st["models"].items() for k, v in sd.items()}


@pytest.fixture(scope="module")
def trained(pairs, tmp_path_factory):
    pytest.importorskip("torch")
    from gceval.train.trainer import train_completers

    run = tmp_path_factory.mktemp("run")
    doc = train_completers([pairs], _cfg(run), log=lambda s: None)
    return run, doc


def test_training_improves_on_the_classical_base(trained, pairs):
    """Step 0 is the classical completers (zero residual); after training, the networks' losses over the pairs
    they trained on are lower than the classical base's, for f_img and for f_depth on pairs and anchor views."""
    import torch

    from gceval.train.trainer import _Trainer, load_samples

    run, doc = trained
    cfg = _cfg(run)
    data = load_samples([pairs], "train", cfg.input_size)
    tr = _Trainer(cfg, data, None)
    before = tr.losses_on(data)
    tr.load(torch.load(run / "checkpoint.pt", weights_only=False))
    after = tr.losses_on(data)
    assert after["f_img"]["total"] < 0.99 * before["f_img"]["total"], (before, after)
    for k in ("masked_l1_pairs", "masked_l1_anchors"):
        assert after["f_depth"][k] < 0.9 * before["f_depth"][k], (k, before, after)
    assert doc["validation_classical"]["step"] == 0 and doc["validation"]["f_depth"]
    assert doc["train_pairs"] > 0 and doc["val_pairs"] > 0
    for f in ("loss_curve.png", "export/f_img.onnx", "export/f_depth.onnx", "export/training.json"):
        assert (run / f).is_file(), f


def test_same_seed_same_weights_and_resume(pairs, trained, tmp_path):
    """A second run with the seed gives the same weights; a run interrupted at step 13 (checkpoints every 5) and
    resumed ends with the same weights as the uninterrupted one."""
    from gceval.train.trainer import train_completers

    run, _ = trained
    ref = _weights(run)

    def stop(step):
        if step == 13:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_completers([pairs], _cfg(tmp_path / "b"), log=lambda s: None, on_step=stop)
    import torch

    assert torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)["step"] == 10
    lines = []
    train_completers([pairs], _cfg(tmp_path / "b"), log=lines.append)
    assert any("resumed" in l and "step 10" in l for l in lines)
    got = _weights(tmp_path / "b")
    assert ref.keys() == got.keys()
    assert all(torch.equal(ref[k], got[k]) for k in ref)


def test_onnx_equals_torch(trained, pairs):
    import torch

    from gceval.completers.learned import load_model
    from gceval.train.nets import DepthNet, ImageNet
    from gceval.train.trainer import load_samples

    run, _ = trained
    st = torch.load(run / "checkpoint.pt", weights_only=False)
    data = load_samples([pairs], "train", 32)
    x_img = np.concatenate([data.img_x[:2], np.broadcast_to(data.pose[:2, :, None, None], (2, 12, 32, 32))], 1)  # pose last
    for name, net, x in (("f_img", ImageNet((8, 16, 32)), x_img), ("f_depth", DepthNet((8, 16, 32)), data.dep_x[:2])):
        net.load_state_dict(st["models"][name])
        with torch.no_grad():
            ref = net.eval()(torch.from_numpy(np.ascontiguousarray(x))).numpy()
        model = load_model(name, run / "export")
        got = np.stack([model(xi) for xi in x])
        assert np.abs(got - ref).max() < 1e-4, name


def _pair_step(pairs, i=1, size=48):
    from gcdata.camera import Camera, Intrinsics
    from gcdata.dataset import PairDataset
    from gcdata.progressive import SplatResult, StepInput
    from gcdata.views import View
    from gceval.completers import Anchor

    it = PairDataset(pairs)[i]
    k = it["K"].astype(np.float64)
    intr = Intrinsics(k[0, 0], k[1, 1], k[0, 2], k[1, 2], size, size)
    cam_a, cam_t = (Camera(intr, it[c].astype(np.float64)) for c in ("anchor_c2w", "target_c2w"))
    image = np.concatenate([it["anchor_rgb"], it["anchor_alpha"][..., None]], -1)
    known = it["known_mask"]
    warped = SplatResult(np.where(known[..., None], it["warped_rgb"], 0.0).astype(np.float32),
                         it["warped_depth"], known, known.astype(np.float32))
    step = StepInput(1, View("v", "zigzag", 1, 60.0, 0.0, cam_t), warped, it["anchor_rgb"], it["R"], it["T"])
    return Anchor(image, cam_a, 0), step


def test_untrained_networks_are_the_classical_completers(pairs, tmp_path):
    """The networks correct the classical base: with their zero-initialised output heads (no training step), the
    exported ONNX completers give exactly the classical completers' images, masks, depths and D_0 at full
    resolution -- the composition (resize, residual, known pixels) adds nothing of its own."""
    pytest.importorskip("torch")
    from gceval.completers import DEPTH_COMPLETERS, DEPTH_ESTIMATORS, IMAGE_COMPLETERS, CompletionPipeline
    from gceval.config import MethodOptions
    from gceval.train.nets import DepthNet, ImageNet
    from gceval.train.trainer import export_onnx

    for kind, net in (("f_img", ImageNet((8, 16, 32))), ("f_depth", DepthNet((8, 16, 32)))):
        export_onnx(net, kind, 32, tmp_path / f"{kind}.onnx")
    learned = replace(MethodOptions(), learned_weights=str(tmp_path))
    results = {}
    for fam, opts in (("classical", MethodOptions()), ("learned", learned)):
        anchor, step = _pair_step(pairs)
        d0, m0 = DEPTH_ESTIMATORS.build(fam, opts).estimate(anchor)
        pipe = CompletionPipeline(IMAGE_COMPLETERS.build(fam, opts), DEPTH_COMPLETERS.build(fam, opts))
        pipe.begin(anchor)
        results[fam] = (d0, m0, pipe.complete(step))
    (d0c, m0c, c), (d0l, m0l, l) = results["classical"], results["learned"]
    assert np.array_equal(m0c, m0l) and np.abs(d0c - d0l)[m0c].max() < 1e-5
    assert np.array_equal(c.mask, l.mask) and c.mask.sum() > 100
    assert np.abs(c.rgb - l.rgb).max() < 1e-5 and np.abs(c.depth - l.depth).max() < 1e-5


def test_a_d0_network_in_the_weights_folder_makes_d0(pairs, tmp_path):
    """A weights folder with ``d_0.onnx`` runs it for D_0 (here a network whose residual is a constant 0.05: D_0 is
    the classical one plus 0.05 on the garment), while the depth completer keeps f_depth; a ``d_0.onnx`` of
    another kind is named."""
    pytest.importorskip("torch")
    from gceval.completers import DEPTH_ESTIMATORS
    from gceval.completers.learned import WeightsError
    from gceval.config import MethodOptions
    from gceval.train.nets import DepthNet, ImageNet
    from gceval.train.trainer import export_onnx

    export_onnx(ImageNet((8, 16, 32)), "f_img", 32, tmp_path / "f_img.onnx")
    export_onnx(DepthNet((8, 16, 32)), "f_depth", 32, tmp_path / "f_depth.onnx")
    shifted = DepthNet((8, 16, 32))
    shifted.unet.head.bias.data.fill_(0.05)
    export_onnx(shifted, "d_0", 32, tmp_path / "d_0.onnx")
    anchor, _ = _pair_step(pairs)
    d0c, m0 = DEPTH_ESTIMATORS.build("classical", MethodOptions()).estimate(anchor)
    opts = replace(MethodOptions(), learned_weights=str(tmp_path))
    est = DEPTH_ESTIMATORS.build("learned", opts)
    assert est.model.kind == "d_0"
    d0, m = est.estimate(anchor)
    assert np.array_equal(m, m0) and m0.sum() > 50
    assert np.allclose(d0[m0] - d0c[m0], 0.05, atol=1e-4)
    export_onnx(DepthNet((8, 16, 32)), "f_depth", 32, tmp_path / "d_0.onnx")
    other = tmp_path / "other"
    other.mkdir()
    for k in ("f_img", "f_depth", "d_0"):
        (other / f"{k}.onnx").write_bytes((tmp_path / f"{k}.onnx").read_bytes())
    with pytest.raises(WeightsError, match=r"d_0.onnx: a 'f_depth' model where 'd_0' is needed"):
        DEPTH_ESTIMATORS.build("learned", replace(MethodOptions(), learned_weights=str(other)))


def test_mean_onnx_is_the_mean_of_its_members(tmp_path):
    """``mean_onnx``: one network whose output is its members' mean (biases 0.02 and 0.06 give 0.04 more than an
    untrained member), recorded as an ensemble; members of another kind are refused."""
    pytest.importorskip("torch")
    from gceval.completers.learned import OnnxModel
    from gceval.train.nets import DepthNet
    from gceval.train.trainer import export_onnx, mean_onnx

    members = []
    for i, bias in enumerate((0.02, 0.06)):
        net = DepthNet((8, 16, 32))
        net.unet.head.bias.data.fill_(bias)
        members.append(export_onnx(net, "d_0", 32, tmp_path / f"m{i}.onnx"))
    plain = OnnxModel(export_onnx(DepthNet((8, 16, 32)), "d_0", 32, tmp_path / "plain.onnx"), "d_0")
    mean = OnnxModel(mean_onnx(members, tmp_path / "d_0.onnx"), "d_0")
    x = np.random.default_rng(0).random((8, 32, 32)).astype(np.float32)
    a, b = OnnxModel(members[0], "d_0")(x), OnnxModel(members[1], "d_0")(x)
    assert np.allclose(mean(x), (a + b) / 2, atol=1e-6) and np.allclose(mean(x) - plain(x), 0.04, atol=1e-5)
    import onnx

    meta = {p.key: p.value for p in onnx.load(str(tmp_path / "d_0.onnx")).metadata_props}
    assert len(json.loads(meta["ensemble"])) == 2 and meta["kind"] == "d_0"
    other = export_onnx(DepthNet((8, 16, 32)), "f_depth", 32, tmp_path / "f_depth.onnx")
    with pytest.raises(ValueError, match="f_depth.onnx: another kind"):
        mean_onnx([members[0], other], tmp_path / "bad.onnx")
    assert not (tmp_path / "bad.onnx").exists()


def test_d0_bases_are_the_inference_bases(pairs, tmp_path):
    """base_front d0: the pairs' bases come from the prior whose front is the anchor's D_0 from a d_0 network. With
    an untrained d_0 (zero residual: D_0 = the inflated front) they are the inflation's bases; with one that moves
    D_0 back by 0.05 they change for the pairs but not for the anchor views (the D_0 role's base stays the
    inflated front); a folder without d_0.onnx is named before any work."""
    pytest.importorskip("torch")
    from gceval.completers.learned import DEPTH_INPUTS
    from gceval.train import TrainingError
    from gceval.train.nets import DepthNet
    from gceval.train.trainer import export_onnx, load_samples, train_completers

    for name, bias in (("zero", 0.0), ("shift", 0.05)):
        net = DepthNet((8, 16, 32))
        net.unet.head.bias.data.fill_(bias)
        export_onnx(net, "d_0", 32, tmp_path / name / "d_0.onnx")
    infl = load_samples([pairs], "train", 32)
    zero = load_samples([pairs], "train", 32, base_front="d0", d0_weights=str(tmp_path / "zero"))
    shift = load_samples([pairs], "train", 32, base_front="d0", d0_weights=str(tmp_path / "shift"))
    assert infl is not None and zero is not None and shift is not None
    n = infl.n_pairs
    assert np.abs(zero.dep_x - infl.dep_x).max() < 1e-4 and np.abs(zero.img_x - infl.img_x).max() < 1e-4
    base = list(DEPTH_INPUTS).index("base_depth_offset")
    moved = np.abs(shift.dep_x[:n, base] - infl.dep_x[:n, base])
    assert moved.max() > 0.02, moved.max()  # the bases follow D_0
    assert np.array_equal(shift.dep_x[n:], infl.dep_x[n:])  # anchor views: the inflated front
    with pytest.raises(TrainingError, match=r"d_0.onnx: no D_0 network here"):
        train_completers([pairs], _cfg(tmp_path / "run", base_front="d0", d0_weights=str(tmp_path / "none")),
                         log=lambda s: None)
    assert not (tmp_path / "run").exists()
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "d_0.onnx").write_bytes(b"not a model")
    from gceval.completers.learned import WeightsError

    with pytest.raises(WeightsError, match=r"d_0.onnx: not a readable ONNX model"):
        train_completers([pairs], _cfg(tmp_path / "run", base_front="d0", d0_weights=str(tmp_path / "bad")),
                         log=lambda s: None)
    assert not (tmp_path / "run").exists()


def test_torch_lpips_equals_numpy(pairs):
    torch = pytest.importorskip("torch")
    from gcdata.dataset import PairDataset
    from gceval.metrics.lpips import LPIPS
    from gceval.train.lpips_torch import TorchLPIPS

    it = PairDataset(pairs)[2]
    a, b = it["anchor_rgb"], it["target_rgb"]  # two real views of a garment
    a, b = np.kron(a, np.ones((2, 2, 1))).astype(np.float32), np.kron(b, np.ones((2, 2, 1))).astype(np.float32)
    ref = LPIPS()(a, b)
    t = lambda x: torch.from_numpy(x.transpose(2, 0, 1)[None].copy())
    with torch.no_grad():
        got = float(TorchLPIPS()(t(a), t(b))[0])
    assert ref > 0.01 and abs(got - ref) < 1e-4, (got, ref)


def test_learned_completers_keep_known_pixels(pairs):
    """The shipped f_img, f_depth and D_0 behind the interfaces on a 48 px pair (resized to their internal size and
    back): known pixels kept, depth positive, the same output twice."""
    from gceval.completers import DEPTH_COMPLETERS, DEPTH_ESTIMATORS, IMAGE_COMPLETERS, CompletionPipeline
    from gceval.config import MethodOptions

    opts = MethodOptions()
    anchor, step = _pair_step(pairs)
    est = DEPTH_ESTIMATORS.build("learned", opts)
    d0, m0 = est.estimate(anchor)
    assert d0.shape == (48, 48) and (d0[m0] > 0).all()
    known, warped = step.warped.mask, step.warped
    pipe = CompletionPipeline(IMAGE_COMPLETERS.build("learned", opts), DEPTH_COMPLETERS.build("learned", opts))
    pipe.begin(anchor)
    a, b = pipe.complete(step), pipe.complete(step)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)
    assert np.allclose(a.rgb[known], warped.rgb[known]) and np.allclose(a.depth[known], warped.depth[known])
    assert a.mask[known].all() and (a.depth[a.mask] > 0).all()


def _corrupt_variants(export: Path, tmp: Path):
    """Copies of f_img.onnx whose metadata says another input size, or another format version."""
    onnx = pytest.importorskip("onnx")
    for key_, value, name in (("input_size", "64", "size"), ("format", "gceval-learned-completer/0", "version")):
        p = onnx.load(str(export / "f_img.onnx"))
        for m in p.metadata_props:
            if m.key == key_:
                m.value = value
        d = tmp / name
        d.mkdir()
        onnx.save(p, str(d / "f_img.onnx"))
        yield d, {"size": "takes", "version": "another format version"}[name]


def test_bad_weights_named(tmp_path):
    from gceval.completers.learned import WEIGHTS_DIR, WeightsError, load_model

    with pytest.raises(WeightsError, match=r"missing.*f_img.onnx: weights file not found"):
        load_model("f_img", tmp_path / "missing")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "f_depth.onnx").write_bytes(b"not a model")
    with pytest.raises(WeightsError, match=r"f_depth.onnx: not a readable ONNX model"):
        load_model("f_depth", tmp_path / "bad")
    for folder, reason in _corrupt_variants(WEIGHTS_DIR, tmp_path):
        with pytest.raises(WeightsError, match=reason) as e:
            load_model("f_img", folder)
        assert str(folder / "f_img.onnx") in str(e.value) and "\n" not in str(e.value)


def test_bad_pairs_and_missing_torch_named(tmp_path, capsys, monkeypatch):
    from gceval.cli import main

    (tmp_path / "empty").mkdir()
    assert main(["train-completers", str(tmp_path / "empty"), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "empty: no pairs here" in err
    assert not (tmp_path / "run").exists()
    monkeypatch.setitem(sys.modules, "torch", None)
    from gceval.train import TrainingError, require_torch

    with pytest.raises(TrainingError, match=r"torch.*train\]"):
        require_torch()


def test_variants_deterministic(tmp_path):
    from gcdata.samples import write_samples
    from gcdata.variants import VariantsConfig, write_variants

    src = write_samples(tmp_path / "src", names=["skirt"])
    cfg = replace(VariantsConfig(count=2, texture_size=32), cut_probability=1.0, fabric_probability=1.0)
    a = write_variants(src, tmp_path / "a", cfg, log=lambda s: None)
    b = write_variants(src, tmp_path / "b", cfg, log=lambda s: None)
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    doc = json.loads((tmp_path / "a" / "variants.json").read_text())
    assert all("cut" in v and all("fabric" in p for p in v["parts"]) for v in doc["variants"])
    from gcdata.exchange import load_asset

    v = load_asset(a[0])
    orig = load_asset(src[0])
    assert v.face_count < orig.face_count  # the cut removed faces


def test_variants_do_not_depend_on_path_spelling(tmp_path, monkeypatch):
    """The same sources given by absolute and by relative paths (whose string order differs: "../b" sorts before
    "skirt", ".../a/skirt" before ".../b") give the same variants, source for source and byte for byte."""
    import os

    from gcdata.samples import write_samples
    from gcdata.variants import VariantsConfig, write_variants

    skirt = write_samples(tmp_path / "a", names=["skirt"])[0]
    tshirt = write_samples(tmp_path / "b", names=["tshirt"])[0]
    cfg = VariantsConfig(count=2, texture_size=32)
    absolute = write_variants([skirt, tshirt], tmp_path / "abs", cfg, log=lambda s: None)
    monkeypatch.chdir(tmp_path / "a")
    spelled = [Path(os.path.relpath(skirt)), Path(os.path.relpath(tshirt))]
    assert str(spelled[1]) < str(spelled[0])  # the relative spelling alone would put the T-shirt first
    relative = write_variants(spelled, tmp_path / "rel", cfg, log=lambda s: None)
    src = lambda d: [v["source"] for v in json.loads((d / "variants.json").read_text())["variants"]]
    assert src(tmp_path / "abs") == src(tmp_path / "rel") == ["skirt", "tshirt"]
    assert [p.read_bytes() for p in absolute] == [p.read_bytes() for p in relative]


def test_shipped_weights_load():
    """The packaged weights load (their layout and size match this gceval) and the model card names them."""
    from gceval.completers.learned import WEIGHTS_DIR, load_model

    card = json.loads((WEIGHTS_DIR / "model_card.json").read_text())
    for m in ("f_img", "f_depth"):
        model = load_model(m)
        assert model.size == card["input_size"]
        assert json.loads(model.metadata["steps"]) == card["training"]["steps"]
    held = set(card["data"]["held_out"])
    split = json.loads((ROOT / "benchmarks" / "learned_split.json").read_text())
    assert held == set(split["splits"]["test"]) | set(split["held_out_copies"])
    assert not held & set(split["splits"]["train"])
    # the D_0 network (benchmarks/d0_views.py --ship): its own card section, trained on none of the held-out assets
    d0, entry = load_model("d_0"), card["d_0"]
    assert d0.kind == "d_0" and d0.size == entry["input_size"]
    assert set(entry["data"]["held_out"]) == held and not held & set(entry["data"]["sources"])
    from gcdata.samples import GARMENT_NAMES

    assert set(entry["data"]["sample_garments"]) <= set(GARMENT_NAMES)
