"""Point cloud -> mesh (gceval.meshing): the colour subdivision keeps Poisson's surface and gives every vertex its
nearest point's colour; the defaults of the reference pipeline and of the evaluator's meshing."""
from __future__ import annotations

import numpy as np

from gceval.config import MethodOptions
from gceval.meshing import MESHING_DEFAULTS, meshing_settings, poisson_mesh


def _sphere(n: int = 4000, seed: int = 0):
    p = np.random.default_rng(seed).normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    colors = np.where(p[:, :1] > 0, [[0.9, 0.1, 0.1]], [[0.1, 0.2, 0.9]]) * (0.6 + 0.4 * (p[:, 2:3] > 0))
    return p * 0.4, p.copy(), colors


def test_colour_subdivision_keeps_the_surface_and_takes_the_nearest_points_colour():
    pts, nrm, col = _sphere()
    plain = poisson_mesh(pts, nrm, col, depth=6)
    split = poisson_mesh(pts, nrm, col, depth=6, color_subdivisions=1)
    assert len(split.faces) == 4 * len(plain.faces)  # each face into four
    # the same surface: every vertex of the plain mesh is a vertex of the split one, the new ones lie on its edges
    d = np.linalg.norm(split.vertices[:, None, :] - plain.vertices[None, :: max(1, len(plain.vertices) // 200)], axis=2)
    assert np.all(d.min(axis=0) < 1e-9)
    radius = np.linalg.norm(split.vertices, axis=1)
    assert abs(np.median(radius) - 0.4) < 0.02
    # each vertex's colour is its nearest input point's (brute force here, a k-d tree there)
    probe = split.vertices[:: max(1, len(split.vertices) // 300)]
    nearest = np.argmin(np.linalg.norm(probe[:, None, :] - pts[None], axis=2), axis=1)
    got = split.colors[:: max(1, len(split.vertices) // 300)]
    assert np.allclose(got, col[nearest]), np.abs(got - col[nearest]).max()
    # Poisson's own colours are blends (no vertex is exactly a point's colour on the red/blue border)
    assert len(np.unique(np.round(split.colors, 6), axis=0)) <= 4 < len(np.unique(np.round(plain.colors, 6), axis=0))


def test_meshing_defaults_of_completed_and_exact_clouds():
    """`ours` meshes its completed clouds at depth 8 with a colour subdivision; the oracle (every completer the ground
    truth's, an exact cloud) and the evaluator (a point-only method's cloud) at depth 9; given keys set both."""
    from gceval.methods import METHODS

    o = MethodOptions()
    assert meshing_settings(o, "completed") == MESHING_DEFAULTS["completed"] == {"depth": 8, "color_subdivisions": 1}
    assert meshing_settings(o, "fine") == MESHING_DEFAULTS["fine"] == {"depth": 9, "color_subdivisions": 0}
    given = MethodOptions(poisson_depth=6, color_subdivisions=2)
    assert meshing_settings(given, "completed") == meshing_settings(given, "fine") == {"depth": 6,
                                                                                        "color_subdivisions": 2}
    depth = lambda name, **kw: METHODS.build(name, MethodOptions(**kw)).describe()["poisson"]["depth"]
    assert depth("ours") == 8 and depth("oracle") == 9 and depth("ours", completer="oracle") == 9
    assert depth("ours", completer="oracle", image_completer="classical") == 8  # one completer guesses: completed
