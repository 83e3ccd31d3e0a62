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
    assert psnr(a, b) == pytest.approx(10 * np.log10(1 / mse), rel=1e-12)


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
    # an all-ones mask gives the full-frame value (up to the summation order)
    assert abs(ssim(a, b, np.ones(shape[:2], bool)) - ref) < 1e-9


def test_ssim_mask_is_mean_of_map_over_mask():
    a, b = _pair((64, 64, 3), 3)
    _, smap = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                    data_range=1.0, channel_axis=-1, full=True)
    m = np.zeros((64, 64), bool)
    m[10:40, 20:50] = True
    assert abs(ssim(a, b, m) - smap[m].mean()) < 1e-9


@pytest.mark.parametrize("background", ["white", "black", (0.25, 0.5, 0.75)])
def test_compositing_is_the_over_rule_bit_for_bit(background):
    """composite_over (channel by channel, for speed) gives the bits of the plain broadcast rule c*a + bg*(1-a)."""
    from gcdata.imageio import BACKGROUNDS, composite_over

    rgba = np.random.default_rng(3).integers(0, 256, (2, 37, 41, 4)).astype(np.float64) / 255.0
    bg = np.asarray(BACKGROUNDS[background] if isinstance(background, str) else background, np.float64)
    want = rgba[..., :3] * rgba[..., 3:4] + bg * (1.0 - rgba[..., 3:4])
    got = composite_over(rgba, background)
    assert got.dtype == np.float64 and got.shape == want.shape and np.array_equal(got, want)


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


@pytest.mark.parametrize("shape", [(64, 64, 3), (33, 47, 3), (97, 130, 3)])
def test_identical_images_are_exact_on_every_kernel(lp, shape):
    """The exactness contracts (LPIPS 0, PSNR inf) hold by construction: alone, in a batch, with a mask, on every
    OpenBLAS kernel (``make test-blas`` runs this file under two)."""
    a, b = _pair(shape, 12, noise=0.2)
    m = np.zeros(shape[:2], bool)
    m[5:25, 7:30] = True
    assert lp(a, a) == 0.0 and lp(b, b) == 0.0 and lp(a, a, m) == 0.0
    assert psnr(a, a) == float("inf") and psnr(a, a, m) == float("inf")
    got = lp.batch(np.stack([a, b, a, b, a]), np.stack([a, b, b, a, a]))
    assert got[0] == got[1] == got[4] == 0.0 and got[2] > 0.0
    assert got[2] == got[3]  # symmetric to the bit: the same features whichever side an image is on
    assert lp.batch(a[None].astype(np.float32), a[None].astype(np.float32))[0] == 0.0


def test_lpips_features_do_not_depend_on_the_batch(lp):
    """An image's features are the same bits alone, first or last in a batch (each image its own same-shaped GEMMs)."""
    a, b = _pair((97, 130, 3), 13, noise=0.3)
    alone = lp.features(a[None])
    first = lp.features(np.stack([a, b]))
    last = lp.features(np.stack([b, b, a]))
    for f0, f1, f2 in zip(alone, first, last):
        assert np.array_equal(f0[0], f1[0]) and np.array_equal(f0[0], f2[2])


def test_metrics_same_bits_whatever_the_thread_count(lp):
    """Same inputs, same bits: the work is split by the data's shape, never by the number of threads."""
    from threadpoolctl import threadpool_limits

    from gceval.metrics.parallel import BLAS

    a, b = _pair((150, 170, 3), 14, noise=0.2)
    m = np.zeros((150, 170), bool)
    m[20:120, 30:90] = True
    runs = []
    for threads in (1, 2, 3):
        with threadpool_limits(threads, user_api="blas"):
            assert BLAS._blas_threads() == threads  # the pool gets this many workers
            runs.append((lp(a, b), lp(a, b, m), ssim(a, b), ssim(a, b, m), lp.batch(np.stack([a, b]), np.stack([b, a]))))
    for r in runs[1:]:
        assert r[:4] == runs[0][:4] and np.array_equal(r[4], runs[0][4])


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


def test_lpips_weights_ship_in_the_package_with_their_sha256(tmp_path):
    """The packaged npz is what WEIGHTS.md and the loader say (sha256), the converter rewrites it byte for byte, and
    a missing or altered file is refused, naming it."""
    import hashlib
    import importlib.util

    from gceval.metrics.lpips import WEIGHTS_SHA256, LPIPSWeightsError, find_weights, load_weights

    path = find_weights()
    assert path.parent.name == "weights" and path.parent.parent.name == "metrics"
    data = path.read_bytes()
    assert hashlib.sha256(data).hexdigest() == WEIGHTS_SHA256
    assert WEIGHTS_SHA256 in (path.parent / "WEIGHTS.md").read_text()
    w = load_weights()
    assert [k.shape for k, _ in w["convs"]] == [(11, 11, 3, 64), (5, 5, 64, 192), (3, 3, 192, 384), (3, 3, 384, 256),
                                                (3, 3, 256, 256)]
    assert all(a.dtype == np.float32 for a in w["lins"]) and [len(a) for a in w["lins"]] == [64, 192, 384, 256, 256]
    script = Path(__file__).parents[1] / "benchmarks" / "convert_lpips_weights.py"
    spec = importlib.util.spec_from_file_location("convert_lpips_weights", script)
    convert = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(convert)
    with np.load(path) as z:
        assert convert.npz_bytes({k: z[k] for k in z.files}) == data  # same arrays -> same bytes
    altered = tmp_path / "altered.npz"
    altered.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))
    with pytest.raises(LPIPSWeightsError, match="altered.npz.*sha256"):
        load_weights(altered)
    with pytest.raises(LPIPSWeightsError, match="nothere.npz"):
        load_weights(tmp_path / "nothere.npz")
