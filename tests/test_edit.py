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
        for seed in range(4):
            e = draw_edit(a, r, cam, np.random.default_rng(seed), "part")
            labels = face_components(faces) if e.region["source"] == "component" else part_of_face
            members = np.flatnonzero(labels == e.region["label"])
            assert np.array_equal(np.sort(members), e.removed), f"{name} seed {seed}"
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
