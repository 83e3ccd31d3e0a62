"""gceval leaderboard: the aggregation (confidence intervals, common subsets, ties, paired tests) and the reports."""
import json
import shutil
import subprocess

import numpy as np
import pytest

from gceval.leaderboard import Run, build_table, bootstrap_ci, paired_test


def _run(name, values: dict, upper_bound=False, table="reconstruction"):
    """A run holding the given per-asset values of every metric of ``table`` (PSNR-like numbers)."""
    from gceval.leaderboard import TABLES

    summary = {"method": {"name": name, "uses_ground_truth": upper_bound},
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
    ra, rb = t["rows"]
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
    x, y, o = t["rows"]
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
    """Real runs on two embedded samples at 48 px: mirror, and the same outputs read back by `precomputed` (so the
    two tie on every metric)."""
    from gceval.cli import main

    out = tmp_path_factory.mktemp("lb") / "results"
    common = ["--resolution", "48", "--spp", "2", "--out", str(out), "--quiet"]
    assert main(["run", "--method", "mirror", *common]) in (0, 1)
    assert main(["run", "--method", "precomputed", "--pred", str(out / "mirror"), *common]) in (0, 1)
    return out


def test_reports_are_written_and_self_contained(runs, tmp_path, capsys):
    from gceval.cli import main

    assert main(["leaderboard", str(runs), "--out", str(tmp_path / "rep")]) == 0
    printed = capsys.readouterr().out
    assert "2 runs, ranked on" in printed
    board = json.loads((tmp_path / "rep" / "leaderboard.json").read_text())
    rows = board["tables"]["reconstruction"]["rows"]
    assert {r["run"] for r in rows} == {"mirror", "precomputed-mirror"}
    assert all(r["metrics"]["psnr"]["best"] for r in rows)  # identical outputs: a tie
    page = (tmp_path / "rep" / "leaderboard.html").read_text()
    assert "src='http" not in page and 'src="http' not in page and "<link" not in page  # nothing fetched
    assert page.count("data:image/png;base64,") >= 3 and "<svg" in page
    assert "on the authors" in page and "test set, not comparable" in page and "GarmentCrafter" in page
    md = (tmp_path / "rep" / "leaderboard.md").read_text()
    assert "| run | LPIPS ↓ | PSNR ↑" in md and "Protocol garmentcrafter-v1" in md
    assert (tmp_path / "rep" / "leaderboard.csv").read_text().count("\n") > 10


def test_unknown_results_folder_is_one_clear_error(tmp_path, capsys):
    from gceval.cli import main

    assert main(["leaderboard", str(tmp_path / "nothing"), "--out", str(tmp_path / "rep")]) == 2
    assert "nothing: not found" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed: no screenshot")
def test_page_renders_in_a_real_browser_at_laptop_width(runs, tmp_path):
    from gcdata.imageio import read_png
    from gceval.leaderboard import leaderboard

    paths = leaderboard([runs], tmp_path / "rep")
    shot = tmp_path / "shot.png"
    subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", f"--screenshot={shot}",
                    "--window-size=1366,2400", paths["html"].as_uri()], capture_output=True, timeout=120)
    im = read_png(shot)
    assert im.shape[1] == 1366 and im[..., :3].std() > 20  # drawn, not blank


def test_ablation_runs_make_their_own_tables_not_main_rows():
    from gceval.leaderboard import build_leaderboard

    vals = {f"g{i}": 20.0 + i for i in range(4)}
    runs = [_run("ours", vals), _run("ours-circular", {k: v - 0.5 for k, v in vals.items()}),
            _run("ours-step90", {k: v - 1 for k, v in vals.items()}), _run("mirror", {k: v - 2 for k, v in vals.items()})]
    board = build_leaderboard(runs)
    assert [r["run"] for r in board["tables"]["reconstruction"]["rows"]] == ["ours", "mirror"]
    traj = board["ablations"]["trajectory"]
    assert traj["variants"] == {"ours": "zigzag", "ours-circular": "circular"}
    assert board["ablations"]["step"]["variants"] == {"ours": "60", "ours-step90": "90"}
    assert next(r for r in traj["rows"] if r["run"] == "ours")["metrics"]["psnr"]["best"]
