import numpy as np
import pytest
import trimesh

from gceval.metrics import chamfer, point_to_mesh_distance, sample_surface
from gceval.metrics.chamfer import point_triangle_distance2

TRI_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
TRI_F = np.array([[0, 1, 2]])


@pytest.mark.parametrize("p,d", [
    ((0.2, 0.2, 0.5), 0.5),                  # interior projection
    ((0.25, 0.25, -0.3), 0.3),               # interior, other side
    ((0.5, -0.4, 0.3), 0.5),                 # edge v0-v1: dy=0.4, dz=0.3
    ((-0.3, 0.5, 0.0), 0.3),                 # edge v0-v2, in plane
    ((1.0, 1.0, 0.0), np.sqrt(0.5)),         # hypotenuse edge
    ((-0.3, -0.4, 0.0), 0.5),                # vertex v0
    ((1.3, -0.4, 1.2), 1.3),                 # vertex v1: (0.3, 0.4, 1.2) -> 1.3
    ((0.0, 1.0, 0.0), 0.0),                  # on a vertex
])
def test_point_triangle_analytic(p, d):
    assert point_to_mesh_distance(np.array([p]), TRI_V, TRI_F)[0] == pytest.approx(d, abs=1e-12)


def test_degenerate_triangle_reduces_to_segment():
    a, b, c = (np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[2.0, 0, 0]]))
    d2 = point_triangle_distance2(np.array([[1.5, 1.0, 0.0]]), a, b, c)
    assert d2[0] == pytest.approx(1.0)


def _plane_dist_to_tris(p, tri):
    return np.sqrt(point_triangle_distance2(np.repeat(p[None], len(tri), 0), tri[:, 0], tri[:, 1], tri[:, 2]).min())


def test_sphere_samples_vs_icosphere_exact():
    mesh = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = d * rng.uniform(0.5, 1.5, size=(500, 1))  # inside and outside
    got = point_to_mesh_distance(p, mesh.vertices, mesh.faces)
    tri = mesh.vertices[mesh.faces]
    exact = np.array([_plane_dist_to_tris(q, tri) for q in p])  # brute force over every triangle
    assert np.abs(got - exact).max() < 1e-12
    # unit-sphere points: distance to the inscribed mesh is at most the sagitta of its largest face
    on = point_to_mesh_distance(d, mesh.vertices, mesh.faces)
    assert on.max() < 0.02 and on.min() >= 0


def test_vs_trimesh_closest_point_random():
    mesh = trimesh.creation.icosphere(subdivisions=4)
    mesh.vertices *= 1 + 0.2 * np.sin(3 * mesh.vertices[:, :1])
    rng = np.random.default_rng(1)
    p = sample_surface(mesh, 3000, rng) + rng.normal(scale=0.02, size=(3000, 3))
    ours = point_to_mesh_distance(p, mesh.vertices, mesh.faces)
    _, theirs, _ = trimesh.proximity.closest_point(mesh, p)
    # trimesh returns a real surface point, so its distance bounds ours from above; almost always equal
    assert np.all(ours <= theirs + 1e-9)
    assert np.mean(np.abs(ours - theirs) < 1e-9) > 0.95
    tri = mesh.vertices[mesh.faces]
    worst = np.argsort(ours - theirs)[:20]
    assert np.allclose(ours[worst], [_plane_dist_to_tris(q, tri) for q in p[worst]], atol=1e-12)


def test_big_triangles_mixed_with_small():
    # one huge triangle plus many tiny ones: the radius buckets must still give exact results
    rng = np.random.default_rng(2)
    small = trimesh.creation.icosphere(subdivisions=3)
    v = np.vstack([small.vertices * 0.1, [[-50, -50, 5], [50, -50, 5], [0, 50, 5]]])
    f = np.vstack([small.faces, [[len(small.vertices), len(small.vertices) + 1, len(small.vertices) + 2]]])
    p = rng.normal(size=(400, 3)) * 3
    got = point_to_mesh_distance(p, v, f)
    exact = np.array([_plane_dist_to_tris(q, v[f]) for q in p])
    assert np.abs(got - exact).max() < 1e-12


def test_sample_surface_seeded_and_on_surface():
    mesh = trimesh.creation.box()
    a = sample_surface(mesh, 1000, np.random.default_rng(5))
    b = sample_surface(mesh, 1000, np.random.default_rng(5))
    assert np.array_equal(a, b)
    assert point_to_mesh_distance(a, mesh.vertices, mesh.faces).max() < 1e-12
    with pytest.raises(TypeError):
        sample_surface(mesh, 10, 5)


def test_chamfer_identical_and_symmetric():
    mesh = trimesh.creation.icosphere(subdivisions=3)
    r = chamfer((mesh.vertices, mesh.faces), mesh, samples=5000, rng=np.random.default_rng(0))
    assert r["chamfer"] < 1e-12 and r["fscore"] == 1.0
    big = trimesh.creation.icosphere(subdivisions=3)
    big.vertices *= 1.1
    r1 = chamfer(big, mesh, samples=20000, rng=np.random.default_rng(0))
    r2 = chamfer(mesh, big, samples=20000, rng=np.random.default_rng(0))
    assert r1["pred_to_gt"] == pytest.approx(r2["gt_to_pred"], rel=0.02)
    assert r1["chamfer"] == pytest.approx(r2["chamfer"], rel=0.02)
    assert 0.09 < r1["chamfer"] < 0.101
    assert r1["fscore"] == 0.0


def test_chamfer_points_offset_plane():
    # GT: unit square at z=0; prediction: points at z=0.005 over it -> pred_to_gt exactly 0.005
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    g = np.stack(np.meshgrid(np.linspace(0, 1, 101), np.linspace(0, 1, 101)), -1).reshape(-1, 2)
    pts = np.c_[g, np.full(len(g), 0.005)]
    r = chamfer(pts, (v, f), samples=20000, rng=np.random.default_rng(3), threshold=0.01)
    assert r["pred_to_gt"] == pytest.approx(0.005, abs=1e-12)
    assert 0.005 <= r["gt_to_pred"] < 0.0065
    assert r["fscore"] == 1.0 and r["pred_kind"] == "points"


def test_far_and_central_points_exact():
    # points far outside and near the centre of an open, bumpy sphere: many triangles are nearly equidistant, so
    # the ball-query stage does the work; compare with brute force over every triangle
    mesh = trimesh.creation.icosphere(subdivisions=3)
    v = mesh.vertices * (1 + 0.1 * np.sin(4 * mesh.vertices[:, :1]))
    f = mesh.faces[: len(mesh.faces) * 3 // 4]
    rng = np.random.default_rng(4)
    p = np.vstack([rng.uniform(-4, 4, size=(150, 3)), rng.normal(scale=0.05, size=(50, 3))])
    got = point_to_mesh_distance(p, v, f)
    exact = np.array([_plane_dist_to_tris(q, v[f]) for q in p])
    assert np.abs(got - exact).max() < 1e-12
