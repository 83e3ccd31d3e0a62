"""gceval leaderboard: the aggregation (confidence intervals, common subsets, ties, paired tests) and the reports."""
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from gceval.leaderboard import Run, build_table, bootstrap_ci, paired_test


def _run(name, values: dict, upper_bound=False, table="reconstruction", method=None, **options):
    """A run holding the given per-asset values of every metric of ``table`` (PSNR-like numbers); ``method`` and
    ``options`` (over the defaults) are recorded as `gceval run` records them."""
    from gcdata.config import to_dict
    from gceval.config import MethodOptions
    from gceval.leaderboard import TABLES

    summary = {"method": {"name": name, "uses_ground_truth": upper_bound, "method": method or name,
                          "options": {**to_dict(MethodOptions()), **options}},
               "assets": {a: {"status": "complete"} for a in values}}
    r = Run(name, None, summary)
    r.values = {t: {k: (dict(values) if t == table else {}) for k, *_ in TABLES[t]} for t in TABLES}
    return r


def test_confidence_interval_contains_the_mean_and_narrows_with_more_assets():
    rng = np.random.default_rng(1)
    widths = []
    for n in (8, 64):
        v = rng.normal(20.0, 2.0, n)
        lo, hi = bootstrap_ci(v, np.random.default_rng(0))
        assert lo < v.mean() < hi
        widths.append(hi - lo)
    assert widths[1] < 0.6 * widths[0], widths
    assert bootstrap_ci([3.0], np.random.default_rng(0)) == (3.0, 3.0)


def test_a_run_on_fewer_assets_is_flagged_and_ranking_uses_the_common_subset():
    a = _run("a", {f"g{i}": 20.0 + i for i in range(10)})
    b = _run("b", {f"g{i}": 21.0 + i for i in range(6)})
    t = build_table([a, b], "reconstruction", np.random.default_rng(0))
    assert t["common_assets"] == [f"g{i}" for i in range(6)]
    by = {row["run"]: row for row in t["rows"]}
    ra, rb = by["a"], by["b"]
    assert [row["run"] for row in t["rows"]] == ["b", "a"]  # by rank
    assert ra["extra_assets"] == ["g6", "g7", "g8", "g9"] and rb["extra_assets"] == []
    psnr_a, psnr_b = ra["metrics"]["psnr"], rb["metrics"]["psnr"]
    assert psnr_a["mean"] == pytest.approx(np.mean([20.0 + i for i in range(6)]))  # not its own 10 assets
    assert psnr_a["mean_own_assets"] == pytest.approx(24.5) and psnr_a["n_own"] == 10
    assert psnr_b["best"] and not psnr_a["best"] and psnr_a["rank"] == 2
    assert ra["metrics"]["lpips"]["best"]  # lower is better there


def test_ties_are_all_best_and_an_upper_bound_is_not_ranked():
    vals = {f"g{i}": 18.0 + 0.1 * i for i in range(5)}
    t = build_table([_run("x", vals), _run("y", dict(vals)), _run("oracle", {k: v + 9 for k, v in vals.items()}, True)],
                    "reconstruction", np.random.default_rng(0))
    by = {row["run"]: row for row in t["rows"]}
    x, y, o = by["x"], by["y"], by["oracle"]
    assert x["metrics"]["psnr"]["best"] and y["metrics"]["psnr"]["best"]
    assert not o["metrics"]["psnr"]["best"] and "rank" not in o["metrics"]["psnr"]
    assert y["metrics"]["psnr"]["vs_best"]["p_permutation"] == 1.0  # identical to the best row


def test_paired_test_finds_a_planted_difference_and_not_a_null_one():
    rng = np.random.default_rng(5)
    base = rng.normal(20.0, 3.0, 24)  # assets differ a lot; the methods differ little but consistently
    planted = paired_test(base + 0.4 + rng.normal(0, 0.2, 24), base, np.random.default_rng(0))
    assert planted["p_permutation"] < 0.001 and planted["p_sign"] < 0.01, planted
    null = paired_test(base + rng.normal(0, 0.2, 24), base, np.random.default_rng(0))
    assert null["p_permutation"] > 0.05 and null["p_sign"] > 0.05, null
    tiny = paired_test([1.0, 2.0, 3.0, 4.0], [0.0, 1.0, 2.0, 3.0], np.random.default_rng(0))
    assert tiny["p_permutation"] == pytest.approx(0.125)  # exact: 2 of the 16 sign flips are as extreme
    assert paired_test([2.0], [1.0], np.random.default_rng(0))["p_permutation"] == 1.0  # one asset: no evidence


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Real runs on one embedded sample (tshirt) at 128 px: mirror, oracle (an upper bound: it saw the ground truth)
    at 120-degree steps (fewer progressive steps: a faster test), and mirror's outputs read back by `precomputed` (so
    those two tie on every metric)."""
    from gcdata.splits import SCHEMA
    from gceval.cli import main

    root = tmp_path_factory.mktemp("lb")
    out, split = root / "results", root / "splits.json"
    split.write_text(json.dumps({"schema": SCHEMA, "splits": {"train": [], "val": [], "test": ["tshirt"]}}))
    common = ["--resolution", "128", "--spp", "4", "--split", str(split), "--out", str(out), "--quiet"]
    for method in (["mirror"], ["oracle", "--step-deg", "120"], ["precomputed", "--pred", str(out / "mirror")]):
        assert main(["run", "--method", *method, *common]) == 0
    return out


@pytest.fixture(scope="module")
def report(runs, tmp_path_factory):
    """`gceval leaderboard` of the real runs: (the report folder, what it printed)."""
    import contextlib
    import io

    from gceval.cli import main

    out, buf = tmp_path_factory.mktemp("report") / "rep", io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["leaderboard", str(runs), "--out", str(out)]) == 0
    return out, buf.getvalue()


def test_reports_are_written_and_self_contained(runs, report):
    rep, printed = report
    tmp_path = rep.parent
    assert "3 runs, ranked on 1 common assets" in printed
    board = json.loads((tmp_path / "rep" / "leaderboard.json").read_text())
    rows = board["tables"]["reconstruction"]["rows"]
    assert [r["run"] for r in rows][2] == "oracle" and rows[2]["upper_bound"]  # by rank, the upper bound last
    assert {r["run"] for r in rows[:2]} == {"mirror", "precomputed-mirror"}
    assert all(r["metrics"]["psnr"]["best"] for r in rows[:2])  # identical outputs: a tie
    page = (tmp_path / "rep" / "leaderboard.html").read_text()
    assert "src='http" not in page and 'src="http' not in page and "<link" not in page  # nothing fetched
    assert page.count("data:image/png;base64,") >= 3 and page.count('<figure class="comparison">') == 1
    assert "on the authors" in page and "test set, not comparable" in page and "GarmentCrafter" in page
    assert page.count("Protocol garmentcrafter-v1") == 1  # the caption once
    md = (tmp_path / "rep" / "leaderboard.md").read_text()
    assert "| # | run | LPIPS ↓ | PSNR ↑" in md and md.count("Protocol garmentcrafter-v1") == 1
    for stem in ("compare_tshirt", "errors_tshirt", "azimuth_psnr"):  # the static figures, for papers
        assert (tmp_path / "rep" / "figures" / f"{stem}.png").is_file()
        assert (tmp_path / "rep" / "figures" / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    assert (runs / "mirror" / "tshirt" / "mesh.glb").read_bytes()[:4] == b"glTF"  # `gceval run` writes it
    assert (tmp_path / "rep" / "leaderboard.csv").read_text().count("\n") > 10


def test_an_asset_whose_figures_fail_is_named_and_the_rest_of_the_report_is_written(runs, report, tmp_path, capsys):
    """A damaged image of one run: its asset's figures are not drawn (one line names the file), the tables, page and
    the other figures are written as before (the same bytes as the undamaged report's)."""
    from gceval.cli import main

    copy = tmp_path / "results"
    shutil.copytree(runs, copy)
    bad = sorted((copy / "mirror" / "tshirt").rglob("*.png"))
    for f in bad:
        f.write_bytes(b"not a png")
    assert main(["leaderboard", str(copy), "--out", str(tmp_path / "rep")]) == 0
    err = capsys.readouterr().err
    assert "FAILED tshirt: " in err and "mirror/tshirt/" in err, err
    figs = tmp_path / "rep" / "figures"
    assert not (figs / "compare_tshirt.png").exists() and not (figs / "errors_tshirt.png").exists()
    page = (tmp_path / "rep" / "leaderboard.html").read_text()
    assert '<figure class="comparison">' not in page
    good = report[0]
    for name in ("leaderboard.csv", "leaderboard.tex", "figures/azimuth_psnr.png"):
        assert (tmp_path / "rep" / name).read_bytes() == (good / name).read_bytes(), name


def test_unknown_results_folder_is_one_clear_error(tmp_path, capsys):
    from gceval.cli import main

    assert main(["leaderboard", str(tmp_path / "nothing"), "--out", str(tmp_path / "rep")]) == 2
    assert "nothing: not found" in capsys.readouterr().err




def test_ablation_runs_make_their_own_tables_not_main_rows():
    from gceval.leaderboard import build_leaderboard

    vals = {f"g{i}": 20.0 + i for i in range(4)}
    less = lambda d: {k: v - d for k, v in vals.items()}
    # the tables come from the recorded options, whatever the runs are named
    runs = [_run("ours", vals), _run("round", less(0.5), method="ours", trajectory="circular"),
            _run("ours-step90", less(1), method="ours", step_deg=90.0), _run("mirror", less(2)),
            _run("ours-learned", less(0.2), method="ours", completer="learned"),  # another option: a main row
            _run("ours-learned-step90", less(0.3), method="ours", completer="learned", step_deg=90.0)]
    board = build_leaderboard(runs)
    assert [r["run"] for r in board["tables"]["reconstruction"]["rows"]] == ["ours", "ours-learned", "mirror"]
    traj = board["ablations"]["trajectory"]
    assert traj["variants"] == {"ours": "zigzag", "round": "circular"} and traj["option"] == "trajectory"
    assert board["ablations"]["step"]["variants"] == {"ours": "60", "ours-step90": "90"}
    assert next(r for r in traj["rows"] if r["run"] == "ours")["metrics"]["psnr"]["best"]
    # a run of the same options under another name is not a second variant; a lone variant makes no table
    assert list(build_leaderboard([_run("ours", vals), _run("copy", vals, method="ours")])["ablations"]) == []


def test_rows_come_by_rank_with_the_best_bold_and_the_second_underlined(tmp_path):
    from gceval.report import latex, markdown

    base = {f"g{i}": 20.0 + i for i in range(5)}
    runs = [_run("c", {k: v - 2 for k, v in base.items()}), _run("a", base), _run("b", {k: v - 1 for k, v in base.items()}),
            _run("oracle", {k: v + 5 for k, v in base.items()}, True)]
    from gceval.leaderboard import build_leaderboard

    board = build_leaderboard(runs)
    t = board["tables"]["reconstruction"]
    # PSNR-like values in every column: "a" is best where higher is better, "c" where lower is
    assert [r["run"] for r in t["rows"]] == ["a", "c", "b", "oracle"] or [r["run"] for r in t["rows"]][-1] == "oracle"
    psnr = {r["run"]: r["metrics"]["psnr"] for r in t["rows"]}
    assert psnr["a"]["best"] and psnr["b"]["second"] and not psnr["c"]["second"] and not psnr["oracle"]["best"]
    assert [r["rank"] for r in t["rows"]] == [1, 2, 3, None]
    md = markdown(board)
    assert "**21.99**" not in md and "**22.00**" in md and "<u>21.00</u>" in md  # PSNR mean of a, b
    tex = latex(board)
    assert r"\textbf{22.00}" in tex and r"\underline{21.00}" in tex and r"$\pm$" in tex
    assert "[" in latex(board, ci="brackets").split(r"\midrule")[1]


def _summary(name="x", **over):
    """A minimal valid summary.json: two assets with reconstruction and NVS values and one per-view entry."""
    views = {"reconstruction": [{"name": "eval12_000", "azimuth_deg": 0.0, "elevation_deg": 0.0}], "nvs": []}
    assets = {a: {"status": "complete",
                  "reconstruction": {"lpips": 0.1 + i / 100, "psnr": 20.0 + i, "ssim": 0.8, "chamfer": 0.01,
                                     "fscore": 0.5, "per_view": {"eval12_000": {"psnr": 20.0 + i, "lpips": 0.1}}},
                  "nvs": {"lpips": 0.1, "psnr": 19.0, "ssim": 0.8, "cvcs": 0.9, "per_view": {}}}
              for i, a in enumerate(("g0", "g1"))}
    doc = {"schema": "gceval-summary/1", "method": {"name": name, "method": name, "uses_ground_truth": False},
           "protocol": {"name": "garmentcrafter-v1", "views": views}, "toolkit": {}, "assets": assets, "failed": {}}
    for k, v in over.items():
        doc[k] = v
    return doc


def _write_summary(root, doc, name="x"):
    d = root / name
    d.mkdir(parents=True, exist_ok=True)
    (d / "summary.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return d / "summary.json"


def _damaged(key):
    doc = _summary()
    if key == "top-level list":
        return [doc]
    if key == "assets as a list":
        doc["assets"] = [doc["assets"]["g0"]]
    elif key == "an asset as an int":
        doc["assets"]["g1"] = 7
    elif key == "method as a string":
        doc["method"] = "mirror"
    elif key == "a metric as a string":
        doc["assets"]["g1"]["reconstruction"]["psnr"] = "21.5"
    elif key == "an azimuth as a string":
        doc["protocol"]["views"]["reconstruction"][0]["azimuth_deg"] = "0"
    elif key == "a boolean metric":
        doc["assets"]["g0"]["nvs"]["cvcs"] = True
    elif key == "uses_ground_truth as a string":
        doc["method"]["uses_ground_truth"] = "false"
    elif key == "per_view as a list":
        doc["assets"]["g0"]["reconstruction"]["per_view"] = [1, 2]
    return doc


DAMAGE = {"top-level list": "not a gceval summary", "assets as a list": "key assets:",
          "an asset as an int": "key assets.g1:", "method as a string": "key method:",
          "a metric as a string": "key assets.g1.reconstruction.psnr:",
          "an azimuth as a string": "key protocol.views.reconstruction.0.azimuth_deg:",
          "a boolean metric": "key assets.g0.nvs.cvcs:", "uses_ground_truth as a string": "key method.uses_ground_truth:",
          "per_view as a list": "key assets.g0.reconstruction.per_view:"}


@pytest.mark.parametrize("damage", sorted(DAMAGE))
def test_a_malformed_summary_is_refused_by_file_and_key(damage, tmp_path, capsys):
    from gceval.cli import main

    f = _write_summary(tmp_path / "res", _damaged(damage))
    assert main(["leaderboard", str(tmp_path / "res"), "--out", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and DAMAGE[damage] in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "rep" / "leaderboard.json").exists()


def test_non_finite_values_are_flagged_not_dropped_and_json_stays_strict(tmp_path, capsys):
    from gceval.cli import main

    good = _summary("good")
    bad = _summary("bad")
    bad["assets"]["g1"]["reconstruction"]["psnr"] = float("nan")
    bad["assets"]["g0"]["reconstruction"]["lpips"] = float("inf")
    for doc in (good, bad):
        _write_summary(tmp_path / "res", json.dumps(doc), doc["method"]["name"])  # json writes NaN / Infinity
    assert "NaN" in (tmp_path / "res" / "bad" / "summary.json").read_text()
    assert main(["leaderboard", str(tmp_path / "res"), "--out", str(tmp_path / "rep")]) == 0
    assert "non-finite value, not ranked: bad: reconstruction psnr is nan on g1" in capsys.readouterr().out

    def refuse(token):
        raise AssertionError(f"leaderboard.json holds {token}")

    board = json.loads((tmp_path / "rep" / "leaderboard.json").read_text(), parse_constant=refuse)
    rows = {r["run"]: r for r in board["tables"]["reconstruction"]["rows"]}
    assert rows["bad"]["metrics"]["psnr"]["mean"] is None and rows["bad"]["metrics"]["psnr"]["nonfinite"] == {"g1": "nan"}
    assert "rank" not in rows["bad"]["metrics"]["psnr"] and rows["good"]["metrics"]["psnr"]["best"]
    assert rows["bad"]["metrics"]["lpips"]["nonfinite"] == {"g0": "inf"} and rows["good"]["metrics"]["lpips"]["best"]
    assert rows["bad"]["metrics"]["ssim"]["mean"] == pytest.approx(0.8)  # its other metrics are still there
    page = (tmp_path / "rep" / "leaderboard.html").read_text()
    assert "Non-finite metric values" in page and "non-finite on g1 (nan)" in page
    assert "non-finite on g1 (nan)" in (tmp_path / "rep" / "leaderboard.md").read_text()
    assert "g1=nan" in (tmp_path / "rep" / "leaderboard.csv").read_text()


HOSTILE_NAMES = ["=HYPERLINK(\"http://x\",\"y\")", "+1+2", "-3", "@SUM(A1)", "a|b\nc | d", "../../../outside/x",
                 "/tmp/abs", "<script>alert(1)</script>", "tex & % $ # _ { } ~ ^ \\"]


def test_hostile_run_names_are_escaped_and_never_leave_the_report_folder(tmp_path):
    from gceval.report import leaderboard

    res = tmp_path / "deep" / "res"
    for i, name in enumerate(HOSTILE_NAMES):
        doc = _summary(name)
        doc["assets"]["../../../outside/g2"] = doc["assets"]["g1"]  # an asset name is no path either
        _write_summary(res, doc, f"r{i}")
    before = {p for p in tmp_path.rglob("*")}
    out = tmp_path / "deep" / "rep"
    paths = leaderboard([res], out)
    new = {p for p in tmp_path.rglob("*")} - before
    assert new and all(out == p or out in p.parents for p in new), sorted(map(str, new))
    assert not (tmp_path / "outside").exists() and not list(tmp_path.glob("**/abs*"))
    rows = list(__import__("csv").reader(paths["csv"].read_text().splitlines()))
    names = {r[1] for r in rows[1:]}
    for n in ("=HYPERLINK", "+1+2", "-3", "@SUM"):
        assert not any(c.startswith(n) for c in names) and any(c.startswith("'" + n) for c in names)
    md = paths["md"].read_text().splitlines()
    start = md.index(next(l for l in md if l.startswith("| # | run |")))
    table = md[start:md.index("", start)]  # the first table: header, rule, one line per run
    unescaped = lambda l: len(__import__("re").findall(r"(?<!\\)\|", l))
    assert len(table) == 2 + len(HOSTILE_NAMES) and len({unescaped(l) for l in table}) == 1, table
    assert any("a\\|b c \\| d" in l for l in table)  # the pipe escaped, the newline a space
    page = paths["html"].read_text()
    assert "<script>alert(1)</script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    from gceval.report.runs import safe_stem

    assert all("/" not in safe_stem(n) and ".." not in safe_stem(n) for n in HOSTILE_NAMES)
    assert len({safe_stem(n) for n in HOSTILE_NAMES}) == len(HOSTILE_NAMES)


@pytest.mark.skipif(shutil.which("pdflatex") is None or shutil.which("kpsewhich") is None,
                    reason="pdflatex not installed (apt-get install texlive-latex-base texlive-latex-recommended)")
@pytest.mark.parametrize("ci", ["pm", "brackets"])
def test_leaderboard_tex_compiles_with_pdflatex(ci, runs, tmp_path):
    from gceval.cli import main

    if subprocess.run(["kpsewhich", "booktabs.sty"], capture_output=True, text=True).stdout.strip() == "":
        pytest.skip("booktabs.sty not installed (texlive-latex-recommended)")
    _write_summary(runs.parent / "hostile", _summary("tex & % $ # _ { } ~ ^ \\ é"), "x")
    # a run name as long as option variants make them: its table is wider than article's text, and is scaled down
    _write_summary(runs.parent / "long", _summary("ours-learned-weights-shipped-image-MyCompleter-circular-step30"),
                   "x")
    assert main(["leaderboard", str(runs), str(runs.parent / "hostile"), str(runs.parent / "long"), "--out",
                 str(tmp_path), "--latex-ci", ci]) == 0
    tex = (tmp_path / "leaderboard.tex").read_text()
    assert tex.count("Protocol garmentcrafter-v1") == 1 and r"\toprule" in tex and r"$\uparrow$" in tex
    (tmp_path / "doc.tex").write_text("\\documentclass{article}\n\\usepackage{booktabs,graphicx}\n\\begin{document}\n"
                                      "\\input{leaderboard.tex}\n\\end{document}\n")
    r = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "doc.tex"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:]
    assert (tmp_path / "doc.pdf").read_bytes()[:5] == b"%PDF-"
    assert "Overfull \\hbox" not in r.stdout, r.stdout[-2000:]  # every table fits article's text width


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed (apt-get install "
                                                             "chromium): the page is not opened in a browser")
def test_page_in_headless_chromium_sorts_draws_the_meshes_and_shows_the_figures(report, tmp_path):
    """The page as a reader opens it: no console error, the 3D viewer drew each mesh (WebGL on SwiftShader) and a
    drag on one turns them all, a click on a header reorders the rows, and the full page (screenshot) is drawn."""
    from conftest import ROOT
    from gcdata.imageio import read_png

    sys.path.insert(0, str(ROOT / "scripts"))
    from page_check import check_page

    shot = tmp_path / "shot.png"
    r = check_page(report[0] / "leaderboard.html", shot, sort_column=3, clicks=2)  # PSNR twice: descending
    assert r["errors"] == [], r["errors"]
    assert r["viewer"] == ["4", None], r  # ground truth + 3 runs, all parsed
    assert len(r["canvas_pixels"]) == 4 and min(r["canvas_pixels"]) > 500, r["canvas_pixels"]  # each viewport drawn
    assert r["drag_changed"] == [True] * 4  # one drag turns every mesh: the cameras are linked
    s = r["sort"]
    assert s["header"].startswith("PSNR") and s["dir"] == "desc" and s["after"][0] == "oracle" != s["before"][0]
    vals = [float(v) for v in s["values"]]
    assert vals == sorted(vals, reverse=True)
    im = read_png(shot)
    assert im.shape[1] == 1366 and im.shape[0] == r["height"] > 3000 and im[..., :3].std() > 20


def test_lpips_spatial_map_is_where_the_images_differ():
    """The error maps' LPIPS map: zero for identical images, its mean over a mask is the masked LPIPS value, and it
    is largest where the images were made to differ."""
    from gceval.metrics import default_lpips
    from gceval.metrics.lpips import spatial_map

    rng = np.random.default_rng(3)
    a = rng.uniform(0.2, 0.8, (64, 96, 3))
    b = a.copy()
    b[8:28, 60:90] = rng.uniform(0, 1, (20, 30, 3))  # a patch changed, top right
    model = default_lpips()
    assert spatial_map(a, a, model).max() < 1e-9  # (exactly 0 once identical inputs take one path: issue 24 item 21)
    m = spatial_map(a, b, model)
    assert m.shape == (64, 96) and m[8:28, 60:90].mean() > 3 * m[40:, :40].mean()
    mask = np.zeros((64, 96), bool)
    mask[4:40, 30:] = True
    assert m[mask].mean() == pytest.approx(model(a, b, mask), rel=1e-6)


def test_viewer_decimates_large_reconstructions_keeping_their_colours():
    """The page's viewer embeds a reconstruction over VIEWER_MAX_FACES decimated (pymeshlab quadric edge collapse),
    its vertex colours kept; a smaller one as it is."""
    import trimesh

    from gcdata.asset import Material, MeshPart
    from gcdata.exchange.gltf import glb_bytes
    from gceval.report.viewer import decimated_glb

    s = trimesh.creation.icosphere(subdivisions=5)  # 20,480 faces
    colours = np.clip(0.5 + 0.5 * s.vertices, 0, 1)  # a colour that varies smoothly with position
    glb = glb_bytes([MeshPart("m", s.vertices, s.faces, Material("m", np.ones(3)), vertex_colors=colours)])
    small, before = decimated_glb(glb, max_faces=50_000)
    assert small == glb and before is None
    out, before = decimated_glb(glb, max_faces=2_000)
    assert before == 20_480 and len(out) < len(glb) / 5
    loaded = trimesh.load(trimesh.util.wrap_as_stream(out), file_type="glb", force="mesh")
    assert 1_500 <= len(loaded.faces) <= 2_000
    v = np.asarray(loaded.vertices)
    got = np.asarray(loaded.visual.vertex_colors)[:, :3] / 255.0
    assert np.abs(got - np.clip(0.5 + 0.5 * v / np.linalg.norm(v, axis=1, keepdims=True), 0, 1)).max() < 0.08
    assert decimated_glb(glb, max_faces=2_000)[0] == out  # deterministic
