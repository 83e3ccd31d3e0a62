"""CVCS: 1 for a view against itself, and falls monotonically as the synthesized image is shifted."""
import numpy as np
import pytest

from conftest import ASSETS, require_shared
from gceval.metrics.cvcs import cross_view_consistency, cvcs


def test_cvcs_formula():
    a = np.zeros((4, 4, 3))
    b = np.full((4, 4, 3), 0.5)
    m = np.zeros((4, 4), bool)
    m[:2] = True
    assert cvcs(a, b, m) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="empty"):
        cvcs(a, b, np.zeros((4, 4), bool))
    with pytest.raises(ValueError, match="shapes"):
        cvcs(a, b[:2], m)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    require_shared()
    from gcdata.layout.render import AssetDir
    from gcdata.render import load_render_config, render_dataset

    out = tmp_path_factory.mktemp("cvcs")
    render_dataset([ASSETS / "garments/female_sportsuit01"], out,
                   load_render_config(None, {"resolution": 256, "spp": 16, "trajectories": ["zigzag"],
                                             "lighting": "uniform"}), show_progress=False)
    return AssetDir(out / "female_sportsuit01")


def test_cvcs_of_a_view_against_itself_is_one(rendered):
    v = rendered.views()[0]
    rgba = rendered.read_rgba(v.files)
    r = cross_view_consistency(rgba[..., :3], v.camera, rgba[..., :3], rendered.read_depth(v.files),
                               rendered.read_mask(v.files), v.camera)
    assert r["cvcs"] == pytest.approx(1.0, abs=1e-5) and r["known_pixels"] > 1000


def test_cvcs_drops_monotonically_with_shift(rendered):
    v0, v1 = rendered.views()[0], rendered.views()[1]
    obs = rendered.read_rgba(v0.files)[..., :3]
    target = rendered.read_rgba(v1.files)[..., :3]
    scores = []
    for shift in (0, 1, 2, 4, 8):
        shifted = np.roll(target, shift, axis=1)
        scores.append(cross_view_consistency(shifted, v1.camera, obs, rendered.read_depth(v0.files),
                                             rendered.read_mask(v0.files), v0.camera)["cvcs"])
    assert all(a > b for a, b in zip(scores, scores[1:])), scores
    assert scores[0] > 0.95
