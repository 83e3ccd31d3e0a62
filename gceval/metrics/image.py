"""PSNR and SSIM on RGB images in [0, 1], optionally restricted to a mask.

Conventions (written into every result by :func:`gceval.metrics.image_metrics`):

* Inputs are float arrays (H, W, 3) with values in [0, 1] (sRGB values as stored in the PNG, already composited over
  the background colour); ``data_range`` is 1.
* PSNR = 10 log10(1 / MSE), MSE averaged over all pixels and the three channels (or over the masked pixels and the
  three channels). Identical images (MSE = 0) give ``inf``.
* SSIM follows Wang et al. 2004 exactly as scikit-image's "paper settings":
  ``structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0,
  channel_axis=-1)``: an 11x11 Gaussian window (sigma 1.5, truncate 3.5), K1 = 0.01, K2 = 0.03, population
  (co)variances, 'reflect' borders, the SSIM map averaged per channel over the frame minus a 5-pixel border (as
  scikit-image crops it), then averaged over channels. With a mask the SSIM map is averaged over the masked pixels
  inside that same cropped frame (an all-ones mask gives the full-frame value). The filtering is done here on all
  channels and moments at once as float64 banded matmuls (see ``_filtered_moments``) and agrees with scikit-image
  to ~1e-12.
"""
from __future__ import annotations

import threading

import numpy as np

from .parallel import BLAS

SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5
SSIM_K1 = 0.01
SSIM_K2 = 0.03
SSIM_RADIUS = int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5)  # 5 -> an 11x11 window
SSIM_CONVENTION = (
    "SSIM (Wang et al. 2004): Gaussian window sigma=1.5 (11x11), K1=0.01, K2=0.03, population covariance, "
    "data_range=1, reflect borders, per-channel mean over the frame cropped by 5 px then averaged over RGB "
    "(= skimage structural_similarity paper settings); with a mask: mean of the SSIM map over the mask within that crop"
)
PSNR_CONVENTION = "PSNR = 10*log10(1/MSE), data_range=1, MSE over RGB (over masked pixels with a mask); identical -> inf"


def check_image(x, name: str = "image") -> np.ndarray:
    """Validate a float RGB image (H, W, 3) in [0, 1]; return it as float64. Raises ValueError naming ``name``."""
    a = np.asarray(x)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"{name}: expected an RGB image of shape (H, W, 3), got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"{name}: expected a numeric image, got dtype {a.dtype}")
    a = a.astype(np.float64, copy=False)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    if a.min() < 0.0 or a.max() > 1.0:
        raise ValueError(f"{name}: values must lie in [0, 1] (got [{a.min():.4g}, {a.max():.4g}])")
    return a


def check_pair(a, b, names=("a", "b")):
    a = check_image(a, names[0])
    b = check_image(b, names[1])
    if a.shape != b.shape:
        raise ValueError(f"{names[1]}: shape {b.shape} differs from {names[0]}'s shape {a.shape}")
    return a, b


def check_mask(mask, shape, name: str = "mask") -> np.ndarray:
    """A boolean (H, W) mask for images of ``shape``; must select at least one pixel."""
    m = np.asarray(mask)
    if m.ndim == 3 and m.shape[2] == 1:
        m = m[..., 0]
    if m.ndim != 2:
        raise ValueError(f"{name}: expected a single-channel (H, W) mask, got shape {m.shape}")
    if m.shape != tuple(shape[:2]):
        raise ValueError(f"{name}: shape {m.shape} differs from the image size {tuple(shape[:2])}")
    if m.dtype != bool:
        m = m.astype(np.float64)
        if not np.all(np.isfinite(m)):
            raise ValueError(f"{name}: contains NaN or infinite values")
        m = m > 0.5
    if not m.any():
        raise ValueError(f"{name}: the mask is empty (selects no pixel)")
    return m


def psnr(a, b, mask=None) -> float:
    """PSNR in dB of two RGB images in [0, 1]; ``inf`` for identical images (over the mask, if given)."""
    a, b = check_pair(a, b)
    se = np.square(a - b)
    if mask is not None:
        m = check_mask(mask, a.shape)
        mse = float(se[m].mean())
    else:
        mse = float(se.mean())
    if mse == 0.0:
        return float("inf")
    return float(10.0 * np.log10(1.0 / mse))


def _gauss_taps() -> np.ndarray:
    """The 11 Gaussian taps of scipy.ndimage.gaussian_filter(sigma=1.5, truncate=3.5) (what skimage uses)."""
    x = np.arange(-SSIM_RADIUS, SSIM_RADIUS + 1, dtype=np.float64)
    w = np.exp(-0.5 * (x / SSIM_SIGMA) ** 2)
    return w / w.sum()


_BLOCK = 64
_WS = threading.local()  # per-thread reusable buffers (fresh 30 MB arrays cost page faults on every call)


def _buf(name: str, shape) -> np.ndarray:
    d = _WS.__dict__
    b = d.get(name)
    if b is None or b.shape != tuple(shape):
        b = d[name] = np.empty(shape)
    return b


_TAPS = _gauss_taps()
# Banded Toeplitz block: out[j] = sum_k taps[k] in[j + k] for 64 outputs from 74 inputs.
_TOEPLITZ = np.zeros((_BLOCK + 2 * SSIM_RADIUS, _BLOCK))
for _j in range(_BLOCK):
    _TOEPLITZ[_j:_j + 2 * SSIM_RADIUS + 1, _j] = _TAPS


def _filtered_moments(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Gaussian-filtered a, b, a*a, b*b, a*b ('reflect' borders), laid out (H, 15, W): moment-major, then channel.

    The separable filter is done as float64 matmuls with a banded Toeplitz block (64 outputs from 74 inputs) on the
    symmetric-padded stack: rows first on the (H+10, 15*(W+10)) matrix, then columns on the (H*15, W+10) one, so
    both passes are a few large GEMMs and no transposes are needed."""
    r = SSIM_RADIUS
    h, w, c = a.shape
    hp, wp = h + 2 * r, w + 2 * r
    # scipy's 'reflect' (d c b a | a b c d) is numpy's 'symmetric'; products of reflected images = reflected products
    s = _buf("s", (hp, 5 * c, wp))
    pa = np.pad(a, ((r, r), (r, r), (0, 0)), mode="symmetric").transpose(0, 2, 1)
    pb = np.pad(b, ((r, r), (r, r), (0, 0)), mode="symmetric").transpose(0, 2, 1)
    s[:, 0:c] = pa
    s[:, c:2 * c] = pb
    np.multiply(s[:, 0:c], s[:, 0:c], out=s[:, 2 * c:3 * c])
    np.multiply(s[:, c:2 * c], s[:, c:2 * c], out=s[:, 3 * c:4 * c])
    np.multiply(s[:, 0:c], s[:, c:2 * c], out=s[:, 4 * c:5 * c])
    rows = s.reshape(hp, -1)
    t = _buf("t", (h, 5 * c * wp))
    cols = t.reshape(h * 5 * c, wp)
    out = np.empty((h * 5 * c, w))  # returned: not a reused buffer

    def hjob(i, nb):
        return lambda: np.matmul(_TOEPLITZ[:nb + 2 * r, :nb].T, rows[i:i + nb + 2 * r], out=t[i:i + nb])

    def wjob(j, nb):
        return lambda: np.matmul(cols[:, j:j + nb + 2 * r], _TOEPLITZ[:nb + 2 * r, :nb], out=out[:, j:j + nb])

    with BLAS():  # the blocks as single-threaded GEMMs on a thread pool, split by size alone (gceval.metrics.parallel)
        BLAS.run([hjob(i, min(_BLOCK, h - i)) for i in range(0, h, _BLOCK)])
        BLAS.run([wjob(j, min(_BLOCK, w - j)) for j in range(0, w, _BLOCK)])
    return out.reshape(h, 5 * c, w)


def ssim_map(a, b) -> np.ndarray:
    """The per-pixel, per-channel SSIM map (H, W, 3) with the paper settings (see module doc)."""
    a, b = check_pair(a, b)
    if min(a.shape[:2]) < 2 * SSIM_RADIUS + 1:
        raise ValueError(f"images of size {a.shape[:2]} are smaller than the 11x11 SSIM window")
    C1 = (SSIM_K1 * 1.0) ** 2
    C2 = (SSIM_K2 * 1.0) ** 2
    c = a.shape[2]
    f = _filtered_moments(a, b)
    ux, uy, uxx, uyy, uxy = (f[:, i * c:(i + 1) * c] for i in range(5))
    uxuy = ux * uy
    ux2 = ux * ux
    uy2 = uy * uy
    num = 2 * uxuy + C1            # A1
    num *= 2 * (uxy - uxuy) + C2   # A1 * A2
    den = ux2 + uy2 + C1           # B1
    den *= (uxx - ux2) + (uyy - uy2) + C2  # B1 * B2
    num /= den
    return num.transpose(0, 2, 1)  # (H, W, 3) view of the (H, 3, W) result


def _content_box(a: np.ndarray, b: np.ndarray) -> tuple[int, int, int, int] | None:
    """(r0, r1, c0, c1): the rows and columns that hold anything but one colour both images share at their top-left
    corner (the background of a composited render), or None when the corners differ."""
    c = a[0, 0]
    if not np.array_equal(c, b[0, 0]):
        return None
    content = np.any(a != c, axis=2) | np.any(b != c, axis=2)
    rows, cols = np.nonzero(content.any(axis=1))[0], np.nonzero(content.any(axis=0))[0]
    if len(rows) == 0:
        return 0, 0, 0, 0
    return int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1


def ssim(a, b, mask=None) -> float:
    """SSIM of two RGB images in [0, 1] (Wang et al. 2004, scikit-image paper settings; see module doc).

    Where both images are one shared colour (the background around a garment), every 11x11 window is constant
    and equal in both, so the SSIM map there is exactly 1: the map is computed only on the content's bounding box
    grown by two window radii (whose outer ring is background in both images, so 'reflect' padding at the crop
    sees what the full frame would), and the rest of the frame counts as 1."""
    a, b = check_pair(a, b)
    r = SSIM_RADIUS
    h, w = a.shape[:2]
    box = _content_box(a, b) if mask is None else None
    if box is not None:
        r0, r1, c0, c1 = box
        if r1 == r0:
            return 1.0  # the same single colour
        r0, c0 = max(r0 - 2 * r, 0), max(c0 - 2 * r, 0)
        r1, c1 = min(r1 + 2 * r, h), min(c1 + 2 * r, w)
        if (r1 - r0) * (c1 - c0) < 0.8 * h * w and min(r1 - r0, c1 - c0) >= 2 * r + 1:
            s = ssim_map(a[r0:r1, c0:c1], b[r0:r1, c0:c1])
            # frame pixels (the 5-px border cropped away, as scikit-image does) that the box covers
            fr0, fr1, fc0, fc1 = max(r0, r), min(r1, h - r), max(c0, r), min(c1, w - r)
            inner = s[fr0 - r0:fr1 - r0, fc0 - c0:fc1 - c0]
            n = (h - 2 * r) * (w - 2 * r)
            per_channel = [(inner[..., ch].sum() + (n - inner.shape[0] * inner.shape[1])) / n
                           for ch in range(s.shape[2])]
            return float(np.mean(per_channel))
    s = ssim_map(a, b)
    crop = s[r:-r, r:-r]
    if mask is None:
        return float(np.mean([crop[..., c].mean() for c in range(crop.shape[2])]))
    m = check_mask(mask, s.shape)[r:-r, r:-r]
    if not m.any():
        raise ValueError("mask: selects no pixel inside the SSIM frame (all masked pixels lie in the 5-px border)")
    return float(crop[m].mean(axis=0).mean())
