"""gceval run: the protocol end to end on a small split (the embedded samples at 96 px), every method kind, plug-ins
from outside the package, bad method outputs, resume, and the protocol's ground-truth condition."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from conftest import ASSETS, ROOT, require_shared
from gceval.cli import main

SMALL = ["--resolution", "96", "--spp", "4", "--poisson-depth", "6", "--chamfer-samples", "5000",
         "--albedo-samples", "2", "--random-views", "1", "--quiet"]


def _run(out, *args, capsys=None):
    rc = main(["run", "--out", str(out), *SMALL, *map(str, args)])
    text = capsys.readouterr().out if capsys is not None else ""
    return rc, text


def _summary(out, name):
    return json.loads((out / name / "summary.json").read_text())


ASSETS_EVAL = ["skirt", "tshirt_glb"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """oracle, ours and mirror on two embedded samples (the skirt as OBJ, the T-shirt as GLB) at 96 px."""
    from gcdata.samples import write_samples

    out = tmp_path_factory.mktemp("eval")
    write_samples(out / "split", names=ASSETS_EVAL)
    for method in ("oracle", "ours", "mirror"):
        rc, _ = _run(out, "--method", method, "--assets", out / "split")
        assert rc == 0, method
    return out


def test_default_split_is_the_embedded_samples(tmp_path, capsys):
    """No --assets/--data: the four embedded samples are the test split (what the README's command runs)."""
    rc, text = _run(tmp_path, "--method", "mirror", capsys=capsys)
    assert rc == 0 and "4 evaluated" in text, text
    assert sorted(_summary(tmp_path, "mirror")["assets"]) == ["skirt", "trousers", "tshirt", "tshirt_glb"]


def test_summary_schema_and_ordering(results):
    s = {m: _summary(results, m) for m in ("oracle", "ours", "mirror")}
    for m, doc in s.items():
        assert set(doc["reconstruction"]) == {"lpips", "psnr", "ssim", "chamfer", "fscore"}
        assert set(doc["nvs"]) == {"lpips", "psnr", "ssim", "cvcs"}
        assert doc["protocol"]["name"] == "garmentcrafter-v1" and doc["protocol"]["resolution"] == 96
        assert len(doc["protocol"]["views"]["reconstruction"]) == 12 and len(doc["protocol"]["views"]["nvs"]) == 6
        assert sorted(doc["assets"]) == ASSETS_EVAL and not doc["failed"]
        for a in doc["assets"].values():
            assert len(a["reconstruction"]["per_view"]) == 12 and len(a["nvs"]["per_view"]) == 6
        for aid, h in doc["inputs"]["assets"].items():
            assert len(h["mesh_sha256"]) == 64 and len(h["source_sha256"]) == 64
    assert s["oracle"]["method"]["uses_ground_truth"] and not s["ours"]["method"]["uses_ground_truth"]
    assert s["ours"]["nvs"]["lpips"] is not None and s["ours"]["assets"]["skirt"]["nvs"]["source"] == "synthesized"
    assert s["mirror"]["assets"]["skirt"]["nvs"]["source"] == "rendered reconstruction"
    print({m: (round(d["reconstruction"]["psnr"], 2), round(d["reconstruction"]["chamfer"], 4)) for m, d in s.items()})
    for m in ("ours", "mirror"):
        assert s["oracle"]["reconstruction"]["psnr"] > s[m]["reconstruction"]["psnr"] + 3
        assert s["oracle"]["reconstruction"]["chamfer"] < 0.5 * s[m]["reconstruction"]["chamfer"]
        assert s["oracle"]["nvs"]["psnr"] > s[m]["nvs"]["psnr"]
    # the per-asset files are there and are what was scored
    a = results / "ours" / "skirt"
    for rel in ("points.ply", "mesh.ply", "nvs/eval6_003.png", "renders/eval12_005.png", "method.json", "metrics.json"):
        assert (a / rel).is_file(), rel


def test_rerun_skips_finished_assets(results, capsys):
    before = (results / "mirror" / "summary.json").read_bytes()
    rc, text = _run(results, "--method", "mirror", "--assets", results / "split", capsys=capsys)
    assert rc == 0 and "0 evaluated, 2 already complete" in text, text
    after = json.loads((results / "mirror" / "summary.json").read_text())
    assert after["reconstruction"] == json.loads(before)["reconstruction"]


def test_precomputed_round_trip(results):
    """The oracle's saved outputs read back through `precomputed` give the same numbers."""
    rc, _ = _run(results, "--method", "precomputed", "--pred", results / "oracle", "--assets", results / "split")
    assert rc == 0
    a, b = _summary(results, "oracle"), _summary(results, "precomputed-oracle")
    assert a["reconstruction"] == b["reconstruction"] and a["nvs"] == b["nvs"]
    for aid in a["assets"]:
        assert a["assets"][aid]["reconstruction"]["per_view"] == b["assets"][aid]["reconstruction"]["per_view"]
        assert b["assets"][aid]["nvs"]["source"] == "synthesized"


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
def test_plugins_from_outside_the_package(results, monkeypatch):
    """A method and a completer defined in a test module, and the documented example completer, named on the
    command line, run through the whole protocol."""
    monkeypatch.syspath_prepend(str(ROOT))
    split = ["--assets", results / "split"]
    rc, _ = _run(results, "--method", "plugin_parts:Ellipsoid", *split)
    assert rc == 0
    s = _summary(results, "Ellipsoid")
    assert s["method"]["origin"] == "spec" and len(s["assets"]) == 2
    rc, _ = _run(results, "--method", "ours", "--depth-completer", "plugin_parts:FlatDepth",
                 "--image-completer", "examples.plugin_completer:NearestColourCompleter", *split)
    assert rc == 0
    s = _summary(results, "ours-image-NearestColourCompleter-depth-FlatDepth")
    assert s["method"]["describe"]["completers"]["depth_completer"] == "plugin_parts:FlatDepth"
    assert s["reconstruction"]["psnr"] > 8 and len(s["assets"]) == 2


def test_a_plugin_method_declares_options_of_its_own(results, capsys):
    """A method's own options (its Options dataclass): listed by `--method NAME --help`, set by --method-option,
    validated against the dataclass (the bad key or value named), given to the method, recorded in summary.json and
    part of the results' fingerprint (another value re-evaluates); a method that declares none refuses them."""
    split = ["--assets", results / "split", "--name", "scaled"]
    with pytest.raises(SystemExit):
        main(["run", "--method", "plugin_parts:ScaledEllipsoid", "--help"])
    text = capsys.readouterr().out
    assert "options of method 'plugin_parts:ScaledEllipsoid'" in text and "half_height (default 0.5)" in text
    assert "colour (default 'mean')" in text
    for bad, says in ((["half_height=2"], "key 'half_height': must be > 0 and <= 1, got 2.0"), (["size=3"], "size"),
                      (["colour"], "entries are KEY=VALUE")):
        rc, _ = _run(results, "--method", "plugin_parts:ScaledEllipsoid", "--method-option", *bad, *split)
        assert rc == 2 and says in capsys.readouterr().err, bad
    rc, _ = _run(results, "--method", "mirror", "--method-option", "half_height=0.3", *split)
    assert rc == 2 and "declares no options of its own" in capsys.readouterr().err
    rc, _ = _run(results, "--method", "plugin_parts:ScaledEllipsoid", "--method-option", "half_height=0.3",
                 "colour=white", *split)
    assert rc == 0
    s = _summary(results, "scaled")
    assert s["method"]["method_options"] == {"half_height": 0.3, "colour": "white"}
    from gcdata.exchange import load_point_cloud

    pts = load_point_cloud(results / "scaled" / "skirt" / "points.ply")
    assert np.ptp(pts[:, 1]) == pytest.approx(0.6, abs=1e-3)  # the option reached the method
    fp = json.loads((results / "scaled" / "skirt" / "metrics.json").read_text())["settings_fingerprint"]
    rc, _ = _run(results, "--method", "plugin_parts:ScaledEllipsoid", "--method-option", "half_height=0.4", *split)
    assert rc == 0
    again = json.loads((results / "scaled" / "skirt" / "metrics.json").read_text())
    assert again["settings_fingerprint"] != fp and _summary(results, "scaled")["method"]["method_options"] == {
        "half_height": 0.4, "colour": "mean"}


@pytest.mark.parametrize("method, reason", [
    ("EmptyCloud", "the point cloud is empty"), ("NaNPoints", "NaN"), ("WrongImageSize", "novel view 0 has shape"),
    ("Raises", "raised RuntimeError: model weights missing"), ("Hangs", "ran longer than 2 s")])
def test_bad_method_outputs_fail_their_asset(results, method, reason, capsys):
    rc, text = _run(results, "--method", f"plugin_parts:{method}", "--method-timeout-s", "2", "--assets",
                    results / "split", capsys=capsys)
    assert rc == 1 and "2 failed" in text and reason in text, text
    s = _summary(results, method)
    assert len(s["failed"]) == 2 and all(reason in r for r in s["failed"].values())


def test_unknown_method_and_mismatched_data_are_refused(results, tmp_path, capsys):
    assert main(["run", "--method", "no_such", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown method 'no_such'" in err and "ours" in err and "mirror" in err
    assert main(["run", "--method", "mirror", "--data", str(results / "ground_truth"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "resolution: rendered 96, protocol 512" in err and "spp: rendered 4, protocol 24" in err, err
    assert main(["methods"]) == 0
    listed = capsys.readouterr().out
    assert all(n in listed for n in ("ours", "oracle", "mirror", "precomputed", "classical"))
    # a render cast through the box (gcdata render's default) at the protocol's other settings: named, with the flag
    box = tmp_path / "box"
    shutil.copytree(results / "ground_truth", box)
    meta_path = box / "skirt" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["settings"]["rays_in_box"] = True
    meta_path.write_text(json.dumps(meta))
    assert main(["run", "--method", "mirror", "--data", str(box), "--out", str(tmp_path / "o"), *SMALL]) == 2
    err = capsys.readouterr().err
    assert "skirt" in err and "rays_in_box: rendered True, protocol False" in err and "--no-rays-in-box" in err, err


def test_protocol_ground_truth_is_clean_enough():
    """Under the protocol (512 px, 24 spp multijitter) two renders with different seeds agree to PSNR >= 40 dB (43-47
    measured), so the ground truth's own noise does not cap any method below that."""
    require_shared()
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.layout.render import encode_rgba
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant
    from gceval.config import ProtocolConfig
    from gceval.evaluate import composite
    from gceval.metrics import psnr

    choose_variant()
    p = ProtocolConfig()
    for rel in ("garments/male_elegantsuit01/male_elegantsuit01.obj", "garments/female_casualsuit01/female_casualsuit01.obj"):
        a = load_asset(ASSETS / rel)
        m, _ = normalization_matrix(a)
        r = SceneRenderer(a.transformed(m), RenderSettings(spp=p.spp, sampler=p.sampler))
        cam = orbit_camera(Intrinsics.from_fov(p.fov_deg, p.resolution), 30.0, 20.0, p.camera_distance)
        img = [composite(encode_rgba(r.render_rgba(cam, seed)) / 255.0, "white") for seed in (1, 2)]
        value = psnr(*img)
        print(rel, f"two seeds at {p.spp} spp ({p.sampler}): PSNR {value:.2f} dB")
        assert value >= 40.0


@pytest.mark.slow  # make test-slow (CI): keeps make test under 10 minutes
def test_entry_point_method_and_ablation_options(results, tmp_path, monkeypatch, capsys):
    """A package that declares a method in the `gceval.methods` entry-point group is listed and runs by its name;
    `ours --trajectory circular --step-deg 90` runs the ablation and says so in its name and summary."""
    dist = tmp_path / "site" / "gceval_plugin_demo-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: gceval-plugin-demo\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[gceval.methods]\nellipsoid = plugin_parts:Ellipsoid\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    assert main(["methods"]) == 0
    assert "ellipsoid" in capsys.readouterr().out
    rc, _ = _run(results, "--method", "ellipsoid", "--assets", results / "split", capsys=capsys)
    assert rc == 0 and _summary(results, "ellipsoid")["method"]["origin"].startswith("entry point")
    rc, _ = _run(results, "--method", "ours", "--trajectory", "circular", "--step-deg", "90", "--assets",
                 results / "split", capsys=capsys)
    assert rc == 0
    d = _summary(results, "ours-circular-step90")["method"]["describe"]
    assert d["trajectory"] == "circular" and d["step_deg"] == 90


def test_workers_give_the_same_numbers(results, capsys):
    """`--workers 2` scores the assets in worker processes: the same summary values as in one process."""
    rc, text = _run(results, "--method", "mirror", "--assets", results / "split", "--workers", "2", "--name",
                    "mirror-w2", capsys=capsys)
    assert rc == 0, text
    a, b = _summary(results, "mirror"), _summary(results, "mirror-w2")
    assert a["reconstruction"] == b["reconstruction"] and a["nvs"] == b["nvs"]


def test_test_split_is_the_default_asset_set(results, tmp_path, capsys):
    """A protocol render with a splits.json: `gceval run --data` evaluates its test assets only (recorded in the
    summary); `--split none` evaluates all; a test asset that is missing fails by name."""
    from gcdata.cli import main as gcdata_main

    gt = tmp_path / "gt"
    shutil.copytree(results / "ground_truth", gt)
    assert gcdata_main(["split", str(gt), "--test", "0.5", "--val", "0", "--seed", "1"]) == 0
    test = json.loads((gt / "splits.json").read_text())["splits"]["test"]
    assert len(test) == 1
    rc, _ = _run(tmp_path / "r", "--method", "mirror", "--data", gt)
    s = _summary(tmp_path / "r", "mirror")
    assert rc == 0 and sorted(s["assets"]) == test and s["inputs"]["split"]["split"] == "test"
    assert len(s["inputs"]["split"]["sha256"]) == 64
    rc, _ = _run(tmp_path / "r", "--method", "mirror", "--data", gt, "--split", "none", "--name", "all")
    assert rc == 0 and sorted(_summary(tmp_path / "r", "all")["assets"]) == ASSETS_EVAL
    doc = json.loads((gt / "splits.json").read_text())
    doc["splits"]["test"].append("not_rendered")
    (gt / "splits.json").write_text(json.dumps(doc))
    rc, text = _run(tmp_path / "r", "--method", "mirror", "--data", gt, "--name", "missing", capsys=capsys)
    assert rc == 1 and "not_rendered" in text and "in the test split" in text, text


def test_protocol_ground_truth_lighting_and_rays_are_pinned():
    """The protocol's ground truth is lit by the uniform environment and cast with whole-frame RGB rays, whatever the
    training renders' defaults (the sky, rays through the box): a render lit by the sky (or at random) or cast
    through the box is named as a mismatch; one from before lighting or the box was recorded counts as uniform and
    whole-frame."""
    from gceval.config import EvalConfig
    from gceval.run import protocol_mismatches

    cfg = EvalConfig()
    want = cfg.protocol.render_settings()
    assert want["lighting"] == "uniform" and want["random_lighting"] is False
    from gcdata.render import RenderConfig

    base = {**RenderConfig().output_settings(), **want}
    assert protocol_mismatches({"settings": base}, cfg) == []
    sky = protocol_mismatches({"settings": {**base, "lighting": "sky"}}, cfg)
    assert sky == ["lighting: rendered 'sky', protocol 'uniform'"], sky
    assert protocol_mismatches({"settings": {**base, "random_lighting": True}}, cfg) == \
        ["random_lighting: rendered True, protocol False"]
    assert RenderConfig().rays_in_box and want["rays_in_box"] is False
    assert protocol_mismatches({"settings": {**base, "rays_in_box": True}}, cfg) == \
        ["rays_in_box: rendered True, protocol False"]
    old = {k: v for k, v in base.items() if k not in ("lighting", "random_lighting", "rays_in_box")}
    assert protocol_mismatches({"settings": old}, cfg) == []


def test_sheet_blocks_made_by_the_workers_equal_the_drivers(results, tmp_path):
    """Each asset's block of the contact sheet is made in its worker beside the scoring (ASSET/sheet.png); the run's
    sheet stacks them, and one made by the driver instead (the blocks removed) is the same image."""
    import numpy as np

    from gcdata.imageio import read_png
    from gceval.sheet import contact_sheet

    run = results / "ours"
    for aid in ASSETS_EVAL:
        assert (run / aid / "sheet.png").is_file(), aid
    copy = tmp_path / "ours"
    shutil.copytree(run, copy)
    for aid in ASSETS_EVAL:
        (copy / aid / "sheet.png").unlink()
    rebuilt = contact_sheet(copy, results / "ground_truth", tmp_path / "rebuilt.png")
    assert np.array_equal(read_png(rebuilt), read_png(run / "sheet.png"))
