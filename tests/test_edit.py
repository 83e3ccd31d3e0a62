"""Edits (issue 11, first part): a region of the garment drawn in the frontal view and removed, leaving G'."""
import numpy as np
import pytest

from conftest import ASSETS

from gcdata.errors import AssetError

OUTFITS = ["garments/female_casualsuit01/female_casualsuit01.obj", "garments/male_casualsuit01/male_casualsuit01.obj"]


def _setup(path):
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.exchange import load_asset
    from gcdata.normalize import normalization_matrix
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.render.variant import choose_variant

    choose_variant()
    a = load_asset(path)
    a = a.transformed(normalization_matrix(a)[0])
    return a, SceneRenderer(a, RenderSettings(spp=2)), orbit_camera(Intrinsics.from_fov(40.0, 192), 0.0, 0.0, 2.0)


@pytest.fixture(scope="module")
def garments(tmp_path_factory):
    from gcdata.samples import write_samples

    paths = [write_samples(tmp_path_factory.mktemp("samples"), names=["tshirt"])[0]]
    paths += [ASSETS / p for p in OUTFITS if (ASSETS / p).is_file()]  # without ../shared: the sample alone
    return {p.stem: _setup(p) for p in paths}


def _triples(asset, faces=None):
    v, f, _ = asset.merged()
    f = f if faces is None else f[faces]
    return {tuple(np.round(v[t], 9).ravel()) for t in f}


@pytest.mark.parametrize("kind", ["part", "local"])
def test_g_prime_and_the_removed_faces_are_the_garment(garments, kind):
    from gcdata.simulate.edit import draw_edit, remove_faces

    for name, (a, r, cam) in garments.items():
        for seed in range(3):
            e = draw_edit(a, r, cam, np.random.default_rng(seed), kind)
            g = remove_faces(a, e.removed)
            kept, gone, whole = _triples(g), _triples(a, e.removed), _triples(a)
            assert kept.isdisjoint(gone) and kept | gone == whole, f"{name} {kind} seed {seed}"
            assert len(e.removed) > 0 and 0.02 <= e.visible_fraction <= 0.45


def test_part_edit_removes_every_face_of_the_part(garments):
    from gcdata.simulate.edit import draw_edit, face_components, remove_faces

    for name, (a, r, cam) in garments.items():
        _, faces, part_of_face = a.merged()
        for seed in range(6):
            e = draw_edit(a, r, cam, np.random.default_rng(seed), "part")
            labels = part_of_face if e.region["source"] == "material" else face_components(faces)
            members = np.flatnonzero(labels == e.region["label"])
            if e.region["source"] == "cut":  # every face of the component beyond the plane
                v = a.merged()[0]
                t = (v[faces[members]].mean(axis=1) - e.region["centre"]) @ np.asarray(e.region["axis"])
                members = members[t * e.region["side"] > e.region["offset"]]
            assert np.array_equal(np.sort(members), e.removed), f"{name} seed {seed} {e.region['source']}"
            assert _triples(remove_faces(a, e.removed)).isdisjoint(_triples(a, members))


def test_local_edit_cuts_through_the_cloth_and_spares_what_lies_farther_behind(garments):
    """Removed: surfaces within the thickness behind the first hit of the region's rays; surfaces the rays meet only
    farther behind (the back of a shirt behind its front) survive."""
    from gcdata.simulate.edit import draw_edit

    for name, (a, r, cam) in garments.items():
        e = draw_edit(a, r, cam, np.random.default_rng(7), "local")
        hits, dist = r.face_hits(cam, layers=4)
        cx, cy = e.region["centre_px"]
        rx, ry = e.region["semi_axes_px"]
        c, s = np.cos(e.region["angle_rad"]), np.sin(e.region["angle_rad"])
        yy, xx = np.mgrid[0:cam.height, 0:cam.width]
        u, v = ((xx - cx) * c + (yy - cy) * s) / rx, (-(xx - cx) * s + (yy - cy) * c) / ry
        inside = (u * u + v * v <= 1.0) & (hits[0] >= 0)
        near = (hits[:, inside] >= 0) & (dist[:, inside] <= dist[0][inside][None] + e.region["thickness"])
        far = (hits[:, inside] >= 0) & ~near
        within, beyond = set(hits[:, inside][near].tolist()), set(hits[:, inside][far].tolist())
        removed = set(e.removed.tolist())
        assert removed == within, name
        only_beyond = beyond - within
        assert only_beyond and removed.isdisjoint(only_beyond), f"{name}: {len(only_beyond)} faces only farther behind"


def test_removed_surface_never_shows_in_g_prime(garments):
    """At the frontal view and two others: where the full garment shows removed surface, G' shows background or
    something behind it; everywhere else G' shows the same surface at the same depth."""
    from gcdata.camera import Intrinsics, orbit_camera
    from gcdata.render.scene import RenderSettings, SceneRenderer
    from gcdata.simulate.edit import draw_edit, edit_region_mask, remove_faces

    for name, (a, r, cam) in garments.items():
        for kind in ("part", "local"):
            e = draw_edit(a, r, cam, np.random.default_rng(3), kind)
            rg = SceneRenderer(remove_faces(a, e.removed), RenderSettings(spp=2))
            for view in (cam, orbit_camera(Intrinsics.from_fov(40.0, 192), 60.0, 20.0, 2.0),
                         orbit_camera(Intrinsics.from_fov(40.0, 192), -120.0, 0.0, 2.0)):
                region = edit_region_mask(r, view, e.removed)
                d_full, m_full = r.render_geometry(view)[:2]
                d_edit, m_edit = rg.render_geometry(view)[:2]
                assert np.all(~m_edit[region] | (d_edit[region] > d_full[region] + 1e-5)), f"{name} {kind}"
                rest = m_full & ~region
                assert np.all(m_edit[rest]) and np.abs(d_edit[rest] - d_full[rest]).max() < 1e-5, f"{name} {kind}"


def test_same_generator_same_edit_and_bounds_are_enforced(garments):
    from gcdata.simulate.edit import EditSettings, draw_edit

    a, r, cam = garments["tshirt"]
    e1 = draw_edit(a, r, cam, np.random.default_rng(11), "local")
    e2 = draw_edit(a, r, cam, np.random.default_rng(11), "local")
    assert np.array_equal(e1.removed, e2.removed) and e1.record() == e2.record()
    # a part showing under 10% of the front view is redrawn, the reason recorded; no acceptable draw names the file
    e = draw_edit(a, r, cam, np.random.default_rng(1), "part", EditSettings(min_visible_fraction=0.1))
    assert e.visible_fraction >= 0.1 and e.redraws and all("outside" in why for why in e.redraws)
    with pytest.raises(AssetError, match="tshirt"):
        draw_edit(a, r, cam, np.random.default_rng(0), "local", EditSettings(max_visible_fraction=1e-4, max_draws=3))


# -- editing pairs ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def joint(tmp_path_factory):
    """The embedded samples rendered at 128 px and simulated with --task recon,edit."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.samples import write_samples
    from gcdata.simulate import load_simulate_config, simulate_dataset

    root = tmp_path_factory.mktemp("joint")
    write_samples(root / "assets")
    s = render_dataset([root / "assets"], root / "render", load_render_config(None, {"resolution": 128, "spp": 8}),
                       show_progress=False)
    assert s.ok, s.text()
    cfg = load_simulate_config(None, {"task": "recon,edit", "report_samples": 20000})
    sim = simulate_dataset(root / "render", root / "pairs", cfg, show_progress=False)
    assert sim.ok, sim.text()
    return root, cfg, sim


def test_joint_index_holds_both_kinds(joint):
    from gcdata.dataset import PairDataset
    from gcdata.layout.pairs import PairsDir

    root, cfg, sim = joint
    lines = PairsDir(root / "pairs").read_index()
    for aid in sim.results:
        mine = [l for l in lines if l["asset"] == aid]
        assert sum(l["task"] == "recon" for l in mine) == 9
        assert sorted({l["edit"] for l in mine if l["task"] == "edit"}) == ["e0", "e1"]
        assert sum(l["task"] == "edit" for l in mine) == 9 * cfg.edits
    for l in lines:
        if l["task"] == "edit":
            assert (root / "pairs" / l["edit_mask"]).is_file() and l["edit_kind"] in ("part", "local")
    both, edits = PairDataset(root / "pairs"), PairDataset(root / "pairs", task="edit")
    assert len(edits) == sum(l["task"] == "edit" for l in lines) and len(both) == len(lines)
    e, r = edits[0], both[0]
    assert sorted(e) == sorted(r) and e["edit"] == "e0" and e["edit_mask"].any() and not r["edit_mask"].any()


def test_edit_conditions_merge_the_known_garment_by_depth(joint):
    """Per edit step: G''s known observation (its render outside the edit region) is known in I''; where I'' shows
    G''s depth it shows G''s colour; nowhere is I'' behind G' (the nearer wins); D'' agrees with the ground-truth depth
    within 1e-3 on >= 98% of its known pixels at these 128 px (the goal, >= 99%, is checked at 512 px on the shared
    outfits in test_simulate: the warped cloud's silhouette pixels weigh 4x more here)."""
    from gcdata.imageio import read_exr_channel, read_png
    from gcdata.layout.pairs import PairsDir

    root, _, _ = joint
    pairs = root / "pairs"
    for l in (l for l in PairsDir(pairs).read_index() if l["task"] == "edit"):
        edir = pairs / l["asset"] / "edits" / l["edit"] / "known"
        g_rgb = read_png(edir / "rgb" / f"{l['view']}.png")[..., :3]
        g_depth = read_exr_channel(edir / "depth" / f"{l['view']}.exr", "Z")
        region = read_png(pairs / l["edit_mask"]) > 127
        g_known = (read_png(edir / "mask" / f"{l['view']}.png") > 127) & ~region
        rgba = read_png(pairs / l["warped_rgb"])
        depth = read_exr_channel(pairs / l["warped_depth"], "Z")
        known = read_png(pairs / l["known_mask"]) > 127
        where = f"{l['asset']} {l['edit']} step {l['step']}"
        assert np.all(known[g_known]), where
        assert np.all(depth[g_known] <= g_depth[g_known] + 1e-6), where
        same = g_known & (depth == g_depth)
        assert same.sum() >= 0.9 * g_known.sum() and np.array_equal(rgba[same, :3], g_rgb[same]), where
        gt = read_exr_channel(pairs / l["target_depth"], "Z")
        assert np.mean(np.abs(depth[known] - gt[known]) < 1e-3) >= 0.98, where


def test_edits_resume_one_at_a_time_with_the_same_bytes(joint, tmp_path):
    import shutil

    from gcdata.config import to_dict
    from gcdata.simulate import load_simulate_config, simulate_dataset

    root, cfg, _ = joint
    pairs = tmp_path / "pairs"
    shutil.copytree(root / "pairs", pairs)
    e1 = pairs / "tshirt" / "edits" / "e1"
    before = {p.relative_to(e1): p.read_bytes() for p in e1.rglob("*") if p.is_file()}
    e0_marker = (pairs / "tshirt" / "edits" / "e0" / "edit.json").stat().st_mtime_ns
    shutil.rmtree(e1)
    (pairs / "tshirt" / "meta.json").unlink()  # as if killed before the asset finished
    s = simulate_dataset(root / "render", pairs, cfg, show_progress=False)
    assert s.ok and s.done == ["tshirt"], s.text()
    after = {p.relative_to(e1): p.read_bytes() for p in e1.rglob("*") if p.is_file()}
    assert after.keys() == before.keys() and all(after[k] == before[k] for k in before), "e1 redone differently"
    assert (pairs / "tshirt" / "edits" / "e0" / "edit.json").stat().st_mtime_ns == e0_marker, "e0 was redone"
    # a half-written edit (no marker) is cleared and redone; the edits of an edit-only run are the joint run's
    (e1 / "edit.json").unlink()
    (e1 / "region" / "leftover.png").write_bytes(b"x")
    (pairs / "tshirt" / "meta.json").unlink()
    s = simulate_dataset(root / "render", pairs, load_simulate_config(None, {**to_dict(cfg), "task": "edit"}),
                         show_progress=False)
    assert s.ok and not (e1 / "region" / "leftover.png").exists(), s.text()
    assert (pairs / "tshirt" / "edits" / "e0" / "edit.json").stat().st_mtime_ns == e0_marker, "e0 redone for --task edit"
    assert {p.relative_to(e1): p.read_bytes() for p in e1.rglob("*") if p.is_file()} == before


def test_edit_preview_shows_the_edit(joint, tmp_path):
    from gcdata.imageio import read_png
    from gcdata.preview import contact_sheet

    root, _, _ = joint
    out = contact_sheet(root / "pairs" / "trousers", tmp_path / "e0.png", edit="e0")
    im = read_png(out)
    assert im.shape[0] > 9 * 192 and im.std() > 10
    with pytest.raises(Exception, match="no edit e7"):
        contact_sheet(root / "pairs" / "trousers", tmp_path / "x.png", edit="e7")


def test_edit_share_thins_the_joint_index(joint, tmp_path):
    from gcdata.layout.pairs import PairsDir

    root, _, _ = joint
    pairs = PairsDir(root / "pairs")
    full = pairs.write_index()
    assert full["edit"] == 2 * full["recon"]  # 2 edits per asset: 2/3 of the pairs
    half = pairs.write_index(edit_share=0.5, seed=0)
    assert half["recon"] == full["recon"] and abs(half["edit"] / (half["edit"] + half["recon"]) - 0.5) < 0.12
    assert pairs.write_index(edit_share=0.5, seed=0) == half  # the same lines again
    few = pairs.write_index(edit_share=0.2)
    assert few["recon"] == full["recon"] and few["edit"] < half["edit"]
    pairs.write_index()  # as the fixture made it, for the tests after this one
