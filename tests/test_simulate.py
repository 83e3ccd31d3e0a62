"""gcdata simulate on ground truth: warp geometry, warp colour (CVCS), merged-cloud coverage, error-reduction measures."""
import json

import numpy as np
import pytest
from scipy import ndimage

from conftest import ASSETS, require_shared, shared_assets
from gcdata.layout.pairs import PairsDir
from gcdata.layout.render import AssetDir
from gcdata.progressive import Completion, ProgressiveEngine
from gcdata.progressive.measures import open_holes
from gcdata.simulate import (GroundTruthCompletion, load_simulate_config, loop_views, simulate_asset,
                             simulate_dataset)

OUTFITS = [e["id"] for e in shared_assets() if e["id"] != "spot"]
SAME_AS_OBJ = {"female_casualsuit02_glb", "male_casualsuit03_usdz"}  # see gt_512


@pytest.fixture(scope="session")
def gt_512(tmp_path_factory):
    """Every shared asset rendered at the render defaults (512^2, 16 spp multijitter, sky; zigzag + 4 random views),
    then simulated with reconstruction and editing pairs -- except the GLB and
    USDZ copies of two outfits, the same geometry and texture as their OBJ files (their CVCS agreed with the OBJ's to
    0.001: 0.9848 vs 0.9853, 0.9768 vs 0.9760, under the sky default), whose loaders test_render checks."""
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    root = tmp_path_factory.mktemp("sim512")
    files = [ASSETS / e["path"] for e in shared_assets() if e["id"] not in SAME_AS_OBJ]
    summary = render_dataset(files, root / "render", load_render_config(None), show_progress=False)
    assert summary.ok, summary.text()
    sim = simulate_dataset(root / "render", root / "pairs",
                           load_simulate_config(None, {"report_samples": 30000, "task": "recon,edit"}),
                           show_progress=False)
    assert sim.ok, sim.text()
    return root, sim


def _isolated_crack(mask: np.ndarray) -> np.ndarray:
    """Background pixels whose four neighbours are all foreground: a ray slipping through a mesh seam, not background."""
    m = np.pad(mask, 1)
    return ~mask & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]


@pytest.mark.parametrize("asset_id", [e["id"] for e in shared_assets() if e["id"] not in SAME_AS_OBJ])
def test_warp_geometry_on_ground_truth(gt_512, asset_id):
    """Every step: >= 99% of known pixels within 1e-3 of the ground-truth depth. Known pixels on background: at most
    1e-4 of the asset's known pixels (a warped silhouette may land one pixel past a stepped ground-truth silhouette
    at grazing angles: 2 of 138k pixels on male_casualsuit06 at -120 degrees), never more than 3 in one step."""
    from gcdata.imageio import read_exr_channel, read_png

    root, sim = gt_512
    r = sim.results[asset_id]
    adir = AssetDir(root / "render" / asset_id)
    pairs = PairsDir(root / "pairs")
    total_known = total_bg = 0
    for line in pairs.asset(asset_id).pairs():
        view = adir.view(line["view"])
        gt_depth, gt_mask = adir.read_depth(view.files), adir.read_mask(view.files)
        known = read_png(pairs.root / line["known_mask"]) > 127
        warped = read_exr_channel(pairs.root / line["warped_depth"], "Z")
        assert known.sum() > 100, f"{asset_id} step {line['step']}: only {known.sum()} known pixels"
        ok = np.mean(np.abs(warped[known] - gt_depth[known]) < 1e-3)
        assert ok >= 0.99, f"{asset_id} step {line['step']} ({line['view']}): {ok:.4f} of known pixels within 1e-3"
        on_bg = int((known & ~gt_mask & ~_isolated_crack(gt_mask)).sum())
        assert on_bg <= 3, f"{asset_id} step {line['step']}: {on_bg} known pixels on background"
        total_known += int(known.sum())
        total_bg += on_bg
    print(f"{asset_id}: {total_bg} of {total_known} known pixels on background")
    assert total_bg <= 1e-4 * total_known, f"{asset_id}: {total_bg} of {total_known} known pixels on background"
    assert len(r["steps"]) == 9


def test_warp_colour_cvcs_goal(gt_512):
    """CVCS per asset over all its steps (512^2, the default 16 spp multijitter): >= 0.97 on every outfit, >= 0.98 on
    Spot."""
    _, sim = gt_512
    scores = {aid: r["cvcs_mean"] for aid, r in sim.results.items()}
    print(json.dumps(scores, indent=1))
    for aid, s in scores.items():
        goal = 0.98 if aid == "spot" else 0.97
        assert s >= goal, f"{aid}: CVCS {s:.4f} < {goal}"


def test_merged_cloud_covers_the_garment(gt_512):
    """Final zigzag (+ random views) cloud: Chamfer to the ground-truth mesh < 0.005 on the shared outfits."""
    _, sim = gt_512
    for aid in (a for a in OUTFITS if a not in SAME_AS_OBJ):
        rep = sim.results[aid]["cloud_report"]
        assert rep["chamfer"] < 0.005, f"{aid}: Chamfer {rep['chamfer']:.5f}"
        assert 0.0 < rep["coverage"] <= 1.0 and rep["coverage"] > 0.9, f"{aid}: coverage {rep['coverage']:.3f}"


def test_pairs_index_contract(gt_512):
    root, sim = gt_512
    lines = [l for l in PairsDir(root / "pairs").read_index() if l["task"] == "recon"]
    assert len(lines) == 9 * len(sim.results)
    keys = {"asset", "task", "step", "view", "warped_rgb", "warped_depth", "known_mask", "anchor_rgb", "target_rgb",
            "target_depth", "R", "T"}
    for l in lines[:20]:
        assert keys <= set(l)
        for k in ("warped_rgb", "warped_depth", "known_mask", "anchor_rgb", "target_rgb", "target_depth"):
            assert (root / "pairs" / l[k]).is_file(), l[k]
        R, T = np.array(l["R"]), np.array(l["T"])
        assert R.shape == (3, 3) and T.shape == (3,) and np.allclose(R @ R.T, np.eye(3), atol=1e-9)


def test_dataset_reader(gt_512):
    from gcdata.dataset import PairDataset

    root, _ = gt_512
    ds = PairDataset(root / "pairs")
    item = ds[0]
    assert item["warped_rgb"].shape == (512, 512, 3) and item["warped_rgb"].dtype == np.float32
    assert item["known_mask"].dtype == bool and item["target_depth"].shape == (512, 512)
    assert item["R"].shape == (3, 3) and item["T"].shape == (3,)
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_zigzag_closes_the_loop_at_least_as_well_as_circular(tmp_path):
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    render_dataset([ASSETS / "garments/male_casualsuit02"], tmp_path / "r",
                   load_render_config(None, {"spp": 8, "trajectories": ["zigzag", "circular"]}), show_progress=False)
    adir = AssetDir(tmp_path / "r/male_casualsuit02")
    res = {}
    for traj in ("zigzag", "circular"):
        cfg = load_simulate_config(None, {"trajectory": traj, "random_views": 0, "report_samples": 30000})
        res[traj] = simulate_asset(adir, PairsDir(tmp_path / traj), cfg)["cloud_report"]
    print({t: (r["chamfer"], r["coverage"]) for t, r in res.items()})
    assert res["zigzag"]["chamfer"] <= res["circular"]["chamfer"] * 1.05 + 1e-5
    assert res["zigzag"]["coverage"] >= res["circular"]["coverage"] - 0.005


# -- error-reduction measures: each test fails when its measure is switched off ------------------------------------
@pytest.fixture(scope="module")
def one_asset(tmp_path_factory):
    require_shared()
    from gcdata.render import load_render_config, render_dataset

    out = tmp_path_factory.mktemp("one")
    render_dataset([ASSETS / "garments/female_casualsuit01"], out, load_render_config(None, {"spp": 4}), show_progress=False)
    return AssetDir(out / "female_casualsuit01")


def _depth_accuracy_at_back(adir: AssetDir, **progressive) -> tuple[float, int]:
    """Warp the anchor cloud P0 straight to the 180-degree view; accuracy of the known pixels and their count."""
    cfg = load_simulate_config(None, {f"progressive.{k}": v for k, v in progressive.items()})
    anchor, steps, views = loop_views(adir, cfg.trajectory, cfg.random_views)
    gt = GroundTruthCompletion(adir, views)
    g0 = gt.load(anchor.name)
    engine = ProgressiveEngine(gt, cfg.progressive)
    engine.start(anchor, g0.rgb, g0.depth, g0.mask)
    back = next(v for v in steps if abs(v.azimuth_deg) == 180)
    rec = engine.step(1, back)
    k = rec.warped.mask
    if k.sum() == 0:
        return 1.0, 0
    return float(np.mean(np.abs(rec.warped.depth[k] - rec.target.depth[k]) < 1e-3)), int(k.sum())


def test_back_facing_points_are_not_drawn(one_asset):
    acc_on, n_on = _depth_accuracy_at_back(one_asset, free_space_check=False)
    acc_off, n_off = _depth_accuracy_at_back(one_asset, free_space_check=False, cull_backfaces=False)
    assert n_on < 0.05 * n_off, (n_on, n_off)  # from the back, the front's points face away: almost nothing known
    assert acc_off < 0.5, acc_off  # drawn anyway, they are the wrong surface


def _step_errors(adir: AssetDir, **progressive) -> list[tuple[float, int]]:
    cfg = load_simulate_config(None, {"random_views": 0, "report_samples": 0,
                                      **{f"progressive.{k}": v for k, v in progressive.items()}})
    anchor, steps, views = loop_views(adir, cfg.trajectory, cfg.random_views)
    gt = GroundTruthCompletion(adir, views)
    g0 = gt.load(anchor.name)
    out = []
    for rec in ProgressiveEngine(gt, cfg.progressive).run(anchor, g0.rgb, g0.depth, g0.mask, steps):
        k = rec.warped.mask
        bg = int((k & ~rec.target.mask & ~_isolated_crack(rec.target.mask)).sum())
        out.append((float(np.mean(np.abs(rec.warped.depth[k] - rec.target.depth[k]) < 1e-3)) if k.any() else 1.0, bg))
    return out


def test_splat_closes_gaps_without_background_bleed(one_asset):
    """Default splat: accurate, nothing on background. Nearest-pixel points (no gap closing, no coverage test):
    farther surfaces and background show through the gaps."""
    good = _step_errors(one_asset)
    assert min(a for a, _ in good) >= 0.99 and sum(b for _, b in good) == 0, good
    bad = _step_errors(one_asset, splat_radius_scale=0.0)
    assert min(a for a, _ in bad) < 0.95 or sum(b for _, b in bad) > 50, bad
    bad2 = _step_errors(one_asset, coverage_test=False)
    assert sum(b for _, b in bad2) > 50, bad2


class FlyingPixels:
    """A completion model with the classic depth failure at silhouettes: boundary pixels get a depth mixed with a
    far background plane, as a filtered depth map gives; those pixels unproject to floating points."""

    def __init__(self, gt: GroundTruthCompletion, far: float = 3.0, seed: int = 0):
        self.gt, self.far = gt, far
        self.rng = np.random.default_rng(seed)

    def complete(self, step):
        c = self.gt.complete(step)
        edge = c.mask & ~ndimage.binary_erosion(c.mask, iterations=2)
        mix = self.rng.uniform(0.1, 0.9, size=c.depth.shape)  # pixel coverage varies along a silhouette
        depth = np.where(edge, (1 - mix) * c.depth + mix * self.far, c.depth)
        return Completion(c.rgb, depth.astype(np.float32), c.mask)


def _floaters(adir: AssetDir, outlier_removal: bool) -> float:
    from gceval.metrics.chamfer import point_to_mesh_distance
    cfg = load_simulate_config(None, {"random_views": 0, "progressive.outlier_removal": outlier_removal,
                                      "progressive.align_depth": False})
    anchor, steps, views = loop_views(adir, cfg.trajectory, cfg.random_views)
    gt = GroundTruthCompletion(adir, views)
    g0 = gt.load(anchor.name)
    engine = ProgressiveEngine(FlyingPixels(gt), cfg.progressive)
    for _ in engine.run(anchor, g0.rgb, g0.depth, g0.mask, steps):
        pass
    v, f, _ = adir.load_mesh().merged()
    d = point_to_mesh_distance(engine.cloud.xyz.astype(np.float64), v, f)
    return float(np.mean(d > 0.02))


def test_outlier_removal_removes_floaters(one_asset):
    on = _floaters(one_asset, True)
    off = _floaters(one_asset, False)
    print("floater fraction with / without outlier removal:", on, off)
    assert on < 0.5 * off and on < 0.01, (on, off)


class NearerUnseen:
    """A completion model whose unseen surface comes ``shift`` too near the camera (normalised units): a depth
    completer whose guess floats in front of the garment, as the learned ones' ragged guesses do."""

    def __init__(self, gt: GroundTruthCompletion, shift: float):
        self.gt, self.shift = gt, shift

    def complete(self, step):
        c = self.gt.complete(step)
        depth = np.where(c.mask & ~step.warped.mask, c.depth - self.shift, c.depth)
        return Completion(c.rgb, depth.astype(np.float32), c.mask)


def _carving(adir: AssetDir, shift: float, carve: bool) -> tuple[float, int, int]:
    """(fraction of the final cloud farther than 0.02 from the garment's surface, pixels carved, pixels merged)."""
    from gceval.metrics.chamfer import point_to_mesh_distance
    cfg = load_simulate_config(None, {"random_views": 0, "progressive.carve_new_points": carve})
    anchor, steps, views = loop_views(adir, cfg.trajectory, cfg.random_views)
    gt = GroundTruthCompletion(adir, views)
    g0 = gt.load(anchor.name)
    engine = ProgressiveEngine(NearerUnseen(gt, shift), cfg.progressive)
    recs = list(engine.run(anchor, g0.rgb, g0.depth, g0.mask, steps))
    v, f, _ = adir.load_mesh().merged()
    d = point_to_mesh_distance(engine.cloud.xyz.astype(np.float64), v, f)
    return float(np.mean(d > 0.02)), sum(r.carved_px for r in recs), sum(int(r.merged_mask.sum()) for r in recs)


def test_carving_drops_new_points_the_input_view_saw_as_empty(one_asset):
    """Unseen surface guessed 0.1 too near: carving against the input view's silhouette and depth removes most of
    the points it puts where that view saw nothing; on exact depth it carves (almost) nothing."""
    far_on, carved_on, _ = _carving(one_asset, 0.1, True)
    far_off, carved_off, _ = _carving(one_asset, 0.1, False)
    print("far fraction with / without carving:", far_on, far_off, "carved px", carved_on)
    assert carved_off == 0 and carved_on > 0
    assert far_on < 0.7 * far_off, (far_on, far_off)
    _, carved_exact, merged_exact = _carving(one_asset, 0.0, True)
    assert carved_exact < 0.01 * merged_exact, (carved_exact, merged_exact)


def test_open_hole_detection_on_a_synthetic_opening():
    """A far region enclosed by a nearer rim (the inside seen through a neck opening) is an open hole; a region
    level with its surroundings is not."""
    depth = np.full((64, 64), 2.0, np.float32)
    depth[20:40, 20:40] = 2.3  # seen through the opening
    mask = np.ones((64, 64), bool)
    cand = np.zeros_like(mask)
    cand[20:40, 20:40] = True
    holes = open_holes(depth, mask, cand, 0.85, 0.03, 20)
    assert holes[22:38, 22:38].all()
    flat = np.full((64, 64), 2.0, np.float32)
    assert not open_holes(flat, mask, cand, 0.85, 0.03, 20).any()


# -- batch behaviour -------------------------------------------------------------------------------------------------
def test_rerun_skips_and_bad_render_is_reported(tmp_path, one_asset):
    import shutil

    render = tmp_path / "render"
    shutil.copytree(one_asset.root.parent, render)
    broken = render / "broken"
    shutil.copytree(one_asset.root, broken)
    (broken / "depth" / "zigzag_003.exr").write_bytes(b"not an exr")
    missing = render / "missing"
    shutil.copytree(one_asset.root, missing)
    (missing / "rgb" / "random_001.png").unlink()
    inconsistent = render / "inconsistent"
    shutil.copytree(one_asset.root, inconsistent)
    cams = json.loads((inconsistent / "cameras.json").read_text())
    cams["views"][2]["intrinsics"]["width"] = 256  # images are 512 wide
    (inconsistent / "cameras.json").write_text(json.dumps(cams))
    cfg = load_simulate_config(None, {"report_samples": 0})
    s1 = simulate_dataset(render, tmp_path / "pairs", cfg, show_progress=False)
    assert s1.done == ["female_casualsuit01"]
    assert "zigzag_003.exr" in s1.failed["broken"] and "random_001.png" in s1.failed["missing"]
    assert "256x512" in s1.failed["inconsistent"] and "zigzag_002" in s1.failed["inconsistent"], s1.failed
    meta = tmp_path / "pairs/female_casualsuit01/meta.json"
    t0 = meta.stat().st_mtime_ns
    before = (tmp_path / "pairs/index.jsonl").read_bytes()
    s2 = simulate_dataset(render, tmp_path / "pairs", cfg, show_progress=False)
    assert s2.skipped == ["female_casualsuit01"] and meta.stat().st_mtime_ns == t0
    assert (tmp_path / "pairs/index.jsonl").read_bytes() == before
    simulate_dataset(render, tmp_path / "pairs2", cfg, show_progress=False)
    for p in (tmp_path / "pairs/female_casualsuit01").rglob("*"):
        if p.is_file():
            assert p.read_bytes() == (tmp_path / "pairs2/female_casualsuit01" / p.relative_to(tmp_path / "pairs/female_casualsuit01")).read_bytes(), p


def test_preview_sheet(tmp_path, one_asset):
    from gcdata.cli import main
    from gcdata.imageio import read_png

    cfg = load_simulate_config(None, {"report_samples": 0, "random_views": 1})
    simulate_dataset(one_asset.root.parent, tmp_path / "pairs", cfg, show_progress=False)
    assert main(["preview", str(tmp_path / "pairs/female_casualsuit01"), "--out", str(tmp_path / "sheet.png")]) == 0
    sheet = read_png(tmp_path / "sheet.png")
    assert sheet.shape[0] > 6 * 150 and sheet.shape[1] >= 6 * 150
    assert sheet.std() > 10  # not blank


def test_edit_goals_with_ground_truth_completion(gt_512):
    """Every edit of the shared outfits (2 per asset: a part and a local cut) at 512 px: D'' agrees with the ground-truth depth within 1e-3
    on >= 99% of its known pixels at every step; the edit cloud covers >= 97% of the removed surface the loop's views
    see (within 0.01); G' plus the edit cloud is within Chamfer 0.005 of the garment."""
    _, sim = gt_512
    rows, bad = [], []
    for aid, r in sorted(sim.results.items()):
        for e in r["edits"]:
            rep = e["report"]
            worst = min(st["depth_within_1e-3"] for st in e["steps"] if st["depth_within_1e-3"] is not None)
            rows.append(f"{aid:<26}{e['edit']:>4}{e['kind']:>7}{e['visible_fraction']:>7.3f}{worst:>9.4f}"
                        f"{rep['removed_seen_covered']:>9.4f}{rep['chamfer_edited_plus_cloud']:>10.5f}")
            if aid in OUTFITS and (worst < 0.99 or rep["removed_seen_covered"] < 0.97 or
                                   rep["chamfer_edited_plus_cloud"] > 0.005):
                bad.append(rows[-1])  # the goals are the outfits'; Spot (a cow) is printed for reference
    print("asset                     edit   kind  front  D''<1e-3  covered   chamfer")
    print("\n".join(rows))
    assert not bad, "\n".join(bad)
