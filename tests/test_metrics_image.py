import json
from pathlib import Path

import numpy as np
import pytest
from skimage.metrics import structural_similarity

from gcdata.imageio import read_rgb_float
from gceval.metrics import LPIPS, image_metrics, psnr, ssim

REF = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / "lpips"


@pytest.fixture(scope="module")
def lp():
    return LPIPS()


def _pair(shape=(64, 72, 3), seed=0, noise=0.1):
    r = np.random.default_rng(seed)
    a = r.random(shape)
    return a, np.clip(a + noise * r.standard_normal(shape), 0, 1)


def test_psnr_identical_is_inf_and_known_value():
    a, _ = _pair()
    assert psnr(a, a) == float("inf")
    b = np.clip(a + 0.1, 0, 1)
    mse = np.mean((a - b) ** 2)
    assert psnr(a, b) == pytest.approx(10 * np.log10(1 / mse), abs=1e-12)


def test_psnr_mask_uses_only_masked_pixels():
    a = np.zeros((16, 16, 3))
    b = a.copy()
    b[:8] = 0.5  # error only in the top half
    m = np.zeros((16, 16), bool)
    m[8:] = True
    assert psnr(a, b, m) == float("inf")
    assert psnr(a, b, ~m) == pytest.approx(10 * np.log10(1 / 0.25))


@pytest.mark.parametrize("shape,seed", [((64, 72, 3), 0), ((33, 47, 3), 1), ((128, 96, 3), 2)])
def test_ssim_matches_skimage_paper_settings(shape, seed):
    a, b = _pair(shape, seed)
    ref = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                data_range=1.0, channel_axis=-1)
    assert abs(ssim(a, b) - ref) < 1e-6
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    # an all-ones mask gives the full-frame value
    assert abs(ssim(a, b, np.ones(shape[:2], bool)) - ref) < 1e-12


def test_ssim_mask_is_mean_of_map_over_mask():
    a, b = _pair((64, 64, 3), 3)
    _, smap = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                    data_range=1.0, channel_axis=-1, full=True)
    m = np.zeros((64, 64), bool)
    m[10:40, 20:50] = True
    assert abs(ssim(a, b, m) - smap[m].mean()) < 1e-9


def test_bad_inputs_raise():
    a, b = _pair()
    with pytest.raises(ValueError, match="shape"):
        psnr(a, b[:10])
    c = a.copy()
    c[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ssim(c, b)
    with pytest.raises(ValueError, match="empty"):
        psnr(a, b, np.zeros(a.shape[:2], bool))


def test_lpips_reference_values(lp):
    if not REF.is_dir():
        pytest.skip(f"reference folder {REF} is missing (the shared/ checkout beside the repo)")
    exp = json.loads((REF / "expected.json").read_text())
    for pair in exp["pairs"]:
        a = read_rgb_float(REF / pair["a"])
        b = read_rgb_float(REF / pair["b"])
        assert abs(lp(a, b) - pair["lpips"]) <= pair["tolerance"], pair


def test_lpips_identical_zero_and_ordering(lp):
    a, b = _pair((64, 64, 3), 4, noise=0.05)
    _, c = _pair((64, 64, 3), 4, noise=0.3)
    assert lp(a, a) == 0.0
    assert 0 < lp(a, b) < lp(a, c)
    # batch == single calls; symmetric
    batch = lp.batch(np.stack([a, a]), np.stack([b, c]))
    assert np.allclose(batch, [lp(a, b), lp(a, c)], atol=1e-6)
    assert lp(a, b) == pytest.approx(lp(b, a), abs=1e-6)


def test_lpips_mask_all_ones_close_to_full_and_local(lp):
    a, b = _pair((64, 64, 3), 5, noise=0.0)
    b = a.copy()
    b[:, 32:] = 1.0 - b[:, 32:]  # change only the right half
    m = np.zeros((64, 64), bool)
    m[:, :16] = True
    full = lp(a, b)
    ones = lp(a, b, np.ones((64, 64), bool))
    assert abs(ones - full) < 0.05 * full  # upsampled-map mean vs spatial mean: close, not identical
    assert lp(a, b, m) < lp(a, b, ~m)


def test_image_metrics_records_options(lp):
    a, b = _pair((64, 64, 3), 6)
    r = image_metrics(a, b, background="black", lpips_model=lp)
    assert set(r) >= {"psnr", "ssim", "lpips", "options", "conventions"}
    assert r["options"]["background"] == "black" and r["options"]["resolution"] == [64, 64]
    assert r["options"]["region"] == "full_frame"


def test_lpips_winograd_matches_direct_im2col(lp):
    # the fast (Winograd) convolutions against plain im2col ones, on several sizes in a row (buffer reuse across
    # sizes whose padded buffers have the same shape: 64x72 then 33x47 once left stale activations in the border)
    for shape, seed in [((64, 72, 3), 7), ((33, 47, 3), 8), ((97, 130, 3), 9), ((64, 72, 3), 10)]:
        a, b = _pair(shape, seed, noise=0.2)
        fast = lp.batch(a[None], b[None])
        direct = lp.batch(a[None], b[None], direct=True)
        assert np.abs(fast - direct).max() < 1e-6
        for f, g in zip(lp.features(np.stack([a, b])), lp.features(np.stack([a, b]), direct=True)):
            assert f.shape == g.shape
            assert np.abs(f - g).max() <= 2e-5 * np.abs(g).max()


def test_ssim_matches_skimage_flat_and_large():
    # a large frame (several 64-px filter blocks, partial last block) with flat areas, where the variances are tiny
    r = np.random.default_rng(11)
    a = np.ones((200, 150, 3))
    a[40:160, 30:120] = r.random((120, 90, 3))
    b = np.clip(a + 0.002 * r.standard_normal(a.shape), 0, 1)
    ref = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                data_range=1.0, channel_axis=-1)
    assert abs(ssim(a, b) - ref) < 1e-9


@pytest.mark.parametrize("where", ["centre", "touching the border", "corner colours differ"])
def test_ssim_on_a_garment_over_a_background_equals_skimage(where):
    """The fast path (SSIM computed only around the content, 1 over the shared background) is exact."""
    rng = np.random.default_rng(5)
    a = np.ones((200, 240, 3))
    b = np.ones((200, 240, 3))
    r0, c0 = (60, 70) if where == "centre" else (0, 149)
    a[r0:r0 + 70, c0:c0 + 90] = rng.random((70, 90, 3))
    b[r0 + 2:r0 + 72, c0 + 1:c0 + 91] = rng.random((70, 90, 3))
    if where == "corner colours differ":
        b[0, 0] = 0.5
    ref = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0,
                                channel_axis=-1)
    assert ssim(a, b) == pytest.approx(ref, abs=1e-12)
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
