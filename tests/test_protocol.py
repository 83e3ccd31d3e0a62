"""The evaluation protocol as one object (gceval.protocol): a protocol file with its own views runs end to end --
ground truth, every method kind, precomputed, the summary, the contact sheet and the leaderboard carry exactly its
views, with no code change -- bad protocol files are named by file and key, and the default protocol's resume
fingerprint is what it was before protocols could be chosen."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT
from gceval.cli import main

QUICK = ROOT / "examples" / "protocol_quick.yaml"
SMALL = ["--resolution", "64", "--spp", "2", "--poisson-depth", "6", "--chamfer-samples", "3000",
         "--albedo-samples", "1", "--random-views", "0", "--quiet"]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """oracle, mirror and precomputed-of-oracle on the skirt under examples/protocol_quick.yaml at 64 px."""
    from gcdata.samples import write_samples

    out = tmp_path_factory.mktemp("protocol")
    write_samples(out / "split", names=["skirt"])
    for args in (["--method", "oracle"], ["--method", "mirror"],
                 ["--method", "precomputed", "--pred", out / "oracle"]):
        rc = main(["run", "--out", str(out), "--assets", str(out / "split"), "--protocol", str(QUICK), *SMALL,
                   *map(str, args)])
        assert rc == 0, args
    return out


@pytest.mark.slow  # the end-to-end protocol runs (~50 s): make test-slow, run by CI
def test_a_protocol_file_runs_end_to_end_with_its_own_views(quick):
    recon = [("recon4_000", 0, 10), ("recon4_001", 90, 10), ("recon4_002", 180, 10), ("recon4_003", 270, 10)]
    nvs = [("nvs3_000", 45, 20), ("nvs3_001", 165, 20), ("nvs3_002", 285, 20)]
    gt = quick / "ground_truth-quick-4x3"  # its own ground truth, beside the default protocol's
    cams = json.loads((gt / "skirt" / "cameras.json").read_text())
    rendered = sorted((v["name"], v["azimuth_deg"], v["elevation_deg"]) for v in cams["views"])
    assert rendered == sorted(recon + nvs)
    for name in ("oracle", "mirror", "precomputed-oracle"):
        s = json.loads((quick / name / "summary.json").read_text())
        p = s["protocol"]
        assert p["name"] == "quick-4x3" and p["file"]["file"] == str(QUICK.resolve())
        assert p["views"]["input_view"] == "recon4_000"
        assert [(v["name"], v["azimuth_deg"], v["elevation_deg"]) for v in p["views"]["reconstruction"]] == recon
        assert [(v["name"], v["azimuth_deg"], v["elevation_deg"]) for v in p["views"]["nvs"]] == nvs
        a = s["assets"]["skirt"]
        assert sorted(a["reconstruction"]["per_view"]) == [r[0] for r in recon]
        assert sorted(a["nvs"]["per_view"]) == [n[0] for n in nvs]
        assert (quick / name / "sheet.png").is_file()
    o = json.loads((quick / "oracle" / "summary.json").read_text())
    m = json.loads((quick / "mirror" / "summary.json").read_text())
    assert o["reconstruction"]["psnr"] > m["reconstruction"]["psnr"] + 3  # the oracle is the oracle here too
    # precomputed reads the protocol's own novel-view names (nvs/nvs3_NNN.png) and scores as the oracle did
    assert (quick / "oracle" / "skirt" / "nvs" / "nvs3_001.png").is_file()
    pre = json.loads((quick / "precomputed-oracle" / "summary.json").read_text())
    assert pre["reconstruction"] == o["reconstruction"] and pre["nvs"] == o["nvs"]
    assert pre["assets"]["skirt"]["nvs"]["source"] == "synthesized"


@pytest.mark.slow  # the end-to-end protocol runs (~50 s): make test-slow, run by CI
def test_the_leaderboard_carries_the_protocols_views(quick, tmp_path):
    rc = main(["leaderboard", str(quick), "--out", str(tmp_path / "rep"), "--bootstrap", "200"])
    assert rc == 0
    board = json.loads((tmp_path / "rep" / "leaderboard.json").read_text())
    assert board["protocol"]["name"] == "quick-4x3"
    assert [v["name"] for v in board["protocol"]["views"]["nvs"]] == ["nvs3_000", "nvs3_001", "nvs3_002"]
    assert board["tables"]["reconstruction"]["title"].startswith("Reconstruction (4 views")
    assert board["tables"]["nvs"]["title"] == "Novel-view synthesis (3 views)"
    assert (tmp_path / "rep" / "figures" / "compare_skirt.png").is_file()  # at the protocol's novel views
    rc = main(["leaderboard", str(quick), "--out", str(tmp_path / "rep2"), "--views", "eval6_001"])
    assert rc == 2  # a view the protocol does not have is named


@pytest.mark.parametrize("body, reason", [
    ("nvs: {trajectory: recon4, angles: [[0, 0]]}\nreconstruction: {trajectory: recon4, angles: [[0, 0]]}\n"
     "input_view: recon4_000", "two different names"),
    ("input_view: front_000", "key 'input_view': 'front_000' is not one of the protocol's views"),
    ("reconstruction: {trajectory: zigzag, angles: [[0, 0]]}\ninput_view: zigzag_000", "built-in trajectory"),
    ("nvs: {trajectory: n, angles: [[0, 95]]}", "key 'nvs.angles'"),
    ("views: [1, 2]", "views"),
    ("name: garmentcrafter-v1\nnvs: {trajectory: n3, angles: [[0, 20]]}", "registered protocol with other views"),
    ("name: x\nreconstruction: {trajectory: eval12, angles: [[0, 0]], metrics: [cvcs]}",
     "key 'reconstruction.metrics': 'cvcs' is not a metric of the reconstruction table"),
    ("name: x\nnvs: {trajectory: eval6, angles: [[0, 20]], metrics: []}", "key 'nvs.metrics': at least one metric"),
])
def test_bad_protocol_files_are_named(tmp_path, capsys, body, reason):
    p = tmp_path / "bad.yaml"
    p.write_text(body)
    rc = main(["run", "--protocol", str(p), "--out", str(tmp_path / "out"), "--method", "mirror", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and reason in err and str(p) in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_unknown_protocol_and_protocols_command(tmp_path, capsys):
    assert main(["run", "--protocol", "nope", "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "unknown protocol 'nope'; registered: garmentcrafter-v1" in capsys.readouterr().err
    assert main(["protocols"]) == 0
    assert "garmentcrafter-v1" in capsys.readouterr().out
    assert main(["protocols", str(QUICK)]) == 0
    import yaml

    doc = yaml.safe_load(capsys.readouterr().out)
    assert doc["name"] == "quick-4x3" and doc["nvs"]["angles"] == [[45.0, 20.0], [165.0, 20.0], [285.0, 20.0]]


def test_default_protocol_fingerprint_is_unchanged():
    """What the default protocol puts into a run's resume fingerprint is the keys it had before protocols were
    objects (so earlier results resume), and its view tables are GarmentCrafter's."""
    from gceval.config import ProtocolConfig
    from gceval.protocol import PROTOCOLS
    from gceval.run import LEGACY_VIEW_TABLES

    d = ProtocolConfig().settings()
    assert set(d) == {"resolution", "spp", "sampler", "fov_deg", "camera_distance", "background", "albedo_samples",
                      "chamfer_samples", "fscore_threshold"}
    tables = PROTOCOLS["garmentcrafter-v1"].view_tables()
    assert {k: [list(a) for a in v] for k, v in tables.items()} == \
        {k: [list(a) for a in v] for k, v in LEGACY_VIEW_TABLES.items()}
    assert ProtocolConfig(name=str(QUICK)).settings()["protocol"]["name"] == "quick-4x3"


@pytest.mark.slow  # the end-to-end protocol runs (~50 s): make test-slow, run by CI
def test_a_metric_added_to_the_table_reevaluates_finished_assets(quick, monkeypatch):
    """The metric set is part of a result's fingerprint: with one more metric in the table, a finished asset (whose
    scores lack it) is no longer complete for the run; with the table as it was, it is again. (Checked on the
    driver's task: the scoring itself runs in an isolated worker process, which a patched table does not reach.)"""
    from gcdata.engine import Job
    from gceval.config import load_eval_config
    from gceval.metrics import table
    from gceval.results import RunDir
    from gceval.run import EvalTask

    cfg = load_eval_config(None, {"protocol": {"name": str(QUICK), "resolution": 64, "spp": 2,
                                               "chamfer_samples": 3000, "albedo_samples": 1},
                                  "options": {"poisson_depth": 6, "random_views": 0}, "method": "mirror"})
    task = EvalTask(cfg, quick / "ground_truth-quick-4x3", RunDir(quick / "mirror"))
    job = Job("skirt", "skirt")
    assert task.completed(job) is not None  # the fixture's finished asset, under the same settings
    extra = table.MetricSpec("novelty", "Novelty", +1, 2, ("nvs",), "consistency", "tests:none", "a test's metric")
    original = table.METRICS
    monkeypatch.setattr(table, "METRICS", (*original, extra))
    assert "novelty" in cfg.method_settings()["metrics"]["nvs"]
    assert task.completed(job) is None
    monkeypatch.setattr(table, "METRICS", original)
    assert task.completed(job) is not None


@pytest.mark.slow  # uses the protocol runs above
def test_a_protocol_chooses_the_metrics_of_its_tables(quick, tmp_path):
    """A protocol file's tables name their metrics: the scorer computes those only (no Chamfer, no CVCS here), and
    the summary, the progress line's values and the report carry exactly them."""
    gt = quick / "ground_truth-quick-4x3"
    chosen = tmp_path / "chosen.yaml"
    chosen.write_text(QUICK.read_text().replace("name: quick-4x3", "name: quick-chosen")
                      .replace("[270, 10]]\n", "[270, 10]]\n  metrics: [psnr, fscore]\n")
                      + "  metrics: [lpips]\n")
    assert main(["run", "--data", str(gt), "--protocol", str(chosen), "--out", str(tmp_path), "--method", "mirror",
                 *SMALL]) == 0
    s = json.loads((tmp_path / "mirror" / "summary.json").read_text())
    assert s["protocol"]["metrics"] == {"reconstruction": ["psnr", "fscore"], "nvs": ["lpips"]}
    from gceval.metrics.table import METRICS

    every = {m.key for m in METRICS}
    a = s["assets"]["skirt"]
    assert every & set(a["reconstruction"]) == {"psnr", "fscore"} and every & set(a["nvs"]) == {"lpips"}
    assert every & set(s["reconstruction"]) == {"psnr", "fscore"} and every & set(s["nvs"]) == {"lpips"}
    assert {k for v in a["reconstruction"]["per_view"].values() for k in v} == {"psnr"}
    assert {k for v in a["nvs"]["per_view"].values() for k in v} == {"lpips"}
    assert (tmp_path / "mirror" / "sheet.png").is_file() and (tmp_path / "mirror" / "skirt" / "sheet.png").is_file()
    m = json.loads((tmp_path / "mirror" / "skirt" / "metrics.json").read_text())
    assert "cvcs" not in m["nvs"] and "chamfer" not in m["reconstruction"] and "fscore" in m["reconstruction"]
    before = json.loads((quick / "mirror" / "skirt" / "metrics.json").read_text())
    assert m["reconstruction"]["fscore"] == before["reconstruction"]["fscore"]  # the same outputs, the same scores
    assert m["nvs"]["lpips"] == before["nvs"]["lpips"]
    assert main(["leaderboard", str(tmp_path / "mirror"), "--out", str(tmp_path / "rep")]) == 0
    board = json.loads((tmp_path / "rep" / "leaderboard.json").read_text())
    assert [x["key"] for x in board["tables"]["reconstruction"]["metrics"]] == ["psnr", "fscore"]
    assert [x["key"] for x in board["tables"]["nvs"]["metrics"]] == ["lpips"]


def mean_absolute_error(a, b, mask=None) -> float:
    """A test's image metric (an outside function named by its spec, as a user's would be)."""
    return float(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64)).mean())


@pytest.mark.slow  # uses the protocol runs above
@pytest.mark.parametrize("name", ["mirror", "oracle"])  # renders of its mesh; novel views it synthesized
def test_a_metric_added_to_the_table_is_scored_from_the_saved_outputs(quick, tmp_path, monkeypatch, name):
    """One more image metric in the table: a re-run scores it on a finished asset from its saved outputs -- the
    method is not run again (here it would raise) -- with every other value as it was, and the new one computed from
    the files scored (the mesh's renders, or the views the method synthesized) against the ground truth."""
    import shutil

    from gcdata.engine import Job
    from gcdata.imageio import composite_over, read_png
    from gcdata.layout.render import AssetDir
    from gceval.config import load_eval_config
    from gceval.methods import METHODS
    from gceval.metrics import table
    from gceval.results import RunDir
    from gceval.run import EvalTask

    run = tmp_path / name
    gt_root = quick / "ground_truth-quick-4x3"
    shutil.copytree(quick / name, run)
    cfg = load_eval_config(None, {"protocol": {"name": str(QUICK), "resolution": 64, "spp": 2,
                                               "chamfer_samples": 3000, "albedo_samples": 1},
                                  "options": {"poisson_depth": 6, "random_views": 0}, "method": name})
    task = EvalTask(cfg, gt_root, RunDir(run))
    job = Job("skirt", "skirt")
    before = json.loads((run / "skirt" / "metrics.json").read_text())
    method_json = (run / "skirt" / "method.json").read_bytes()
    extra = table.MetricSpec("mae", "MAE", -1, 4, ("reconstruction", "nvs"), "image",
                             f"{__name__}:mean_absolute_error", "a test's metric")
    monkeypatch.setattr(table, "METRICS", (*table.METRICS, extra))
    assert task.completed(job) is None  # scored without it: not complete

    def refuse(*a, **k):
        raise AssertionError("the method ran again")

    cls = type(METHODS.build(name, cfg.options))
    monkeypatch.setattr(cls, "reconstruct", refuse)
    after = task.execute(job, lambda n: None)
    assert task.completed(job) is not None
    assert after["rescored"]["from_settings_fingerprint"] == before["settings_fingerprint"]
    assert after["timings"]["method_s"] == before["timings"]["method_s"]
    assert (run / "skirt" / "method.json").read_bytes() == method_json
    gt = AssetDir(gt_root / "skirt")
    views = {v.name: v for v in gt.views()}
    synthesized = json.loads(method_json)["synthesizes"]
    assert synthesized == (name == "oracle")
    for t in ("reconstruction", "nvs"):
        for view, old in before[t]["per_view"].items():
            new = after[t]["per_view"][view]
            assert {k: v for k, v in new.items() if k != "mae"} == old, (t, view)
            pred = run / "skirt" / ("nvs" if t == "nvs" and synthesized else "renders") / f"{view}.png"
            want = mean_absolute_error(composite_over(read_png(pred) / 255.0, "white"),
                                       composite_over(gt.read_rgba8(views[view].files) / 255.0, "white"))
            assert new["mae"] == pytest.approx(want, abs=1e-12), (t, view)
        assert after[t]["mae"] == pytest.approx(np.mean([v["mae"] for v in after[t]["per_view"].values()]))
    for k in ("chamfer", "fscore", "psnr", "lpips", "ssim"):
        assert after["reconstruction"][k] == before["reconstruction"][k]


@pytest.mark.slow  # the end-to-end protocol runs (~50 s): make test-slow, run by CI
def test_a_render_of_other_views_is_refused_as_data(quick, tmp_path, capsys):
    """--data made under one protocol is refused under another, the mismatch named: the default protocol needs its
    eval12 and eval6 views, and a protocol file whose table has other angles is told so."""
    gt = quick / "ground_truth-quick-4x3"
    cond = ["--resolution", "64", "--spp", "2", "--quiet"]
    assert main(["run", "--data", str(gt), "--out", str(tmp_path / "a"), "--method", "mirror", *cond]) == 2
    err = capsys.readouterr().err
    assert "protocol needs eval12 and eval6" in err and "meta.json" in err, err
    moved = tmp_path / "moved.yaml"
    moved.write_text(QUICK.read_text().replace("[[45, 20], [165, 20], [285, 20]]", "[[50, 20], [165, 20], [285, 20]]")
                     .replace("name: quick-4x3", "name: quick-moved"))
    assert main(["run", "--data", str(gt), "--protocol", str(moved), "--out", str(tmp_path / "b"), "--method",
                 "mirror", *cond]) == 2
    assert "view_tables.nvs3: rendered at other angles than the protocol's" in capsys.readouterr().err
