"""gcdata export and gcdata.stream: shards by split whose streamed items equal PairDataset's array by array,
deterministic bytes, resume after kill -9, Hugging Face loading, shards dealt to ranks and workers, the dataset
card, and bad input named in one line with no shard half-written."""
from __future__ import annotations

import os
import signal
import subprocess
import time
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT
from gcdata.cli import main as gcdata_main
from gcdata.export import ExportConfig, export_dataset


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Two embedded samples rendered at 48 px, split (one test asset), simulated with reconstruction and edit pairs."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset

    root = tmp_path_factory.mktemp("export")
    write_samples(root / "assets", names=["tshirt", "skirt"])
    s = render_dataset([root / "assets"], root / "render",
                       load_render_config(None, {"resolution": 48, "spp": 2, "random_views": 1}), False)
    assert s.ok, s.text()
    assert gcdata_main(["split", str(root / "render"), "--test", "0.5", "--val", "0"]) == 0
    s = simulate_dataset(root / "render", root / "pairs",
                         load_simulate_config(None, {"report_samples": 0, "random_views": 1, "task": "recon,edit",
                                                     "edits": 1}), False)
    assert s.ok, s.text()
    return root


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _by_pair(items) -> dict:
    return {(it["asset"], it["task"], it["edit"], it["step"]): it for it in items}


def _assert_same_items(ref: dict, got: list[dict]) -> None:
    assert len(got) == len(ref)
    got = _by_pair(got)
    assert got.keys() == ref.keys()
    for k, r in ref.items():
        g = got[k]
        assert sorted(g) == sorted(r), k
        for name, a in r.items():
            b = g[name]
            if isinstance(a, np.ndarray):
                assert b.dtype == a.dtype and b.shape == a.shape, (k, name, b.dtype, b.shape)
                assert np.array_equal(a, b), (k, name)
            else:
                assert a == b and type(a) is type(b), (k, name, a, b)


@pytest.mark.parametrize("fmt,depth,layout,images", [("webdataset", "npy", "HWC", "png"), ("webdataset", "exr", "CHW", "png"),
                                                     ("hf", "npy", "CHW", "png"), ("webdataset", "npy", "CHW", "npy")])
def test_streamed_items_equal_pair_dataset(data, tmp_path, fmt, depth, layout, images):
    from gcdata.dataset import PairDataset
    from gcdata.stream import ShardStream

    s = export_dataset(data / "pairs", tmp_path / "shards",
                       ExportConfig(format=fmt, samples_per_shard=5, depth=depth, images=images), show_progress=False)
    assert s.ok, s.text()
    for split in ("train", "test"):
        ds = PairDataset(data / "pairs", split=split, layout=layout)
        ref = _by_pair(ds[i] for i in range(len(ds)))
        assert {k[1] for k in ref} == {"recon", "edit"}
        stream = ShardStream(tmp_path / "shards", split=split, shuffle_buffer=4, seed=3, layout=layout)
        got = list(stream)
        _assert_same_items(ref, got)
        assert len(stream) == len(ds)
        if split == "train":  # seeded: the same order again, another seed another order
            assert [g["step"] for g in ShardStream(tmp_path / "shards", split=split, shuffle_buffer=4, seed=3,
                                                   layout=layout)] == [g["step"] for g in got]


def test_same_input_same_shard_bytes_and_resume_skips(data, tmp_path):
    cfg = ExportConfig(samples_per_shard=4)
    a = export_dataset(data / "pairs", tmp_path / "a", cfg, show_progress=False, command="gcdata export")
    b = export_dataset(data / "pairs", tmp_path / "b", cfg, show_progress=False, command="gcdata export")
    assert a.ok and b.ok and a.written and a.written == b.written
    fa, fb = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert fa == fb
    again = export_dataset(data / "pairs", tmp_path / "a", cfg, show_progress=False, command="gcdata export")
    assert not again.written and again.skipped == a.written and _files(tmp_path / "a") == fa
    hf1 = export_dataset(data / "pairs", tmp_path / "h1", ExportConfig(format="hf"), show_progress=False, command="x")
    hf2 = export_dataset(data / "pairs", tmp_path / "h2", ExportConfig(format="hf"), show_progress=False, command="x")
    assert hf1.ok and hf2.ok and _files(tmp_path / "h1") == _files(tmp_path / "h2")
    # tar headers carry no time, owner or machine
    import tarfile

    with tarfile.open(tmp_path / "a" / a.written[0]) as tf:
        for ti in tf.getmembers():
            assert (ti.mtime, ti.uid, ti.gid, ti.uname, ti.mode) == (0, 0, 0, "gcdata", 0o444)


def test_hugging_face_loads_the_parquet_shards(data, tmp_path):
    datasets = pytest.importorskip("datasets")
    s = export_dataset(data / "pairs", tmp_path / "hf", ExportConfig(format="hf", samples_per_shard=6),
                       show_progress=False)
    assert s.ok
    files = {sp: str(tmp_path / "hf" / sp / "*.parquet") for sp in ("train", "test")}
    ds = datasets.load_dataset("parquet", data_files=files, cache_dir=str(tmp_path / "cache"))
    assert ds["train"].num_rows == s.samples["train"] and ds["test"].num_rows == s.samples["test"]
    assert isinstance(ds["train"].features["target_rgb"], datasets.Image)
    row = ds["train"][0]
    from gcdata.dataset import PairDataset

    ref = _by_pair(PairDataset(data / "pairs", split="train"))
    item = ref[(row["asset"], row["task"], row["edit"], row["step"])]
    stored = np.asarray(row["target_rgb"], np.float32) / 255.0  # the stored sRGB PNG, decoded by datasets
    alpha = stored[..., 3:]
    assert np.allclose(stored[..., :3] * alpha + (1 - alpha), item["target_rgb"], atol=1e-6)
    # the card's YAML header names the splits' files for the Hub
    head = (tmp_path / "hf" / "README.md").read_text().split("---")[1]
    card = yaml.safe_load(head)
    assert {c["split"]: c["path"] for c in card["configs"][0]["data_files"]} == {
        "train": "train/*.parquet", "test": "test/*.parquet"}


def test_shards_are_dealt_to_ranks_and_workers(data, tmp_path):
    from gcdata.stream import ShardStream

    s = export_dataset(data / "pairs", tmp_path / "s", ExportConfig(samples_per_shard=2), show_progress=False)
    stream = ShardStream(tmp_path / "s", split="train", seed=5)
    n = len(stream.shards)
    assert n >= 4
    for world, workers in ((1, 1), (2, 1), (2, 2), (3, 2)):
        got = [f for r in range(world) for w in range(workers) for f in stream.assigned_shards(r, world, w, workers)]
        assert sorted(got) == stream.shards  # every shard once per epoch
    first = stream.assigned_shards(0, 1, 0, 1)
    stream.set_epoch(1)
    assert stream.assigned_shards(0, 1, 0, 1) != first  # a new shard order each epoch
    # two ranks given explicitly read disjoint halves whose union is the split
    keys = []
    for rank in (0, 1):
        keys += [(i["asset"], i["task"], i["edit"], i["step"])
                 for i in ShardStream(tmp_path / "s", split="train", rank=rank, world_size=2)]
    assert len(keys) == len(set(keys)) == s.samples["train"]


def test_dataloader_workers_read_each_pair_once(data, tmp_path):
    torch = pytest.importorskip("torch")
    from torch.utils.data import DataLoader

    from gcdata.stream import ShardStream

    s = export_dataset(data / "pairs", tmp_path / "s", ExportConfig(samples_per_shard=3), show_progress=False)
    loader = DataLoader(ShardStream(tmp_path / "s", split="train", layout="CHW"), batch_size=4, num_workers=2)
    keys = []
    for batch in loader:
        assert isinstance(batch["target_rgb"], torch.Tensor) and batch["target_rgb"].shape[1:] == (3, 48, 48)
        keys += [(a, t, e, int(st)) for a, t, e, st in zip(batch["asset"], batch["task"], batch["edit"], batch["step"])]
    assert len(keys) == len(set(keys)) == s.samples["train"]


def _unbatch(batch: dict) -> list[dict]:
    """A batch (numpy, or torch tensors from a DataLoader) as the items it holds."""
    n = len(batch["asset"])
    items = []
    for j in range(n):
        it = {}
        for k, v in batch.items():
            if isinstance(v, list):
                it[k] = v[j]
            else:
                x = v[j].numpy() if hasattr(v, "numpy") else v[j]
                it[k] = int(x) if k == "step" else np.asarray(x)
        items.append(it)
    return items


@pytest.mark.parametrize("layout,images,workers", [("HWC", "png", 0), ("CHW", "npy", 0), ("HWC", "png", 2)])
def test_batched_stream_holds_pair_dataset_items(data, tmp_path, layout, images, workers):
    """ShardStream(batch_size=B) makes the batches itself, each sample written into its slot: batch for batch the
    fields, dtypes and values torch's collation of PairDataset items gives (in a DataLoader with batch_size=None,
    in the main process and in two workers, whose batches come in shared memory), the last one short."""
    torch = pytest.importorskip("torch")
    from torch.utils.data import DataLoader, default_collate

    from gcdata.dataset import PairDataset
    from gcdata.stream import ShardStream

    s = export_dataset(data / "pairs", tmp_path / "s", ExportConfig(samples_per_shard=3, images=images),
                       show_progress=False)
    assert s.ok, s.text()
    ds = PairDataset(data / "pairs", split="train", layout=layout)
    ref = _by_pair(ds[i] for i in range(len(ds)))
    stream = ShardStream(tmp_path / "s", split="train", layout=layout, shuffle_buffer=4, seed=1, batch_size=4)
    if workers == 0:  # plain iteration: numpy batches
        batches = list(stream)
        assert all(isinstance(b["target_rgb"], np.ndarray) and b["step"].dtype == np.int64 for b in batches)
    else:
        batches = list(DataLoader(stream, batch_size=None, num_workers=workers))
        assert all(isinstance(b["target_rgb"], torch.Tensor) for b in batches)
    sizes = [len(b["step"]) for b in batches]
    assert max(sizes) == 4 and sum(sizes) == len(ds) and (workers or sizes[:-1] == [4] * (len(sizes) - 1))
    _assert_same_items(ref, [it for b in batches for it in _unbatch(b)])
    # the fields and types of torch's collation of the same items
    first = batches[0]
    collated = default_collate([ref[(a, t, e, int(st))] for a, t, e, st in
                                zip(first["asset"], first["task"], first["edit"], first["step"])])
    assert list(first) == list(collated)
    for k, v in collated.items():
        got = torch.as_tensor(first[k]) if isinstance(v, torch.Tensor) else first[k]
        assert type(got) is type(v), k
        if isinstance(v, torch.Tensor):
            assert got.dtype == v.dtype and torch.equal(got, v), k
        else:
            assert got == v, k


def test_a_batch_of_two_resolutions_names_the_sample(data, tmp_path):
    from gcdata.errors import ConfigError, LayoutError
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset
    from gcdata.stream import ShardStream, _tar_samples

    write_samples(tmp_path / "assets", names=["skirt"])
    assert render_dataset([tmp_path / "assets"], tmp_path / "render",
                          load_render_config(None, {"resolution": 32, "spp": 1, "random_views": 0}), False).ok
    assert simulate_dataset(tmp_path / "render", tmp_path / "pairs",
                            load_simulate_config(None, {"report_samples": 0, "random_views": 0}), False).ok
    for name, root in (("a", data / "pairs"), ("b", tmp_path / "pairs")):
        assert export_dataset(root, tmp_path / name, ExportConfig(samples_per_shard=50), show_progress=False).ok
    stream = ShardStream(tmp_path / "a", split="train", batch_size=2)
    small = next(_tar_samples(tmp_path / "b" / ShardStream(tmp_path / "b", split="train").shards[0]))
    big = next(_tar_samples(tmp_path / "a" / stream.shards[0]))
    with pytest.raises(LayoutError, match=rf"{small[0]}: a 32x32 sample in a batch of 48x48 ones"):
        list(stream._batches(iter([big, small]), threads=1, shared=False))
    for bad in (0, 2.5, True):
        with pytest.raises(ConfigError, match="batch_size must be a whole number"):
            ShardStream(tmp_path / "a", split="train", batch_size=bad)


@pytest.mark.parametrize("images", ["png", "npy"])
def test_render_folder_export(data, tmp_path, images):
    from gcdata.layout.render import RenderDir
    from gcdata.stream import ShardStream

    s = export_dataset(data / "render", tmp_path / "r", ExportConfig(samples_per_shard=4, images=images),
                       show_progress=False)
    assert s.ok and s.kind == "render"
    if images == "npy":  # the same items as from PNG bytes
        png = export_dataset(data / "render", tmp_path / "p", ExportConfig(samples_per_shard=4), show_progress=False)
        assert png.ok
        for x, y in zip(ShardStream(tmp_path / "r", shuffle_buffer=0), ShardStream(tmp_path / "p", shuffle_buffer=0)):
            assert all(np.array_equal(x[k], y[k]) for k in ("rgb", "alpha", "mask", "depth", "normal"))
    items = list(ShardStream(tmp_path / "r", split="train", shuffle_buffer=0))
    batched = [it for b in ShardStream(tmp_path / "r", split="train", shuffle_buffer=0, batch_size=3)
               for it in _unbatch(b)]
    assert len(batched) == len(items)
    for x, y in zip(items, batched):  # the same views, batched by the stream
        assert sorted(x) == sorted(y) and all(np.array_equal(x[k], y[k]) if isinstance(x[k], np.ndarray)
                                              else x[k] == y[k] for k in x)
    a = RenderDir(data / "render").asset(items[0]["asset"])
    v = a.view(items[0]["view"])
    assert np.array_equal(items[0]["depth"], a.read_depth(v.files))
    assert np.array_equal(items[0]["mask"], a.read_mask(v.files))
    assert np.array_equal(items[0]["normal"], a.read_normals(v.files))
    assert np.allclose(items[0]["c2w"], v.camera.c2w, atol=1e-6)
    assert sum(len(m.views()) for m in RenderDir(data / "render").complete_assets()) == sum(s.samples.values())


def test_card_states_counts_splits_and_command(data, tmp_path):
    s = export_dataset(data / "pairs", tmp_path / "c", ExportConfig(), show_progress=False,
                       command="gcdata export pairs --out c")
    text = (tmp_path / "c" / "README.md").read_text()
    head = yaml.safe_load(text.split("---")[1])
    assert head["license"] and head["size_categories"] == ["n<1K"]
    n = sum(s.samples.values())
    assert f"| pairs | {n} |" in text and "By asset (`splits.json`" in text and "gcdata export pairs --out c" in text
    assert str(tmp_path) not in text and str(data) not in text  # no machine paths
    # render and simulate wrote theirs: counts, the render settings and lighting, the splits
    for kind, count in (("render", "| views |"), ("pairs", "| pairs |")):
        card = (data / kind / "README.md").read_text()
        head = yaml.safe_load(card.split("---")[1])
        assert head["pretty_name"] and count in card and "## Render settings" in card and "Lighting: sky" in card
        assert "train 1, val 0, test 1" in card and str(data) not in card


def test_a_manifest_naming_a_shard_outside_its_folder_is_refused(data, tmp_path):
    import json

    from gcdata.errors import OutsideRootError
    from gcdata.stream import ShardStream

    s = export_dataset(data / "pairs", tmp_path / "s", ExportConfig(samples_per_shard=4), show_progress=False)
    assert s.ok, s.text()
    (tmp_path / "elsewhere.tar").write_bytes((tmp_path / "s" / s.written[0]).read_bytes())
    doc = json.loads((tmp_path / "s" / "manifest.json").read_text())
    doc["splits"]["train"]["shards"][0]["file"] = "../elsewhere.tar"
    (tmp_path / "s" / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(OutsideRootError, match=r"manifest.json: shard: '\.\./elsewhere.tar' leaves"):
        ShardStream(tmp_path / "s", split="train")


def test_image_encoding_is_checked_and_the_default_keeps_the_shard_identity():
    from gcdata.errors import ConfigError

    with pytest.raises(ConfigError, match="key 'images': npy is for --format webdataset"):
        ExportConfig(format="hf", images="npy")
    with pytest.raises(ConfigError, match="key 'images': must be one of png, npy, got 'jpg'"):
        ExportConfig(images="jpg")
    assert "images" not in ExportConfig().output_settings()  # shards exported before the key: same identity
    assert ExportConfig(images="npy").output_settings()["images"] == "npy"


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "gcdata.cli", *map(str, args)]


def test_bad_input_one_line_each_and_no_half_written_shard(data, tmp_path, capsys):
    import shutil

    # an output that is a file
    (tmp_path / "file").write_text("x")
    assert gcdata_main(["export", str(data / "pairs"), "--out", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(tmp_path / "file") in err[0] and "is a file" in err[0]
    # a splits.json naming assets the folder does not hold
    pairs = tmp_path / "pairs"
    shutil.copytree(data / "pairs", pairs)
    import json

    doc = json.loads((pairs / "splits.json").read_text())
    doc["splits"]["test"].append("no_such_garment")
    (pairs / "splits.json").write_text(json.dumps(doc))
    assert gcdata_main(["export", str(pairs), "--out", str(tmp_path / "s1"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(pairs / "splits.json") in err[0] and "no_such_garment" in err[0]
    assert not (tmp_path / "s1").exists() or not list((tmp_path / "s1").rglob("*.tar"))
    shutil.copy(data / "pairs" / "splits.json", pairs / "splits.json")
    # a damaged image: its shard fails naming the file, the others are written, nothing half-written
    line = json.loads((pairs / "index.jsonl").read_text().splitlines()[0])
    bad = pairs / line["target_rgb"]
    bad.unlink()  # a hard link into the render: replace, do not truncate in place
    bad.write_bytes((data / "pairs" / line["target_rgb"]).read_bytes()[:100])
    assert gcdata_main(["export", str(pairs), "--out", str(tmp_path / "s2"), "--samples-per-shard", "3",
                        "--quiet"]) == 1
    out = capsys.readouterr()
    failed = [l for l in (out.out + out.err).splitlines() if l.startswith("FAILED")]
    assert failed and all(str(bad) in l and "not a readable image" in l for l in failed)
    manifest = json.loads((tmp_path / "s2" / "manifest.json").read_text())
    listed = {r["file"] for sp in manifest["splits"].values() for r in sp["shards"]}
    on_disk = {p.relative_to(tmp_path / "s2").as_posix() for p in (tmp_path / "s2").rglob("*.tar")}
    assert on_disk == listed and listed  # every shard on disk is complete and recorded; the failed one is absent
    assert not [p for p in (tmp_path / "s2").rglob(".*") if p.is_file()]
    # repaired, a re-run writes only the missing shard
    bad.unlink()
    shutil.copy(data / "pairs" / line["target_rgb"], bad)
    assert gcdata_main(["export", str(pairs), "--out", str(tmp_path / "s2"), "--samples-per-shard", "3",
                        "--quiet"]) == 0
    assert "1 shards written" in capsys.readouterr().out


def test_killed_export_resumes_to_the_same_bytes(data, tmp_path):
    """kill -9 once the first shard is recorded and once half of them are (whatever this machine's speed), then
    resume: the same bytes as an uninterrupted export, no temporary file left."""
    import json

    ref = tmp_path / "ref"
    flags = ["--samples-per-shard", "1", "--format", "hf", "--quiet"]
    r = subprocess.run(_cli("export", data / "pairs", "--out", ref, *flags), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    total = len(list(ref.rglob("*.parquet")))
    kills = 0
    for i, at in enumerate((1, total // 2)):
        out = tmp_path / f"k{i}"
        p = subprocess.Popen(_cli("export", data / "pairs", "--out", out, *flags), cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        while p.poll() is None:
            try:
                doc = json.loads((out / "manifest.json").read_text())
                if sum(len(sp["shards"]) for sp in doc["splits"].values()) >= at:
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
                    kills += 1
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.005)
        r = subprocess.run(_cli("export", data / "pairs", "--out", out, *flags), cwd=ROOT, capture_output=True,
                           text=True)
        assert r.returncode == 0, r.stderr
        import re

        written, skipped = map(int, re.search(r"(\d+) shards written, (\d+) already complete", r.stdout).groups())
        assert skipped >= at and written + skipped == total  # the resume kept what was recorded, redid the rest
        a, b = _files(out), _files(ref)
        a.pop("README.md"), b.pop("README.md")  # the card names the output folder in its command
        assert a == b
        assert not [p for p in out.rglob(".*") if p.is_file()]
    assert kills == 2 and total >= 10


def test_render_folder_is_nerfstudio_ready(data):
    """transforms.json names per frame an .npy depth that nerfstudio's loader turns into our depth: it does
    ``np.load(path).astype(float32) * depth_unit_scale_factor`` (default 1e-3; nerfstudio/data/utils/data_utils.py
    get_depth_image_from_path), then a same-size nearest resize (a no-op)."""
    import json

    from gcdata.imageio import read_exr_channel

    for asset in ("tshirt", "skirt"):
        root = data / "render" / asset
        t = json.loads((root / "transforms.json").read_text())
        assert t["depth_unit_scale_factor"] == 1e-3
        for f in t["frames"]:
            assert f["depth_file_path"].endswith(".npy") and (root / f["file_path"]).is_file()
            loaded = np.load(root / f["depth_file_path"]).astype(np.float32) * 1e-3  # nerfstudio's default factor
            ours = read_exr_channel(root / f["depth_file_path"].replace("depth_ns/", "depth/").replace(".npy", ".exr"),
                                    "Z")
            assert loaded.shape == ours.shape == (t["h"], t["w"]) and loaded.dtype == np.float32
            assert np.array_equal(loaded == 0, ours == 0)
            assert np.allclose(loaded, ours, rtol=2.5e-7, atol=0)


NS_VENV = ROOT / "benchmarks" / ".venv-nerfstudio" / "bin" / "python"


@pytest.mark.skipif(not NS_VENV.exists(), reason="no nerfstudio venv (make nerfstudio-venv, which CI runs): checked "
                                                 "against nerfstudio's loading code only")
def test_nerfstudio_itself_loads_a_render_folder(data):
    """nerfstudio's own NerfstudioDataParser and depth loader, in their venv, read a render folder: every frame, the
    poses and intrinsics as written, and the depth equal to the EXR z-depth to float32 precision, 0 on background
    (benchmarks/nerfstudio_check.py)."""
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "nerfstudio_check.py"), str(data / "render" / "tshirt")],
                       capture_output=True, text=True, timeout=600, env={**os.environ, "NS_PY": str(NS_VENV)})
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "-> OK" in r.stdout and "background 0" in r.stdout


def test_source_record_is_relative_with_licence_and_provenance():
    """A source as datasets record it: relative to the input root, the licence its index.json gives, the nearest
    PROVENANCE.md and that file's row for the asset's folder (the card's attribution)."""
    from conftest import ASSETS, require_shared
    from gcdata.card import portable_command, source_record

    require_shared()
    rec = source_record(ASSETS / "garments/female_casualsuit01/female_casualsuit01.obj", ASSETS)
    assert rec["path"] == "garments/female_casualsuit01/female_casualsuit01.obj"
    assert rec["license"] == "CC0-1.0" and rec["provenance"] == "PROVENANCE.md"
    assert "MakeHuman" in rec["attribution"] and str(ASSETS) not in str(rec)
    # given the outfit's own folder, the path is relative to it and nothing above that root is read
    rec = source_record(ASSETS / "garments/female_casualsuit01/female_casualsuit01.obj",
                        ASSETS / "garments/female_casualsuit01")
    assert rec == {"path": "female_casualsuit01.obj"}
    assert portable_command(["/usr/bin/gcdata", "export", "/home/me/pairs", "--out", "s h"]) == \
        "gcdata export pairs --out 's h'"


def test_a_damaged_shard_is_named_by_the_stream(data, tmp_path):
    """A shard damaged after export: a PNG member's data zeroed names the shard, the sample and the member; a shard
    cut short names the shard -- item by item and batched alike."""
    from gcdata.errors import ImageReadError, LayoutError
    from gcdata.stream import ShardStream

    s = export_dataset(data / "pairs", tmp_path / "s", ExportConfig(samples_per_shard=50), show_progress=False)
    assert s.ok, s.text()
    shard = tmp_path / "s" / ShardStream(tmp_path / "s", split="train").shards[0]
    good = shard.read_bytes()
    bad = bytearray(good)
    at = bad.find(b"IDAT") + 8
    bad[at:at + 24] = bytes(24)
    for damaged, err, pattern in ((bytes(bad), ImageReadError, r"train-00000.tar\[[^]]+\]:\S+\.png: not a readable image"),
                                  (good[:len(good) // 2], LayoutError, r"train-00000.tar: not a readable tar shard")):
        shard.write_bytes(damaged)
        for batch_size in (None, 3):
            with pytest.raises(err, match=pattern):
                list(ShardStream(tmp_path / "s", split="train", batch_size=batch_size, shuffle_buffer=0))


def test_a_sample_json_lacking_a_field_is_named(data, tmp_path):
    """A shard written by another tool (or edited) whose sample json lacks a field is one line naming the sample and
    the field, not a KeyError."""
    import io
    import json
    import tarfile

    from gcdata.errors import LayoutError
    from gcdata.stream import ShardStream

    assert export_dataset(data / "pairs", tmp_path / "s", ExportConfig(samples_per_shard=50), show_progress=False).ok
    shard = tmp_path / "s" / ShardStream(tmp_path / "s", split="train").shards[0]
    buf = io.BytesIO()
    with tarfile.open(shard) as src, tarfile.open(fileobj=buf, mode="w") as dst:
        for ti in src.getmembers():
            body = src.extractfile(ti).read()
            if ti.name.endswith(".json"):
                meta = json.loads(body)
                del meta["anchor_rgb"]
                body = json.dumps(meta).encode()
                ti.size = len(body)
            dst.addfile(ti, io.BytesIO(body))
    shard.write_bytes(buf.getvalue())
    for batch_size in (None, 2):
        with pytest.raises(LayoutError, match=r"train-00000.tar\[[^]]+\]: its json lacks anchor_rgb"):
            list(ShardStream(tmp_path / "s", split="train", batch_size=batch_size, shuffle_buffer=0))
