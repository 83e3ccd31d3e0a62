"""Training-ready data: splits by asset (seeded, written once, carried into the pairs, read by PairDataset and
gceval run) and the complete training sample (cameras, anchor depth and mask, alpha, one background convention with
gceval, CHW)."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from gcdata.cli import main as gcdata_main


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The four embedded samples rendered at 48 px, 2 spp, and simulated; split with test 0.25 and val 0.25."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset

    root = tmp_path_factory.mktemp("training")
    write_samples(root / "assets", seed=0)
    s = render_dataset([root / "assets"], root / "render", load_render_config(None, {"resolution": 48, "spp": 2,
                                                                                      "random_views": 1}), False)
    assert s.ok, s.text()
    assert gcdata_main(["split", str(root / "render"), "--test", "0.25", "--val", "0.25", "--seed", "3"]) == 0
    s = simulate_dataset(root / "render", root / "pairs", load_simulate_config(None, {"report_samples": 0,
                                                                                     "random_views": 1}), False)
    assert s.ok, s.text()
    return root


def test_split_is_by_asset_seeded_and_written_once(data, capsys):
    from gcdata.splits import draw_splits, read_splits

    doc = json.loads((data / "render/splits.json").read_text())
    s = read_splits(data / "render")
    ids = sorted(sum(s.values(), []))
    assert ids == ["skirt", "trousers", "tshirt", "tshirt_glb"] and len(set(ids)) == 4
    assert (len(s["train"]), len(s["val"]), len(s["test"])) == (2, 1, 1)
    assert doc["seed"] == 3 and doc["fractions"] == {"val": 0.25, "test": 0.25} and "permuted" in doc["method"]
    assert draw_splits(ids, 3, 0.25, 0.25) == s                      # reproducible from what the file records
    assert any(draw_splits(ids, k, 0.25, 0.25) != s for k in range(4, 12))  # and the seed matters
    before = (data / "render/splits.json").read_bytes()
    capsys.readouterr()
    assert gcdata_main(["split", str(data / "render"), "--seed", "99"]) == 0  # written once: kept
    assert "kept" in capsys.readouterr().out and (data / "render/splits.json").read_bytes() == before
    # the pairs folder carries it, byte for byte
    assert (data / "pairs/splits.json").read_bytes() == before


def test_pair_dataset_reads_the_split(data):
    from gcdata.dataset import PairDataset
    from gcdata.splits import read_splits

    s = read_splits(data / "pairs")
    every = PairDataset(data / "pairs")
    for name in ("train", "val", "test"):
        ds = PairDataset(data / "pairs", split=name)
        assert {l["asset"] for l in ds.lines} == set(s[name]) and len(ds) > 0
    assert sum(len(PairDataset(data / "pairs", split=n)) for n in ("train", "val", "test")) == len(every)
    with pytest.raises(Exception, match="split must be one of"):
        PairDataset(data / "pairs", split="holdout")


def test_split_errors_name_the_file(data, tmp_path, capsys):
    from gcdata.errors import LayoutError
    from gcdata.splits import read_splits

    bad = tmp_path / "splits.json"
    bad.write_text(json.dumps({"schema": "gcdata-splits/1", "splits": {"train": ["a"], "val": [], "test": ["a"]}}))
    with pytest.raises(LayoutError, match=r"splits.json: asset 'a' is in both train and test"):
        read_splits(bad)
    assert gcdata_main(["split", str(tmp_path / "nothing")]) == 2
    assert "no complete asset" in capsys.readouterr().err
    assert gcdata_main(["split", str(data / "render"), "--val", "0.6", "--test", "0.5"]) == 2
    assert "must leave assets for training" in capsys.readouterr().err


def test_complete_training_sample(data):
    """Everything a training step needs, consistent with the files and with the cameras: the target's depth,
    unprojected with K and target_c2w and projected with K and anchor_c2w, lands where R, T put it."""
    from gcdata.dataset import PairDataset
    from gcdata.imageio import read_exr_channel, read_png, read_rgb_float

    ds = PairDataset(data / "pairs")
    i = next(k for k, l in enumerate(ds.lines) if l["step"] == 2)
    it, l = ds[i], ds.lines[i]
    for k in ("warped_rgb", "anchor_rgb", "target_rgb"):
        ref = read_rgb_float(data / "pairs" / l[k], background=1.0)
        assert it[k].shape == (48, 48, 3) and it[k].dtype == np.float32 and np.abs(it[k] - ref).max() < 1e-6, k
    assert np.array_equal(it["known_mask"], read_png(data / "pairs" / l["known_mask"]) > 127)
    assert np.array_equal(it["anchor_mask"], read_png(data / "pairs" / l["anchor_mask"]) > 127)
    assert np.array_equal(it["anchor_depth"], read_exr_channel(data / "pairs" / l["anchor_depth"], "Z"))
    assert np.allclose(it["target_alpha"], read_png(data / "pairs" / l["target_rgb"])[..., 3] / 255.0, atol=1e-6)
    assert it["task"] == "recon" and it["K"].shape == (3, 3) and it["anchor_c2w"].shape == (4, 4)
    # cameras: x_t = R x_a + T must equal w2c_t @ c2w_a
    w2c_t = np.linalg.inv(it["target_c2w"].astype(np.float64))
    rel = w2c_t @ it["anchor_c2w"].astype(np.float64)
    assert np.allclose(rel[:3, :3], it["R"], atol=1e-5) and np.allclose(rel[:3, 3], it["T"], atol=1e-5)
    # background convention: black on request, the same pixels elsewhere
    black = PairDataset(data / "pairs", background="black")[i]
    bg = ~(read_png(data / "pairs" / l["target_rgb"])[..., 3] > 0)
    assert np.all(it["target_rgb"][bg] == 1.0) and np.all(black["target_rgb"][bg] == 0.0)
    fg = read_png(data / "pairs" / l["target_rgb"])[..., 3] == 255
    assert np.array_equal(it["target_rgb"][fg], black["target_rgb"][fg])
    # CHW: the same arrays, channels first
    chw = PairDataset(data / "pairs", layout="CHW")[i]
    assert chw["target_rgb"].shape == (3, 48, 48) and chw["target_depth"].shape == (1, 48, 48)
    assert np.array_equal(chw["warped_rgb"].transpose(1, 2, 0), it["warped_rgb"])
    assert np.array_equal(chw["known_mask"][0], it["known_mask"])
    with pytest.raises(Exception, match="layout must be one of"):
        PairDataset(data / "pairs", layout="NHWC")


@pytest.mark.parametrize("layout", ["HWC", "CHW"])
@pytest.mark.parametrize("background", ["white", "black"])
@pytest.mark.parametrize("width", [256, 253])
def test_compositing_is_the_float32_rule_on_every_colour_and_alpha(tmp_path, layout, background, width):
    """PairDataset's fast compositing (integer arithmetic in the alpha's box, one rounding) gives, bit for bit, the
    float32 rule ``(c * a + bg * (255 - a) * 255) * float32(1 / 255^2)`` on all 256 x 256 pairs of colour and alpha,
    for widths a multiple of 8 or not, and leaves the background outside the box."""
    from gcdata.dataset import PairDataset
    from gcdata.imageio import BACKGROUNDS

    c, a = np.meshgrid(np.arange(256), np.arange(256), indexing="ij")
    rgba = np.zeros((260, width + 4, 4), np.uint8)  # a transparent margin: the box is found, not the whole frame
    w = min(width, 256)
    rgba[2:258, 2:2 + w, 0], rgba[2:258, 2:2 + w, 1] = c[:, :w], 255 - c[:, :w]
    rgba[2:258, 2:2 + w, 2], rgba[2:258, 2:2 + w, 3] = c[:, :w] // 2, a[:, :w]
    ds = PairDataset.__new__(PairDataset)  # the compositing alone, no folder
    ds.layout, ds._bg = layout, np.asarray(BACKGROUNDS[background], np.float32)
    rgb, alpha = ds._rgb(rgba)
    if layout == "CHW":
        rgb = rgb.transpose(1, 2, 0)
    f = rgba.astype(np.float32)
    bg = np.asarray(BACKGROUNDS[background], np.float32)
    ref = (f[..., :3] * f[..., 3:] + bg * ((np.float32(255) - f[..., 3:]) * np.float32(255))) * np.float32(1 / 65025)
    assert rgb.dtype == np.float32 and np.array_equal(rgb, ref.astype(np.float32))
    assert np.array_equal(alpha, f[..., 3] * np.float32(1 / 255))
    assert np.all(rgb[:2] == bg) and np.all(alpha[:, -2:] == 0)


def test_split_groups_keep_every_variant_with_its_garment(tmp_path, capsys):
    """``gcdata split --groups variants.json``: a garment's variants and the garment itself land in one split (found
    by the rendered files' hashes, not by their names), the draw counts garments and is reproducible from what the
    file records; a variants.json that made none of the dataset's assets is one line naming it."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.splits import draw_splits, read_splits, split_groups
    from gcdata.variants import VariantsConfig, write_variants

    sources = write_samples(tmp_path / "src", names=["skirt", "tshirt", "trousers"], seed=0)
    write_variants(sources, tmp_path / "variants", VariantsConfig(count=9, seed=0), log=lambda s: None)
    cfg = load_render_config(None, {"resolution": 24, "spp": 1, "random_views": 0, "trajectories": ["front"],
                                    "view_tables": {"front": [[0, 0]]}})
    s = render_dataset([tmp_path / "src", tmp_path / "variants"], tmp_path / "render", cfg, False)
    assert s.ok, s.text()
    render = tmp_path / "render"
    assert gcdata_main(["split", str(render), "--val", "0.34", "--test", "0.34", "--seed", "1",
                        "--groups", str(tmp_path / "variants" / "variants.json")]) == 0
    doc = json.loads((render / "splits.json").read_text())
    groups = doc["groups"]["assets"]
    assert len(groups) == 12 and set(groups.values()) == {"skirt", "tshirt", "trousers"}  # 3 garments + 9 variants
    where = {a: n for n, ids in read_splits(render).items() for a in ids}
    for garment in ("skirt", "tshirt", "trousers"):
        members = [a for a, g in groups.items() if g == garment]
        assert garment in members and len(members) == 4 and len({where[a] for a in members}) == 1
    assert sorted(len(v) for v in doc["splits"].values()) == [4, 4, 4]  # one garment in each split
    assert draw_splits(list(where), doc["seed"], 0.34, 0.34, groups) == read_splits(render)
    assert sorted(split_groups(render, n)[0] for n in ("train", "val", "test")) == ["skirt", "trousers", "tshirt"]

    other = tmp_path / "other"  # a variant of a copy of the skirt, the copy gone: nothing in it was rendered
    shutil.copytree(sources[0].parent, tmp_path / "copy")
    write_variants([tmp_path / "copy"], other, VariantsConfig(count=1, seed=5), log=lambda s: None)
    shutil.rmtree(tmp_path / "copy")
    capsys.readouterr()
    assert gcdata_main(["split", str(render), "--force", "--groups", str(other / "variants.json")]) != 0
    err = capsys.readouterr().err
    assert "variants.json" in err and "none of its variants" in err and len(err.strip().splitlines()) == 1
    assert json.loads((render / "splits.json").read_text()) == doc  # the refused draw wrote nothing
