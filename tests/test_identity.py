"""Asset identity: readable distinct ids, randomness from the content (not the id or the batch), no silent skip of a
different asset under an existing id."""
from __future__ import annotations

import json
import random
import shutil
from pathlib import Path


from conftest import ASSETS, require_shared, tree_bytes
from gcdata.identity import assign_ids, readable_id, sanitize

TINY = {"resolution": 32, "spp": 1, "trajectories": ["zigzag", "random"], "random_views": 1}


def test_ids_name_the_garment():
    assert readable_id(Path("/data/jacket/mesh.obj")) == "jacket"
    assert readable_id(Path("/data/shirt.glb")) == "shirt_glb"
    assert readable_id(Path("/data/2b3c/models/model_normalized.obj")) == "2b3c"
    ids = assign_ids([Path("/d/a/9_jacket/mesh.obj"), Path("/d/b/9_jacket/mesh.obj"), Path("/d/c/5_trousers/mesh.obj"),
                      Path("/d/coat/mesh.obj"), Path("/d/coat/model.obj")])
    assert list(ids.values()) == ["a__9_jacket", "b__9_jacket", "5_trousers", "coat__mesh", "coat__model"]
    assert sanitize("Jäcke 1/blau") == "Jäcke_1_blau" and sanitize("..") == "asset"
    assert assign_ids([Path("/d/x/Пальто.obj"), Path("/d/y/Пальто.obj")]) == {
        Path("/d/x/Пальто.obj"): "x__Пальто", Path("/d/y/Пальто.obj"): "y__Пальто"}


def _garment(folder: Path, name: str = "mesh") -> Path:
    """The shared Spot asset copied as FOLDER/NAME.obj (+ its material and texture)."""
    folder.mkdir(parents=True, exist_ok=True)
    src = ASSETS / "objects/spot"
    shutil.copy(src / "spot.mtl", folder / "spot.mtl")
    shutil.copy(src / "spot_texture.png", folder / "spot_texture.png")
    shutil.copy(src / "spot.obj", folder / f"{name}.obj")
    return folder / f"{name}.obj"


def _files(folder: Path) -> dict[str, bytes]:
    """Every file's bytes; meta.json without the fields that say how it was called (timings, the path as given)."""
    return tree_bytes(folder, ("timings", "source.given", "source.path"))  # the path relative to the root given


def test_same_bytes_alone_in_its_folder_and_in_a_shuffled_batch(tmp_path):
    """3_Tshirt/mesh.obj rendered alone, as its parent folder, and in a shuffled batch with other garments: one id
    (the folder's name), the same bytes each time."""
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    root = tmp_path / "garments"
    target = _garment(root / "3_Tshirt")
    _garment(root / "5_trousers")  # same content: the same draws, which is right (randomness follows content)
    shutil.copy(ASSETS / "garments_ply/female_elegantsuit01.ply", root / "dress.ply")
    cfg = load_render_config(None, TINY)
    runs = {"alone": [target], "folder": [root], "batch": random.Random(3).sample([root / "dress.ply", target.parent,
                                                                                  root / "5_trousers"], 3)}
    results = {}
    for name, inputs in runs.items():
        s = render_dataset(inputs, tmp_path / name, cfg, show_progress=False)
        assert s.ok, s.text()
        assert "3_Tshirt" in s.done, s.done
        results[name] = _files(tmp_path / name / "3_Tshirt")
    assert len(results["alone"]) > 10
    assert results["alone"] == results["folder"] == results["batch"]


def test_a_different_asset_under_an_existing_id_is_a_collision(tmp_path, capsys):
    """out/jacket rendered from one garment; another garment also named jacket/mesh.obj is not skipped: it fails,
    named, alone, and the first one's files are kept. An edited source at the same path is rendered again."""
    require_shared()
    from gcdata.cli import main

    a = _garment(tmp_path / "a" / "jacket")
    b = _garment(tmp_path / "b" / "jacket")
    with open(b, "a") as f:
        f.write("# another garment\n")
    other = _garment(tmp_path / "b" / "scarf")
    out = tmp_path / "out"
    flags = ["--resolution", "32", "--spp", "1", "--trajectories", "zigzag", "--quiet"]
    assert main(["render", str(a), str(out), *flags]) == 0
    meta0 = (out / "jacket/meta.json").read_bytes()
    capsys.readouterr()
    assert main(["render", str(b), str(other), str(out), *flags]) == 1
    text = capsys.readouterr().out
    assert "1 rendered" in text and "1 failed" in text and "already holds a different asset" in text, text
    assert (out / "jacket/meta.json").read_bytes() == meta0 and (out / "scarf/meta.json").is_file()
    # the same file edited in place: stale, rendered again (not skipped, not a collision)
    with open(a, "a") as f:
        f.write("# edited\n")
    capsys.readouterr()
    assert main(["render", str(a), str(out), *flags]) == 0
    assert "1 rendered" in capsys.readouterr().out
    # --force replaces the other garment's folder
    assert main(["render", str(b), str(out), *flags, "--force"]) == 0
    from gcdata.identity import AssetSource

    assert json.loads((out / "jacket/meta.json").read_text())["source"]["location_key"] == AssetSource.of(b).location_key


def test_names_that_stay_equal_fail_only_themselves(tmp_path, capsys):
    require_shared()
    from gcdata.cli import main

    _garment(tmp_path / "in" / "a b", "coat")
    _garment(tmp_path / "in" / "a_b", "coat")  # sanitised, both folders read a_b
    _garment(tmp_path / "in" / "hat", "hat")
    rc = main(["render", str(tmp_path / "in"), str(tmp_path / "out"), "--resolution", "32", "--spp", "1",
               "--trajectories", "zigzag", "--quiet"])
    text = capsys.readouterr().out
    assert rc == 1 and "1 rendered" in text and "2 failed" in text and "rename one" in text, text
    assert (tmp_path / "out/hat/meta.json").is_file()
