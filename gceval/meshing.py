"""Point cloud -> coloured mesh: Screened Poisson surface reconstruction (pymeshlab), then the cleaning the
reference pipeline does -- trimming the surface Poisson invents away from the points, and removing floating
components. Point colours are carried to the vertices by the reconstruction itself.

Trimming: a vertex is invented when no input point lies within ``trim_distance`` median point spacings of it
(default 3). Poisson's own density estimate (``density_trim``: drop that fraction of the lowest-density vertices,
default 0) is kept as an option: on the toolkit's clouds, whose density varies with the viewing angle of each
view, an 8% density trim also cut holes into real, sparsely sampled surface (female_casualsuit02, oracle:
reconstruction PSNR 25.2 dB with it, 29.9 dB with the distance trim; Chamfer equal).
"""
from __future__ import annotations

import numpy as np

from gcdata.errors import GcdataError

from .types import ColoredMesh

NORMAL_NEIGHBOURS = 10  # points whose plane fit gives a normal where none are given


class MeshingError(GcdataError):
    """A point cloud Screened Poisson cannot turn into a surface (too few points, no usable normals, nothing left)."""


def poisson_mesh(points: np.ndarray, normals: np.ndarray | None, colors: np.ndarray | None, depth: int = 9,
                 iters: int = 8, trim_distance: float = 3.0, density_trim: float = 0.0,
                 min_component_fraction: float = 0.02, color_subdivisions: int = 0) -> ColoredMesh:
    """Screened Poisson (octree ``depth``, ``iters`` solver iterations per level) of oriented, coloured points;
    vertices farther than ``trim_distance`` median point spacings from every point removed (0: off), and the lowest
    ``density_trim`` fraction of Poisson's density; components with fewer faces than ``min_component_fraction`` of
    the largest removed. Normals are estimated (10 neighbours) where not given. ``color_subdivisions`` > 0: the mesh
    is split that many times (midpoints; the same surface, 4x the faces each time) and every vertex takes the colour
    of its nearest input point, so a coarser octree keeps the colours' detail (0: Poisson's own vertex colours).
    MeshingError (one line) when no surface can be made: fewer than 10 points, normals all zero, or nothing left
    after trimming."""
    import pymeshlab
    from scipy.spatial import cKDTree

    points = np.asarray(points, np.float64)
    if len(points) < NORMAL_NEIGHBOURS:
        raise MeshingError(f"{len(points)} point(s): Screened Poisson needs at least {NORMAL_NEIGHBOURS} to mesh")
    if normals is not None:
        length = np.linalg.norm(np.asarray(normals, np.float64), axis=1)
        if not np.any(length > 1e-12):
            raise MeshingError(f"every one of the {len(points)} point normals is zero (give unit normals, or none to "
                               "have them estimated)")
    ms = pymeshlab.MeshSet()
    kw = {"vertex_matrix": points}
    if normals is not None:
        kw["v_normals_matrix"] = np.asarray(normals, np.float64)
    if colors is not None:
        kw["v_color_matrix"] = np.concatenate([np.clip(np.asarray(colors, np.float64), 0, 1),
                                               np.ones((len(points), 1))], axis=1)
    ms.add_mesh(pymeshlab.Mesh(**kw))
    if normals is None:
        ms.compute_normal_for_point_clouds(k=10)
    # one thread: MeshLab's OpenMP threads spin-wait, and on a busy machine (a render or another asset beside it)
    # two threads ran 2-7x slower than one; the engine's worker processes use the cores instead
    ms.generate_surface_reconstruction_screened_poisson(depth=int(depth), iters=int(iters), preclean=True, threads=1)
    m = ms.current_mesh()
    v = np.asarray(m.vertex_matrix(), np.float64)
    f = np.asarray(m.face_matrix(), np.int64)
    c = np.clip(np.asarray(m.vertex_color_matrix(), np.float64)[:, :3], 0, 1) if colors is not None else None
    keep = np.ones(len(v), bool)
    tree = cKDTree(points)  # the trimming and the colour transfer ask it
    if trim_distance > 0 and len(v):
        spacing = float(np.median(tree.query(points, k=2, workers=-1)[0][:, 1]))
        keep &= tree.query(v, distance_upper_bound=trim_distance * spacing, workers=-1)[0] <= trim_distance * spacing
    if density_trim > 0 and len(v):
        q = np.asarray(m.vertex_scalar_array(), np.float64)  # Poisson's sampling density per vertex
        keep &= q >= np.quantile(q, density_trim)
    f = f[keep[f].all(axis=1)]
    tri = v[f]
    f = f[np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) > 0]  # no zero-area faces
    if min_component_fraction > 0 and len(f):
        label, sizes = _components(f, len(v))
        f = f[sizes[label[f[:, 0]]] >= min_component_fraction * sizes.max()]
    if not len(f):
        raise MeshingError(f"Screened Poisson (depth {depth}) made no surface from the {len(points)} points"
                           + (" that trimming kept" if len(v) else ""))
    used = np.unique(f)
    remap = np.full(len(v), -1, np.int64)
    remap[used] = np.arange(len(used))
    v, f, c = v[used], remap[f], None if c is None else c[used]
    if color_subdivisions > 0:
        import trimesh

        for _ in range(int(color_subdivisions)):
            v, f = trimesh.remesh.subdivide(v, f)
        if colors is not None:
            nearest = tree.query(v, k=1, workers=-1)[1]
            c = np.clip(np.asarray(colors, np.float64)[nearest], 0, 1)
    return ColoredMesh(np.asarray(v, np.float64), np.asarray(f, np.int64), c)


def mesh_point_cloud(points, normals, colors, options, cloud: str = "completed") -> ColoredMesh:
    """:func:`poisson_mesh` with the settings of a :class:`~gceval.config.MethodOptions` (``poisson_depth``,
    ``poisson_iters``, ``trim_distance``, ``density_trim``, ``min_component_fraction``, ``color_subdivisions``): the
    one meshing of the reference pipeline and of the evaluator's point-only methods; the keys left unset take
    :data:`MESHING_DEFAULTS` of the ``cloud`` kind."""
    o = options
    s = meshing_settings(o, cloud)
    return poisson_mesh(points, normals, colors, s["depth"], o.poisson_iters, o.trim_distance, o.density_trim,
                        o.min_component_fraction, s["color_subdivisions"])


# The defaults of the keys left unset (None), by the kind of cloud (benchmarks/pipeline_speed.py):
# * "completed": the reference pipeline's clouds, completed by its (classical or learned) completers, carry errors
#   far larger than a depth-9 octree cell: depth 8 (3.6x faster) with one colour subdivision scored the same
#   (embedded samples, 512 px: reconstruction PSNR -0.03 to -0.05 dB, LPIPS 0.001-0.004 lower, Chamfer equal: it is
#   measured on the points);
# * "fine": an exact cloud (the oracle's: every completer the ground truth) lost up to 2 dB at depth 8, so it, and
#   any point-only method's cloud the evaluator meshes (of unknown precision: nothing of it is lost), keep depth 9.
MESHING_DEFAULTS = {"completed": {"depth": 8, "color_subdivisions": 1}, "fine": {"depth": 9, "color_subdivisions": 0}}


def meshing_settings(options, cloud: str = "completed") -> dict:
    """The Poisson depth and colour subdivisions a ``cloud`` (``completed`` or ``fine``, :data:`MESHING_DEFAULTS`) is
    meshed with under ``options``: the keys as given, or the defaults of its kind."""
    d = MESHING_DEFAULTS[cloud]
    depth, sub = getattr(options, "poisson_depth", None), getattr(options, "color_subdivisions", None)
    return {"depth": d["depth"] if depth is None else int(depth),
            "color_subdivisions": d["color_subdivisions"] if sub is None else int(sub)}


def _components(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Component label of every vertex (connected through shared faces) and faces per component."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_vertices, n_vertices))
    _, label = connected_components(g, directed=False)
    return label, np.bincount(label[faces[:, 0]], minlength=label.max() + 1)
