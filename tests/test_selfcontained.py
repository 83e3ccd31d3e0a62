"""Datasets carry what later stages need: a render folder moved away from its source (and from the directory render
ran in) simulates to the same report; a pairs folder copied alone is complete."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ASSETS, ROOT, require_shared


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "gcdata.cli", *map(str, args)], cwd=cwd, capture_output=True, text=True)


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
def test_render_folder_moved_and_simulated_elsewhere(tmp_path):
    require_shared()
    src = tmp_path / "assets" / "female_sportsuit01"
    shutil.copytree(ASSETS / "garments/female_sportsuit01", src)
    flags = ["--resolution", "96", "--spp", "2", "--quiet"]
    r = _cli("render", "assets", "render", *flags, cwd=tmp_path)  # relative paths, as a user types them
    assert r.returncode == 0, r.stdout + r.stderr
    meta = json.loads((tmp_path / "render/female_sportsuit01/meta.json").read_text())
    # relative to the input root given, no machine path (the card names no folder of this machine either)
    assert meta["source"]["path"] == "female_sportsuit01/female_sportsuit01.obj"
    assert str(tmp_path) not in json.dumps(meta) and "absolute" not in meta["source"]
    assert str(tmp_path) not in (tmp_path / "render/README.md").read_text()
    assert str(tmp_path) not in (tmp_path / "render/index.json").read_text()
    assert len(meta["source"]["sha256"]) == 64 and (tmp_path / "render/female_sportsuit01/mesh.glb").is_file()
    # reference: simulate from the checkout
    r = _cli("simulate", tmp_path / "render", tmp_path / "pairs_here", "--report-samples", "5000", "--quiet", cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    # gceval chamfer in one frame: the pairs cloud against the render folder (its normalised mesh.glb) agrees with
    # the simulator's report; against the source file (file frame) it is refused, not silently 100x off
    cloud = tmp_path / "pairs_here/female_sportsuit01/pointcloud.ply"
    g = subprocess.run([sys.executable, "-m", "gceval.cli", "chamfer", cloud, tmp_path / "render/female_sportsuit01",
                        "--samples", "5000", "--json"], capture_output=True, text=True)
    assert g.returncode == 0, g.stderr
    report = json.loads((tmp_path / "pairs_here/female_sportsuit01/meta.json").read_text())["cloud_report"]
    assert json.loads(g.stdout)["pred_to_gt"] == pytest.approx(report["pred_to_gt"], rel=1e-4)
    g = subprocess.run([sys.executable, "-m", "gceval.cli", "chamfer", cloud, src / "female_sportsuit01.obj"],
                       capture_output=True, text=True)
    print("file-frame GT:", g.stderr.strip())
    assert g.returncode != 0 and "female_sportsuit01.obj" in g.stderr and "frame" in g.stderr
    assert len(g.stderr.strip().splitlines()) == 1
    # move the render away, remove the source asset, simulate from an unrelated directory
    shutil.move(tmp_path / "render", tmp_path / "moved" / "render")
    shutil.rmtree(tmp_path / "assets")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = _cli("simulate", "../moved/render", "pairs", "--report-samples", "5000", "--quiet", cwd=elsewhere)
    assert r.returncode == 0 and "WARNING" not in r.stdout, r.stdout + r.stderr
    here = json.loads((tmp_path / "pairs_here/female_sportsuit01/meta.json").read_text())
    there = json.loads((elsewhere / "pairs/female_sportsuit01/meta.json").read_text())
    assert "error" not in there["cloud_report"] and there["cloud_report"]["chamfer"] < 0.01
    assert here == there  # the same report, the same statistics, byte for byte after parsing
    assert (tmp_path / "pairs_here/female_sportsuit01/meta.json").read_bytes() == \
        (elsewhere / "pairs/female_sportsuit01/meta.json").read_bytes()


def test_pairs_folder_copied_alone_is_complete(tmp_path):
    require_shared()
    from gcdata.dataset import PairDataset
    from gcdata.render import load_render_config, render_dataset
    from gcdata.simulate import load_simulate_config, simulate_dataset

    render_dataset([ASSETS / "objects"], tmp_path / "render", load_render_config(None, {"resolution": 64, "spp": 2}),
                   show_progress=False)
    simulate_dataset(tmp_path / "render", tmp_path / "pairs", load_simulate_config(None, {"report_samples": 0}),
                     show_progress=False)
    before = PairDataset(tmp_path / "pairs")[3]
    shutil.copytree(tmp_path / "pairs", tmp_path / "training_machine" / "pairs")
    shutil.rmtree(tmp_path / "render")
    shutil.rmtree(tmp_path / "pairs")
    root = tmp_path / "training_machine" / "pairs"
    ds = PairDataset(root)
    assert len(ds) == 9
    for line in ds.lines:  # every path a pair names is inside the pairs folder
        for k, v in line.items():
            if isinstance(v, str) and v.endswith((".png", ".exr", ".json")):
                assert (root / v).resolve().is_relative_to(root.resolve()) and (root / v).is_file(), (k, v)
    items = [ds[i] for i in range(len(ds))]
    for k, v in before.items():
        if isinstance(v, np.ndarray):
            assert np.array_equal(items[3][k], v), k
    assert items[0]["target_rgb"].shape == (64, 64, 3) and items[0]["anchor_rgb"].std() > 0
