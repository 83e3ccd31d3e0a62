"""Embedded sample garments: procedurally generated, textured garment meshes, so a fresh machine with no data can run
the whole pipeline.

Every sample is built in memory by :func:`build_garment` (a :class:`Garment`: one welded vertex array and one
:class:`Part` per material, each part with its own UV chart in [0, 1] and its own procedural fabric texture) and
written by :func:`write_samples` as Wavefront OBJ + MTL + one PNG per material, and the T-shirt additionally as a
binary glTF (``.glb``, texture embedded).

Conventions follow :mod:`gcdata.camera`: metres, **+Y up**, garment front towards **+Z**, centred roughly at the
origin. The wearer's left is +X. Surfaces are thin and open (hems, cuffs, neck and ankle openings are holes), wound
so that face normals point outwards. OBJ texture coordinates have v pointing up (row 0 of the PNG is v = 1).

Beyond the embedded samples (:data:`SAMPLE_NAMES`, what a fresh machine renders), :data:`GARMENT_NAMES` holds more
garments for training data: a long-sleeved shirt, shorts, a pencil skirt, a jacket and two dresses (the T-shirt's,
the trousers' and the skirt's builders with other lengths, widths and flares), and outfits (:data:`OUTFITS`: a top
over a bottom, the top's hem over the bottom's waistband, as the shared assets' two-piece outfits are).
``gcdata samples --garments NAME...`` writes any of them; ``gcdata variants`` makes many more from them.

Geometry is fixed; only the fabrics (pattern, colours, scale) depend on ``seed``, drawn from explicitly passed
``numpy.random.Generator`` objects (never the global RNG). The same seed gives byte-identical files.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from .imageio import write_png, write_text_atomic
from .seeding import named_rng

#: Outfits: (top, bottom) pieces joined into one garment, the top's hem over the bottom's waistband.
#: (The first six keep their order: a training set drawn from GARMENT_NAMES before the others came stays reproducible.)
OUTFITS = {f"{top}_{bottom}": (top, bottom) for top in ("tshirt", "longsleeve")
           for bottom in ("trousers", "shorts", "skirt")}
OUTFITS.update({f"{top}_pencilskirt": (top, "pencilskirt") for top in ("tshirt", "longsleeve")})
OUTFITS.update({f"jacket_{bottom}": ("jacket", bottom) for bottom in ("trousers", "shorts", "skirt", "pencilskirt")})
#: Every garment :func:`build_garment` makes: the single pieces, then the outfits.
GARMENT_NAMES = ("tshirt", "trousers", "skirt", "longsleeve", "shorts", "pencilskirt", "jacket", "dress",
                 "sheathdress", *OUTFITS)
#: Sample folders written by :func:`write_samples` by default (the embedded samples); ``tshirt_glb`` is the T-shirt
#: as binary glTF.
SAMPLE_NAMES = ("tshirt", "trousers", "skirt", "tshirt_glb")
_PIECE_PARTS = {
    "tshirt": ("body", "sleeves", "collar"),
    "longsleeve": ("body", "sleeves", "collar"),
    "trousers": ("waistband", "seat", "left_leg", "right_leg"),
    "shorts": ("waistband", "seat", "left_leg", "right_leg"),
    "skirt": ("waistband", "skirt"),
    "pencilskirt": ("waistband", "skirt"),
    "jacket": ("body", "sleeves", "collar"),
    "dress": ("body", "collar"),
    "sheathdress": ("body", "sleeves", "collar"),
}
#: Material (part) names of each garment, in file order (an outfit's: its top's, then its bottom's).
PART_NAMES = {**_PIECE_PARTS, **{n: _PIECE_PARTS[t] + _PIECE_PARTS[b] for n, (t, b) in OUTFITS.items()}}
TEXTURE_SIZE = 512


@dataclass
class Part:
    """One material of a garment: faces into the garment's vertices, its own UV chart and its texture."""

    name: str
    faces: np.ndarray  # (F, 3) int, indices into Garment.vertices
    uv: np.ndarray  # (T, 2) float in [0, 1], v up
    uv_faces: np.ndarray  # (F, 3) int, indices into uv
    texture: np.ndarray | None = None  # (H, W, 3) uint8 sRGB, row 0 is v = 1


@dataclass
class Garment:
    name: str
    vertices: np.ndarray  # (V, 3) float64, metres
    parts: list[Part] = field(default_factory=list)

    @property
    def n_faces(self) -> int:
        return int(sum(len(p.faces) for p in self.parts))

    def part(self, name: str) -> Part:
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"{self.name} has no part {name!r} (has {', '.join(p.name for p in self.parts)})")

    def bounds(self) -> np.ndarray:
        used = np.unique(np.concatenate([p.faces.ravel() for p in self.parts]))
        v = self.vertices[used]
        return np.stack([v.min(axis=0), v.max(axis=0)])

    def mesh_parts(self) -> list:
        """One textured :class:`gcdata.asset.MeshPart` per part (vertices split at UV seams), for glTF export."""
        from .asset import Material, MeshPart

        out = []
        for p in self.parts:
            verts, faces, uv = _split_by_uv(self.vertices, p)
            out.append(MeshPart(p.name, verts, faces, Material(p.name, np.ones(3), p.texture), uv))
        return out


# -- small geometry helpers ------------------------------------------------------------------------------------------
def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


class _Builder:
    """Collects grid surfaces, then welds coincident positions into one garment."""

    def __init__(self, name: str):
        self.name = name
        self.points: list[np.ndarray] = []
        self.parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
        self._n = 0

    def add_grid(self, part: str, grid: np.ndarray, v_coord: np.ndarray | None = None, v_sign: float = 1.0,
                 closed: bool = True, pad: float = 0.02, column_u: bool = False) -> np.ndarray:
        """Add a tube given as a grid (R rings x (C+1) points, the last point of a closed ring repeating the first).

        Triangles are wound outwards (normals away from each ring's centroid). The UV chart is unrolled: u is the arc
        length along each ring (centred; horizontal arc length when ``v_coord`` is given), v the ``v_coord`` of each
        grid point (typically its height; default: cumulative mean distance between rings, times ``v_sign``);
        ``column_u`` uses one u per column (the mean over rings), both scaled by one factor into [pad, 1 - pad] so the chart is not stretched.
        Returns the grid's global point indices (R, C+1)."""
        grid = np.asarray(grid, dtype=np.float64)
        r, c1 = grid.shape[:2]
        idx = (self._n + np.arange(r * c1)).reshape(r, c1)
        self._n += r * c1
        self.points.append(grid.reshape(-1, 3))

        # UV: arc length around each ring, centred on the ring's middle
        # (with an explicit v coordinate, typically height, u only counts horizontal arc length: no double count)
        dg = np.diff(grid, axis=1)
        if v_coord is not None and not column_u:
            dg = dg[..., [0, 2]]
        seg = np.linalg.norm(dg, axis=2)  # (R, C)
        s = np.concatenate([np.zeros((r, 1)), np.cumsum(seg, axis=1)], axis=1)
        u = s - s[:, -1:] / 2.0
        if column_u:  # one u per column (mean over rings): cells stay rectangles, no flips where rings differ a lot
            u = np.broadcast_to(u.mean(axis=0), u.shape)
        if v_coord is None:
            d = np.linalg.norm(np.diff(grid, axis=0), axis=2).mean(axis=1)
            v = np.repeat(np.concatenate([[0.0], np.cumsum(d)])[:, None], c1, axis=1) * v_sign
        else:
            v = np.asarray(v_coord, dtype=np.float64)
        urange = u.max() - u.min()
        vrange = v.max() - v.min()
        k = (1.0 - 2.0 * pad) / max(urange, vrange)
        uu = 0.5 + (u - (u.max() + u.min()) / 2.0) * k
        vv = 0.5 + (v - (v.max() + v.min()) / 2.0) * k
        uv = np.stack([uu, vv], axis=-1).reshape(-1, 2)
        uvidx = np.arange(r * c1).reshape(r, c1)

        a, b = idx[:-1, :-1], idx[:-1, 1:]
        cc, dd = idx[1:, :-1], idx[1:, 1:]
        ta, tb, tc, td = uvidx[:-1, :-1], uvidx[:-1, 1:], uvidx[1:, :-1], uvidx[1:, 1:]
        faces = np.concatenate([np.stack([a, b, cc], -1).reshape(-1, 3), np.stack([b, dd, cc], -1).reshape(-1, 3)])
        uvf = np.concatenate([np.stack([ta, tb, tc], -1).reshape(-1, 3), np.stack([tb, td, tc], -1).reshape(-1, 3)])

        # orientation: normals away from the ring centroids
        pts = grid.reshape(-1, 3)
        ring_c = (grid[:, :-1] if closed else grid).mean(axis=1)  # (R, 3)
        fl = faces - self._n + r * c1  # local indices
        tri = pts[fl]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        rows = fl // c1
        ref = ring_c[rows].mean(axis=1)
        if np.sum(np.einsum("ij,ij->i", n, tri.mean(axis=1) - ref)) < 0:
            faces = faces[:, [0, 2, 1]]
            uvf = uvf[:, [0, 2, 1]]
        # texture handedness: seen from outside, u x v must agree with the normal (no mirrored fabric)
        t2 = uv[uvf]
        area = (t2[:, 1, 0] - t2[:, 0, 0]) * (t2[:, 2, 1] - t2[:, 0, 1]) - (t2[:, 2, 0] - t2[:, 0, 0]) * (
            t2[:, 1, 1] - t2[:, 0, 1])
        if np.sum(area) < 0:
            uv[:, 0] = 1.0 - uv[:, 0]
        self.parts.setdefault(part, []).append((faces, uv, uvf))
        return idx

    def build(self, tol: float = 1e-7) -> Garment:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        from scipy.spatial import cKDTree

        pts = np.concatenate(self.points)
        pairs = cKDTree(pts).query_pairs(tol, output_type="ndarray")
        n = len(pts)
        g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else \
            coo_matrix((n, n))
        _, label = connected_components(g, directed=False)
        # representative: first point of each component, components numbered in order of first appearance
        _, first = np.unique(label, return_index=True)
        order = np.argsort(first)
        remap_comp = np.empty_like(order)
        remap_comp[order] = np.arange(len(order))
        new_index = remap_comp[label]
        verts = pts[np.sort(first)]

        parts = []
        for name, chunks in self.parts.items():
            faces, uvs, uvfs, off = [], [], [], 0
            for f, uv, uvf in chunks:
                faces.append(new_index[f])
                uvs.append(uv)
                uvfs.append(uvf + off)
                off += len(uv)
            f = np.concatenate(faces)
            uvf = np.concatenate(uvfs)
            uv = np.concatenate(uvs)
            tri = verts[f]
            area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
            keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]) & (area2 > 1e-12)
            parts.append(Part(name, f[keep].astype(np.int64), uv, uvf[keep].astype(np.int64)))
        return Garment(self.name, verts, parts)


def _split_by_uv(vertices: np.ndarray, part: Part) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-corner (vertex, uv) pairs made unique: arrays for formats with one index per vertex (glTF)."""
    pairs = np.stack([part.faces.ravel(), part.uv_faces.ravel()], axis=1)
    uniq, inv = np.unique(pairs, axis=0, return_inverse=True)
    return vertices[uniq[:, 0]], inv.reshape(-1, 3), part.uv[uniq[:, 1]]


# -- garments --------------------------------------------------------------------------------------------------------
def _tshirt(name: str = "tshirt", sleeve: float | None = 0.11, cuff: tuple[float, float] = (0.072, 0.068),
            sleeve_rows: int = 24, hem: tuple[float, float, float] | None = None) -> Garment:
    """T-shirt: body (front and back panels joined at the side and shoulder seams, open hem, neck and armholes),
    two sleeves angled down ~45 degrees (A-pose; ``sleeve``: the straight part's length, m, None: no sleeves, the
    armholes open; ``cuff``: the opening's half-height and half-depth, m), a narrow collar band around the neck.
    ``hem``: (height, half-width, half-depth), m, of a body longer than the T-shirt's (a jacket's, a dress's): below
    the T-shirt's hem (-0.36 m) it widens or narrows linearly to that hem."""
    b = _Builder(name)
    y_hem, y_arm, y_sh, y_neck = -0.36 if hem is None else hem[0], 0.12, 0.30, 0.34
    w_c, w_sh, w_n = 0.26, 0.22, 0.09  # half-widths: chest, shoulder point, neck
    d_chest, d_arm, d_neckf, d_neckb = 0.13, 0.065, 0.075, 0.055  # half-depths
    drop_f, drop_b = 0.08, 0.02  # neckline drops below the neck point, front and back
    n_arm, n_sh, n_neck, n_rows = 14, 6, 20, 36
    if hem is not None:  # the T-shirt's row spacing (~2 cm) down the longer body
        n_rows += int(round((-0.36 - y_hem) / 0.02))

    # columns around the body, as (x at chest width, front/back sign); the armhole columns are spaced so the armhole
    # is a uniformly sampled ellipse (the sleeve's first ring)
    alpha = np.linspace(0.0, np.pi, n_arm + 1)
    arm_x = w_sh + (w_c - w_sh) * (1.0 - np.cos(alpha)) / 2.0  # shoulder point -> armpit
    sh_x = np.linspace(w_n, w_sh, n_sh + 1)
    neck_x = np.linspace(-w_n, w_n, n_neck + 1)
    front = np.concatenate([-arm_x[::-1], -sh_x[::-1][1:], neck_x[1:], sh_x[1:], arm_x[1:]])  # -w_c .. +w_c
    back = front[::-1][1:-1]  # back panel, +x -> -x (the side seams are the front's end columns)
    xs = np.concatenate([front, back])
    sign = np.concatenate([np.ones(len(front)), -np.ones(len(back))])
    sign[0] = sign[len(front) - 1] = 1.0

    ax = np.abs(xs)
    drop = np.where(sign > 0, drop_f, drop_b)
    d_neck = np.where(sign > 0, d_neckf, d_neckb)
    with np.errstate(invalid="ignore"):
        y_top = np.where(
            ax <= w_n, y_neck - drop * (1.0 - (ax / w_n) ** 2),
            np.where(ax <= w_sh, y_neck + (y_sh - y_neck) * (ax - w_n) / (w_sh - w_n),
                     y_sh + (y_arm - y_sh) * (ax - w_sh) / (w_c - w_sh)))
        phi_a = np.clip((ax - w_sh) / (w_c - w_sh), 0.0, 1.0)
        z_top = np.where(ax <= w_n, d_neck * np.sqrt(np.clip(1.0 - (ax / w_n) ** 2, 0.0, 1.0)),
                         np.where(ax <= w_sh, 0.0, d_arm * np.sqrt(np.clip(1.0 - (2.0 * phi_a - 1.0) ** 2, 0, 1))))
    z_top = z_top * sign
    t = np.linspace(0.0, 1.0, n_rows + 1)[:, None]
    y = y_hem + (y_top[None, :] - y_hem) * t
    # waist shaping (half-width and half-depth profiles over height)
    prof_y = [y_hem, -0.25, -0.10, 0.02, y_arm]
    prof_w = [0.250, 0.243, 0.235, 0.252, w_c]
    prof_d = [0.125, 0.122, 0.118, 0.126, d_chest]
    if hem is not None:  # the T-shirt's hem is the longer body's hip, then straight on to its own hem
        prof_y, prof_w, prof_d = [y_hem, -0.36, *prof_y[1:]], [hem[1], *prof_w], [hem[2], *prof_d]
    w = np.interp(y, prof_y, prof_w)
    dz = np.interp(y, prof_y, prof_d)
    x = xs[None, :] * w / w_c
    z_body = sign[None, :] * dz * np.sqrt(np.clip(1.0 - (xs[None, :] / w_c) ** 2, 0.0, 1.0))
    hb = 0.16
    blend = _smoothstep((y - (y_top[None, :] - hb)) / hb)
    z = z_body * (1.0 - blend) + z_top[None, :] * blend
    body = np.stack([x, y, z], axis=-1)
    body = np.concatenate([body, body[:, :1]], axis=1)  # close the ring (left side seam)
    body[:, -1] = body[:, 0]
    # v: arc length up each column from the hem (true length over the sloping shoulders)
    v_body = np.concatenate([np.zeros((1, body.shape[1])),
                             np.cumsum(np.linalg.norm(np.diff(body, axis=0), axis=2), axis=0)]) + y_hem
    b.add_grid("body", body, v_coord=v_body, column_u=True)

    top = body[-1]
    # collar: band rising from the neckline, leaning slightly outwards
    nf = len(front)
    front_neck = np.arange(n_arm + n_sh, n_arm + n_sh + n_neck + 1)  # -w_n .. +w_n on the front
    back_neck = nf - 1 + front_neck  # back panel: +w_n .. -w_n
    ring = np.concatenate([top[front_neck], top[back_neck][1:]])  # closed loop, last == first
    ring[-1] = ring[0]
    centre = np.array([0.0, 0.0, (d_neckf - d_neckb) / 2.0])
    radial = ring - centre
    radial[:, 1] = 0.0
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    hs = np.linspace(0.0, 0.028, 5)[:, None, None]
    collar = ring[None] + hs * (np.array([0.0, 1.0, 0.0]) + 0.35 * radial[None])
    b.add_grid("collar", collar, v_sign=1.0)

    # sleeves: first ring is the armhole (the body's top row over the armhole columns), then a bend down to -45
    # degrees and a straight, slightly tapering tube
    for side in ((1.0, -1.0) if sleeve is not None else ()):
        if side > 0:
            fr = np.arange(nf - 1 - n_arm, nf)  # front: shoulder point -> armpit (x > 0)
            bk = np.arange(nf - 1, nf + n_arm)  # back: armpit -> shoulder point
        else:
            fr = np.arange(n_arm, -1, -1)  # front x < 0: shoulder -> armpit
            bk = np.arange(len(xs), len(xs) - n_arm - 1, -1)  # back x < 0: armpit (index len==0) -> shoulder
        armhole = np.concatenate([top[fr], top[bk][1:]])
        armhole[-1] = armhole[0]
        sh = np.array([side * w_sh, y_sh, 0.0])
        ap = np.array([side * w_c, y_arm, 0.0])
        mid = (sh + ap) / 2.0
        e1_0 = (sh - ap) / np.linalg.norm(sh - ap)
        half = np.linalg.norm(sh - ap) / 2.0
        # centreline in the XY plane, mirrored for the right sleeve (x < 0)
        g0 = np.arctan2(-e1_0[0] * side, e1_0[1])  # direction of the outward normal (for side=+1)
        g1 = np.deg2rad(-45.0)
        radius, straight, n_s = 0.12, cast(float, sleeve), sleeve_rows
        arc = radius * (g0 - g1)
        s = np.linspace(0.0, arc + straight, n_s + 1)
        gam = np.where(s <= arc, g0 - s / radius, g1)
        ds = np.diff(s)
        gm = (gam[1:] + gam[:-1]) / 2.0
        cx = np.concatenate([[0.0], np.cumsum(ds * np.cos(gm))])
        cy = np.concatenate([[0.0], np.cumsum(ds * np.sin(gm))])
        centre = mid + np.stack([side * cx, cy, np.zeros_like(cx)], axis=1)
        e1 = np.stack([-side * np.sin(gam), np.cos(gam), np.zeros_like(gam)], axis=1)  # "up" across the sleeve
        f = s / s[-1]
        ra = half + (cuff[0] - half) * _smoothstep(f * 1.6)
        rb = d_arm + (cuff[1] - d_arm) * f
        al = np.concatenate([alpha, 2.0 * np.pi - alpha[::-1][1:]])  # matches the armhole order
        rings = (centre[:, None, :] + ra[:, None, None] * np.cos(al)[None, :, None] * e1[:, None, :]
                 + rb[:, None, None] * np.sin(al)[None, :, None] * np.array([0.0, 0.0, 1.0]))
        rings[0] = armhole
        b.add_grid("sleeves", rings, v_sign=-1.0)
    return b.build()


def _trousers(name: str = "trousers", y_ankle: float = -0.50, n_leg: int = 44) -> Garment:
    """Trousers: waistband strip, seat (hip) section that splits at the crotch into two leg tubes open at the ankles
    (``y_ankle``: the leg openings' height, m)."""
    b = _Builder(name)
    m, n_hip = 48, 16
    y_top, y_band, y_crotch = 0.50, 0.455, 0.22
    w_hip, d_front, d_back = 0.195, 0.115, 0.13
    theta = -np.pi / 2 + np.pi * np.arange(2 * m + 1) / m  # back centre -> right(+x) -> front -> left -> back

    def ellipse(w, df, db, y):
        sn = np.sin(theta)
        return np.stack([w * np.cos(theta), np.full_like(theta, y), np.where(sn >= 0, df, db) * sn], axis=-1)

    # the crotch level: two lobes (one per thigh) touching at the crotch point
    c_leg, r_leg = w_hip / 2.0, 0.098
    psi = 2.0 * theta  # right lobe: theta in [-pi/2, pi/2] -> psi in [-pi, pi]
    lobe_r = np.stack([c_leg + c_leg * np.cos(psi), np.full_like(psi, y_crotch), r_leg * np.sin(psi)], axis=-1)
    eight = np.empty_like(lobe_r)
    eight[:m + 1] = lobe_r[:m + 1]  # +x lobe
    eight[m:] = (lobe_r[:m + 1] * np.array([-1.0, 1.0, 1.0]))[::-1]  # -x lobe: mirror, index j -> 2m - j
    seat_rings = []
    ts = np.linspace(0.0, 1.0, n_hip + 1)
    for tt in ts:  # top (waistband seam) -> crotch
        y = y_band + (y_crotch - y_band) * tt
        w = w_hip * (1.0 - 0.12 * (1 - tt) ** 2)  # waist a little narrower than the hips
        top_ring = ellipse(w, d_front * (1 - 0.1 * (1 - tt)), d_back * (1 - 0.1 * (1 - tt)), y)
        k = _smoothstep(tt ** 1.6)  # full seat, curving into the crotch near the bottom
        ring = top_ring * (1 - k) + eight * k
        ring[:, 1] = y
        seat_rings.append(ring)
    seat = np.array(seat_rings)
    b.add_grid("seat", seat, v_coord=seat[..., 1])

    band_top = ellipse(w_hip * 0.88 * 0.99, d_front * 0.9 * 0.99, d_back * 0.9 * 0.99, y_top)
    band = np.array([seat[0] + (band_top - seat[0]) * f for f in np.linspace(0.0, 1.0, 4)])
    b.add_grid("waistband", band, v_coord=band[..., 1])

    # legs: first ring is the lobe (starting at the crotch point, the inseam), then ellipses down to the ankle
    for side, part in ((1.0, "left_leg"), (-1.0, "right_leg")):  # wearer's left is +x
        lobe = seat[-1][: m + 1] if side > 0 else seat[-1][m:][::-1]
        tl = np.linspace(0.0, 1.0, n_leg + 1)
        y = y_crotch + (y_ankle - y_crotch) * tl
        # along the full leg (0.72 m, crotch to ankle): a shorter leg is the full leg's upper part (the full leg
        # keeps tl itself: the rescaled value differs in the last bits, and the embedded trousers keep their bytes)
        u = tl if y_ankle == -0.50 else tl * (y_crotch - y_ankle) / (y_crotch + 0.50)
        rx = np.interp(u, [0.0, 0.45, 1.0], [c_leg, 0.072, 0.072 * 0.98])
        rz = np.interp(u, [0.0, 0.45, 1.0], [r_leg, 0.068, 0.070])
        cxl = np.interp(u, [0.0, 1.0], [c_leg, 0.135])
        ps = psi[: m + 1]
        rings = np.stack([
            side * (cxl[:, None] + rx[:, None] * np.cos(ps)[None]),
            np.repeat(y[:, None], m + 1, axis=1),
            rz[:, None] * np.sin(ps)[None],
        ], axis=-1)
        # ease from the lobe shape into the leg ellipses
        k = _smoothstep(tl / 0.25)[:, None, None]
        rings = lobe[None] * (1 - k) + rings * k
        rings[:, :, 1] = y[:, None]
        rings[0] = lobe
        b.add_grid(part, rings, v_coord=rings[..., 1])
    return b.build()


def _skirt(name: str = "skirt", flare: tuple[float, float] = (0.13, 0.115), y_hem: float = -0.28,
           fold: float = 0.075) -> Garment:
    """Skirt: an open tube over the hips, then straight to the hem with soft folds towards it, and a waistband
    strip. ``flare``: how much the half-width and half-depth grow from the waist to the hem beyond the hips, m
    (the default: an A-line skirt; about zero or less: a pencil skirt); ``y_hem``, m; ``fold``: the folds' relative
    depth at the hem."""
    b = _Builder(name)
    n_around, n_rows = 120, 36
    y_waist, y_band = 0.32, 0.37
    theta = -np.pi / 2 + 2 * np.pi * np.arange(n_around + 1) / n_around  # seam at the back centre
    t = np.linspace(0.0, 1.0, n_rows + 1)[:, None]
    hip = np.sin(np.clip(t / 0.3, 0.0, 1.0) * np.pi / 2)  # over the hips, then a straight A-line flare
    w = 0.165 + 0.045 * hip + flare[0] * t
    d = 0.125 + 0.035 * hip + flare[1] * t
    folds = 1.0 + fold * t ** 1.5 * np.cos(9 * (theta[None, :] + np.pi / 2))
    y = y_waist + (y_hem - y_waist) * t + 0.015 * t ** 2 * np.sin(theta[None, :])  # hem a bit lower at the front
    skirt = np.stack([w * folds * np.cos(theta)[None], y + 0 * theta[None], d * folds * np.sin(theta)[None]], -1)
    skirt[:, -1] = skirt[:, 0]
    b.add_grid("skirt", skirt, v_sign=-1.0)
    top = skirt[0] + np.array([0.0, y_band - y_waist, 0.0])
    band = np.array([skirt[0] + (top - skirt[0]) * f for f in np.linspace(0.0, 1.0, 4)])
    b.add_grid("waistband", band, v_coord=band[..., 1])
    return b.build()


def _centred(g: Garment) -> Garment:
    """The garment moved to be centred in height."""
    b = g.bounds()
    g.vertices = g.vertices - np.array([0.0, (b[0, 1] + b[1, 1]) / 2.0, 0.0])
    return g


def _outfit(name: str, top: Garment, bottom: Garment, overlap: float = 0.10) -> Garment:
    """A top over a bottom as one garment: the bottom moved down so its waistband's top is ``overlap`` (m) above
    the top's hem, then both moved so the outfit is centred in height (its parts: the top's, then the bottom's)."""
    tb, bb = top.bounds(), bottom.bounds()
    bottom_v = bottom.vertices + np.array([0.0, tb[0, 1] + overlap - bb[1, 1], 0.0])
    n = len(top.vertices)
    parts = [Part(p.name, p.faces, p.uv, p.uv_faces) for p in top.parts]
    parts += [Part(p.name, p.faces + n, p.uv, p.uv_faces) for p in bottom.parts]
    return _centred(Garment(name, np.concatenate([top.vertices, bottom_v]), parts))


def _piece(name: str) -> Garment:
    """One single garment (not an outfit), by name."""
    if name == "longsleeve":
        return _tshirt("longsleeve", sleeve=0.46, cuff=(0.048, 0.045), sleeve_rows=48)
    if name == "shorts":
        return _centred(_trousers("shorts", y_ankle=-0.02, n_leg=20))
    if name == "pencilskirt":  # knee length, narrowing a little to the hem, shallow folds
        return _centred(_skirt("pencilskirt", flare=(-0.03, -0.02), y_hem=-0.24, fold=0.012))
    if name == "jacket":  # long sleeves, hip length, looser than the shirts
        g = _tshirt("jacket", sleeve=0.45, cuff=(0.056, 0.053), sleeve_rows=48, hem=(-0.52, 0.262, 0.132))
        g.vertices = g.vertices * np.array([1.07, 1.0, 1.12])
        return _centred(g)
    if name == "dress":  # sleeveless, flared to a knee-length hem
        return _centred(_tshirt("dress", sleeve=None, hem=(-0.70, 0.34, 0.20)))
    if name == "sheathdress":  # short sleeves, straight and close-fitting to a knee-length hem
        return _centred(_tshirt("sheathdress", cuff=(0.066, 0.062), hem=(-0.68, 0.225, 0.118)))
    if name == "tshirt":
        return _tshirt()
    if name == "trousers":
        return _trousers()
    return _skirt()


def _build(name: str) -> Garment:
    """Any garment of GARMENT_NAMES, untextured."""
    if name in OUTFITS:
        top, bottom = OUTFITS[name]
        return _outfit(name, _piece(top), _piece(bottom))
    return _piece(name)


# -- fabrics ---------------------------------------------------------------------------------------------------------
def _hsv(h, s, v):
    h = h % 1.0
    i = int(h * 6) % 6
    f = h * 6 - int(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    return np.array([(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i])


def _grain(rng: np.random.Generator, n: int, amount: float) -> np.ndarray:
    """Fine yarn irregularity: smooth row/column slub plus pixel noise (not the main structure)."""
    rows = np.convolve(rng.normal(0, 1, n + 8), np.ones(9) / 9, mode="valid")[:n]
    cols = np.convolve(rng.normal(0, 1, n + 8), np.ones(9) / 9, mode="valid")[:n]
    return amount * (0.5 * rows[:, None] + 0.5 * cols[None, :] + 0.6 * rng.normal(0, 1, (n, n)))


def fabric_plaid(rng: np.random.Generator, n: int = TEXTURE_SIZE) -> np.ndarray:
    """Tartan: a random sett of coloured bands in warp and weft, interleaved by a 2/2 twill."""
    base_h = rng.random()
    palette = [_hsv(base_h + rng.uniform(-0.08, 0.08) + k * rng.choice([0.0, 0.33, 0.5]), rng.uniform(0.5, 0.9),
                    rng.uniform(0.25, 0.85)) for k in range(4)]
    palette.append(np.array([0.92, 0.9, 0.85]))
    widths = rng.integers(4, 28, size=rng.integers(5, 8))
    colors = rng.integers(0, len(palette), size=len(widths))
    sett = np.concatenate([np.full(wd, c) for wd, c in zip(widths, colors)])
    sett = np.concatenate([sett, sett[::-1]])  # symmetric sett
    reps = max(1, int(round(n / len(sett) / rng.uniform(1.6, 2.6))))
    scale = len(sett) * reps / n
    idx = (np.arange(n) * scale).astype(int) % len(sett)
    pal = np.array(palette)
    warp = pal[sett[idx]][None, :, :]
    weft = pal[sett[idx]][:, None, :]
    yy, xx = np.mgrid[0:n, 0:n]
    twill = ((xx + yy) // 2) % 2 == 0
    img = np.where(twill[..., None], warp, weft) * (1.0 + _grain(rng, n, 0.03))[..., None]
    return np.clip(img, 0, 1)


def fabric_stripes(rng: np.random.Generator, n: int = TEXTURE_SIZE) -> np.ndarray:
    """Breton-style horizontal stripes on a jersey knit."""
    c1 = _hsv(rng.random(), rng.uniform(0.5, 0.9), rng.uniform(0.25, 0.6))
    c2 = np.array([0.93, 0.92, 0.88]) * rng.uniform(0.9, 1.0)
    period = int(rng.integers(24, 48))
    duty = rng.uniform(0.3, 0.55)
    yy, xx = np.mgrid[0:n, 0:n]
    stripe = ((yy % period) < duty * period)
    img = np.where(stripe[..., None], c1, c2)
    knit = 0.06 * np.cos(2 * np.pi * xx / 4.0) * np.cos(np.pi * (yy % 4) / 4.0)
    return np.clip(img * (1.0 + knit + _grain(rng, n, 0.025))[..., None], 0, 1)


def fabric_dots(rng: np.random.Generator, n: int = TEXTURE_SIZE) -> np.ndarray:
    """Polka dots on a hexagonal grid."""
    bg = _hsv(rng.random(), rng.uniform(0.4, 0.9), rng.uniform(0.3, 0.75))
    fg = _hsv(rng.random(), rng.uniform(0.0, 0.3), rng.uniform(0.85, 1.0))
    p = float(rng.integers(28, 56))
    rad = p * rng.uniform(0.18, 0.3)
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float64)
    row = np.floor(yy / (p * 0.866))
    xo = xx - (row % 2) * p / 2.0
    dx = xo - (np.floor(xo / p) + 0.5) * p
    dy = yy - (row + 0.5) * p * 0.866
    dist = np.hypot(dx, dy)
    a = np.clip(rad + 0.5 - dist, 0.0, 1.0)[..., None]  # antialiased edge
    img = bg * (1 - a) + fg * a
    return np.clip(img * (1.0 + _grain(rng, n, 0.025))[..., None], 0, 1)


def fabric_denim(rng: np.random.Generator, n: int = TEXTURE_SIZE) -> np.ndarray:
    """Denim: a 3/1 twill of dyed warp over a pale weft, with slubby warp yarns and a worn wash."""
    warp = _hsv(rng.uniform(0.58, 0.66) if rng.random() < 0.8 else rng.random(), rng.uniform(0.55, 0.85),
                rng.uniform(0.25, 0.5))
    weft = np.array([0.85, 0.85, 0.82])
    yy, xx = np.mgrid[0:n, 0:n]
    twill = (((xx - yy) // 2) % 4) != 0  # 3/1 right-hand twill (2 px yarns): warp shows 3 of 4
    slub = np.convolve(rng.normal(0, 1, n + 30), np.ones(31) / 31, mode="valid")[:n]
    wash = 0.5 + 0.5 * np.sin(2 * np.pi * (yy / n * rng.uniform(1.0, 2.0) + rng.random()))
    col = np.where(twill[..., None], warp * (1.0 + 0.6 * slub[None, :, None] + 0.15 * wash[..., None]), weft)
    return np.clip(col * (1.0 + _grain(rng, n, 0.04))[..., None], 0, 1)


def fabric_rib(rng: np.random.Generator, n: int = TEXTURE_SIZE) -> np.ndarray:
    """Rib knit: vertical wales of V-shaped stitches (good for cuffs, collars and waistbands)."""
    c = _hsv(rng.random(), rng.uniform(0.3, 0.9), rng.uniform(0.35, 0.8))
    w = int(rng.integers(6, 12))
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float64)
    fx = (xx % w) / w - 0.5  # across a wale
    fy = ((yy + 2.0 * np.abs(fx) * w) % w) / w  # chevrons along it
    shade = 0.75 + 0.25 * np.cos(np.pi * fx * 2) ** 2 - 0.12 * (fy < 0.2)
    rib = ((xx // w) % 2 == 0)
    shade = shade * np.where(rib, 1.0, 0.82)
    return np.clip(c * (shade + _grain(rng, n, 0.02))[..., None], 0, 1)


def fabric_houndstooth(rng: np.random.Generator, n: int = TEXTURE_SIZE) -> np.ndarray:
    """Houndstooth: a broken check in two colours."""
    c1 = _hsv(rng.random(), rng.uniform(0.2, 0.7), rng.uniform(0.1, 0.35))
    c2 = _hsv(rng.random(), rng.uniform(0.0, 0.3), rng.uniform(0.75, 0.95))
    s = int(rng.integers(4, 8))  # cell of the 8x8 tooth pattern
    tooth = np.array([[1, 1, 1, 1, 0, 0, 0, 1], [1, 1, 1, 1, 0, 0, 1, 1], [1, 1, 1, 1, 0, 1, 1, 1],
                      [1, 1, 1, 1, 1, 1, 1, 1], [0, 0, 0, 1, 1, 1, 1, 0], [0, 0, 1, 0, 1, 1, 0, 0],
                      [0, 1, 0, 0, 1, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0, 0]], dtype=bool)
    yy, xx = np.mgrid[0:n, 0:n]
    m = tooth[(yy // s) % 8, (xx // s) % 8]
    img = np.where(m[..., None], c1, c2)
    return np.clip(img * (1.0 + _grain(rng, n, 0.03))[..., None], 0, 1)


FABRICS = {"plaid": fabric_plaid, "stripes": fabric_stripes, "dots": fabric_dots, "denim": fabric_denim,
           "rib": fabric_rib, "houndstooth": fabric_houndstooth}
#: The fabric of each part; distinct within a garment so parts are distinguishable in renders.
PART_FABRICS = {
    "tshirt": {"body": "stripes", "sleeves": "dots", "collar": "rib"},
    "trousers": {"waistband": "rib", "seat": "houndstooth", "left_leg": "denim", "right_leg": "plaid"},
    "skirt": {"waistband": "rib", "skirt": "plaid"},
    "longsleeve": {"body": "plaid", "sleeves": "houndstooth", "collar": "rib"},
    "shorts": {"waistband": "rib", "seat": "denim", "left_leg": "denim", "right_leg": "denim"},
    "pencilskirt": {"waistband": "rib", "skirt": "houndstooth"},
    "jacket": {"body": "houndstooth", "sleeves": "denim", "collar": "rib"},
    "dress": {"body": "dots", "collar": "rib"},
    "sheathdress": {"body": "plaid", "sleeves": "stripes", "collar": "rib"},
}
PART_FABRICS.update({n: {**PART_FABRICS[t], **PART_FABRICS[b]} for n, (t, b) in OUTFITS.items()})


def build_garment(name: str, seed: int = 0, texture_size: int = TEXTURE_SIZE) -> Garment:
    """Build one sample garment in memory (``name`` from :data:`GARMENT_NAMES`), textures drawn from ``seed``."""
    if name not in GARMENT_NAMES:
        raise ValueError(f"unknown sample garment {name!r}; choose from {', '.join(GARMENT_NAMES)}")
    g = _build(name)
    for p in g.parts:
        fabric = FABRICS[PART_FABRICS[name][p.name]]
        img = fabric(named_rng(seed, f"{name}/{p.name}"), texture_size)  # per part: independent of which samples are written
        p.texture = (np.clip(np.rint(img * 255.0), 0, 255)).astype(np.uint8)
    g.parts.sort(key=lambda p: PART_NAMES[name].index(p.name))
    return g


# -- writers ---------------------------------------------------------------------------------------------------------
def _texture_file(garment: str, part: str) -> str:
    return f"{garment}_{part}.png"


def obj_text(g: Garment) -> tuple[str, str]:
    """The OBJ and MTL text of a garment (fixed ``%.6f`` formatting, 1-based ``f v/vt``, ``usemtl`` per part)."""
    used = np.zeros(len(g.vertices), dtype=bool)
    for p in g.parts:
        used[p.faces.ravel()] = True
    remap = np.cumsum(used) - 1
    lines = [f"# gcdata sample garment: {g.name} (metres, +Y up, front +Z)", f"mtllib {g.name}.mtl", f"o {g.name}"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in g.vertices[used]]
    offsets, off = [], 0
    for p in g.parts:
        offsets.append(off)
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in np.clip(p.uv, 0.0, 1.0)]
        off += len(p.uv)
    for p, off in zip(g.parts, offsets):
        lines += [f"g {p.name}", f"usemtl {p.name}"]
        fv = remap[p.faces] + 1
        ft = p.uv_faces + off + 1
        lines += [f"f {a}/{ta} {b}/{tb} {c}/{tc}" for (a, b, c), (ta, tb, tc) in zip(fv.tolist(), ft.tolist())]
    mtl = [f"# gcdata sample garment materials: {g.name}"]
    for p in g.parts:
        mtl += ["", f"newmtl {p.name}", "Ka 0.000000 0.000000 0.000000", "Kd 1.000000 1.000000 1.000000",
                "Ks 0.000000 0.000000 0.000000", "d 1.000000", "illum 1", f"map_Kd {_texture_file(g.name, p.name)}"]
    return "\n".join(lines) + "\n", "\n".join(mtl) + "\n"


def write_obj(g: Garment, folder: str | Path) -> Path:
    """Write ``folder/<name>.obj``, ``.mtl`` and one PNG per part; return the OBJ path."""
    folder = Path(folder)
    obj, mtl = obj_text(g)
    for p in g.parts:
        write_png(folder / _texture_file(g.name, p.name), cast(np.ndarray, p.texture))  # every sample part is textured
    write_text_atomic(folder / f"{g.name}.mtl", mtl)
    path = folder / f"{g.name}.obj"
    write_text_atomic(path, obj)
    return path


def glb_bytes(g: Garment) -> bytes:
    """The garment as binary glTF (one mesh per part, textures embedded as PNG)."""
    from .exchange.gltf import glb_bytes as parts_to_glb

    return parts_to_glb(g.mesh_parts())


def write_glb(g: Garment, path: str | Path) -> Path:
    from .exchange.gltf import write_glb as write_parts

    return write_parts(g.mesh_parts(), path)


def write_samples(out_dir: str | Path, seed: int = 0, names: list[str] | None = None,
                  texture_size: int = TEXTURE_SIZE) -> list[Path]:
    """Write the sample garments under ``out_dir`` and return their main files.

    Each garment goes to ``out_dir/<name>/<name>.obj`` (+ ``.mtl`` and ``<name>_<part>.png`` per material);
    ``tshirt_glb`` is the T-shirt as ``out_dir/tshirt_glb/tshirt.glb``. ``names`` picks from :data:`SAMPLE_NAMES`
    and :data:`GARMENT_NAMES` (default: the embedded samples, :data:`SAMPLE_NAMES`). The same seed gives
    byte-identical files."""
    out_dir = Path(out_dir)
    names = list(SAMPLE_NAMES) if names is None else list(names)
    known = dict.fromkeys((*SAMPLE_NAMES, *GARMENT_NAMES))
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(f"unknown sample(s) {', '.join(map(repr, bad))}; choose from {', '.join(known)}")
    cache: dict[str, Garment] = {}
    paths = []
    for name in names:
        garment = name[: -len("_glb")] if name.endswith("_glb") else name
        if garment not in cache:
            cache[garment] = build_garment(garment, seed, texture_size)
        g = cache[garment]
        if name.endswith("_glb"):
            paths.append(write_glb(g, out_dir / name / f"{garment}.glb"))
        else:
            paths.append(write_obj(g, out_dir / name))
    return paths


__all__ = ["GARMENT_NAMES", "SAMPLE_NAMES", "OUTFITS", "PART_NAMES", "FABRICS", "PART_FABRICS", "Garment", "Part",
           "build_garment", "write_samples", "write_obj", "write_glb", "obj_text", "glb_bytes"]
