"""The classical shape prior (the inflated silhouette) and its front taken from an estimated D_0 (``proxy_front``
d0): the proxy's front is that depth and is what the prior's projection into a view shows; its thickness stays the
inflation's."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from gcdata.camera import Intrinsics, orbit_camera
from gceval.completers import Anchor
from gceval.completers.classical import ShapeProxy, proxy_for


@pytest.fixture(scope="module")
def view():
    """A disc-and-bar silhouette seen by a camera 2.5 units from the origin, 64 px."""
    cam = orbit_camera(Intrinsics.from_fov(40.0, 64), 0.0, 0.0, 2.5)
    yy, xx = np.mgrid[:64, :64]
    mask = ((yy - 28) ** 2 + (xx - 32) ** 2 < 15 ** 2) | ((abs(xx - 32) < 4) & (yy > 30) & (yy < 56))
    rgba = np.zeros((64, 64, 4), np.float32)
    rgba[..., 0], rgba[..., 3] = 0.7, mask
    return cam, rgba, mask


def test_an_estimated_front_replaces_the_inflation_and_keeps_its_thickness(view):
    from gcdata.render.variant import setup_backend

    setup_backend()
    cam, rgba, mask = view
    inflated = ShapeProxy(rgba[..., :3], mask, cam)
    z0 = float(cam.world_to_camera(np.zeros((1, 3)))[0, 2])
    assert np.all(inflated.front_depth[mask] < z0 + 1e-6) and np.all(inflated.back_depth[mask] > z0 - 1e-6)
    # the inflation's own front given as D_0: the same solid (to float32 rounding)
    same = ShapeProxy(rgba[..., :3], mask, cam, front=inflated.front_depth)
    np.testing.assert_array_equal(same.front_depth, inflated.front_depth)
    np.testing.assert_allclose(same.back_depth, inflated.back_depth, atol=1e-6)
    # a D_0 whose left half lies 0.1 further back: the front is it, the thickness the inflation's, and the proxy
    # seen from the input camera shows that depth (a ray cast of its mesh, not the array itself)
    d0 = np.where(np.arange(64)[None, :] < 32, inflated.front_depth + 0.1, inflated.front_depth).astype(np.float32)
    shifted = ShapeProxy(rgba[..., :3], mask, cam, front=d0)
    np.testing.assert_array_equal(shifted.front_depth[mask], d0[mask])
    np.testing.assert_allclose((shifted.back_depth - shifted.front_depth)[mask],
                               (inflated.back_depth - inflated.front_depth)[mask], atol=1e-6)
    _, depth, hit = shifted.render(cam)
    inner = mask & hit & (np.abs(np.arange(64)[None, :] - 32) > 3)  # away from the step between the halves
    inner[:, [30, 31, 32, 33]] = False
    err = np.abs(depth - d0)[inner]
    left = inner & (np.arange(64)[None, :] < 28)
    assert np.median(err) < 0.01 and np.median(np.abs(depth - inflated.front_depth)[left]) > 0.09


def test_proxy_for_uses_d0_once_it_is_estimated(view):
    cam, rgba, mask = view
    anchor = Anchor(rgba, cam, seed=0, mask=mask)
    options = SimpleNamespace(proxy_front="d0", proxy_thickness=0.8, proxy_stride=2)
    before = proxy_for(anchor, options)  # a depth estimator's prior: D_0 is not known yet
    assert before is proxy_for(Anchor(rgba, cam, seed=0, mask=mask, cache=anchor.cache), None)
    anchor.depth = (before.front_depth + np.float32(0.05) * mask).astype(np.float32)
    after = proxy_for(anchor, options)
    assert after is not before and np.array_equal(after.front_depth, anchor.depth)
    assert proxy_for(anchor, SimpleNamespace(proxy_front="inflation")) is before  # inflation: D_0 is not used


def test_auto_keeps_the_inflation_for_its_own_front_and_takes_any_other_d0(view):
    """proxy_front auto (the default): the classical D_0 (the inflation's front) leaves the prior as it is, to the
    bit; a D_0 from elsewhere (learned, the oracle's) becomes its front."""
    from gceval.config import MethodOptions

    cam, rgba, mask = view
    options = MethodOptions()
    assert options.proxy_front == "auto"
    own = Anchor(rgba, cam, seed=0, mask=mask)
    inflated = proxy_for(own, options)
    own.depth = np.where(mask, inflated.front_depth, 0.0).astype(np.float32)
    assert proxy_for(own, options) is inflated
    other = Anchor(rgba, cam, seed=0, mask=mask)
    other.depth = (proxy_for(other, options).front_depth - np.float32(0.02) * mask).astype(np.float32)
    assert np.array_equal(proxy_for(other, options).front_depth, other.depth)
