"""Editing pairs, first part: the edit itself -- a region E of the garment G chosen in the frontal view and removed,
leaving the known partial garment G' (GarmentCrafter's "Training Data for Editing").

Two kinds, as in the paper:

* ``part``: a whole part seen in the frontal view -- a connected component of the mesh (a sleeve, a pant leg, a
  collar of the shared outfits, which have 7 to 56 components) or a material of a multi-material asset; every face
  of it goes, front, back and inner surfaces alike.
* ``local``: a smaller region of the frontal view (an ellipse, pocket-sized to neckline-sized): the surface seen
  through it goes, with every surface the same pixel rays cross within ``thickness`` behind it (so the cut goes
  through the fabric, not through the body of cloth behind it).

A draw that removes too little of what the frontal view shows, or too much, is drawn again and the reason recorded.
Draws come from the generator passed in (:func:`gcdata.seeding.asset_rng` with purpose ``edit:K``), so one edit is
reproduced alone. Face indices are those of :meth:`gcdata.asset.GarmentAsset.merged` (parts in order).

Not here yet (issue 11 goes on): geometric cuts across a limb, the editing loop with the merged conditions, the
pairs and the joint index.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..asset import GarmentAsset
from ..errors import AssetError

EDIT_KINDS = ("part", "local")


@dataclass(frozen=True)
class EditSettings:
    """Bounds of a draw, as fractions of the garment's pixels in the frontal view (lengths in normalised units)."""

    min_visible_fraction: float = 0.02   # the edit must remove at least this much of what the front view shows
    max_visible_fraction: float = 0.45   # and leave most of it
    local_radius_fraction: tuple[float, float] = (0.08, 0.22)  # ellipse semi-axes, of the garment's pixel extent
    thickness: float = 0.02              # local: surfaces this far behind the first one along a ray go too
    layers: int = 4                      # local: surfaces followed along each ray
    max_draws: int = 20


@dataclass
class Edit:
    kind: str
    removed: np.ndarray  # sorted face indices (merged order) of E
    region: dict  # how E was drawn (component or material, or the ellipse in the frontal view), JSON-able
    visible_fraction: float  # of the frontal view's garment pixels that show E
    redraws: list[str] = field(default_factory=list)  # why earlier draws were rejected

    def record(self) -> dict:
        return {"kind": self.kind, "region": self.region, "removed_faces": int(len(self.removed)),
                "visible_fraction": self.visible_fraction, "redraws": self.redraws}


def face_components(faces: np.ndarray) -> np.ndarray:
    """Connected-component label of every face (faces sharing an edge are connected; trimesh's graph routine)."""
    import trimesh

    labels = trimesh.graph.connected_component_labels(trimesh.graph.face_adjacency(faces), node_count=len(faces))
    return np.asarray(labels, dtype=np.int64)


def remove_faces(asset: GarmentAsset, removed: np.ndarray) -> GarmentAsset:
    """G': the asset without the faces ``removed`` (merged order). Vertices stay as they are (unused ones too), so
    G' and the removed faces together are exactly G."""
    drop = np.zeros(sum(len(p.faces) for p in asset.parts), bool)
    drop[np.asarray(removed, np.int64)] = True
    parts, start = [], 0
    for p in asset.parts:
        keep = ~drop[start:start + len(p.faces)]
        start += len(p.faces)
        if keep.any():
            parts.append(replace(p, faces=p.faces[keep]))
    if not parts:
        raise AssetError(f"{asset.source}: the edit removes every face")
    return replace(asset, parts=parts)


def _candidates(labels: np.ndarray, front_faces: np.ndarray, fg: int) -> list[tuple[int, float]]:
    """(label, visible fraction) of every label seen in the frontal face map."""
    seen = labels[front_faces[front_faces >= 0]]
    ids, counts = np.unique(seen, return_counts=True)
    return [(int(i), float(c) / fg) for i, c in zip(ids, counts)]


def draw_edit(asset: GarmentAsset, renderer, frontal_camera, rng: np.random.Generator, kind: str,
              settings: EditSettings = EditSettings()) -> Edit:
    """Draw one edit of ``kind`` on the normalised ``asset`` (``renderer``: its :class:`SceneRenderer`) as seen from
    ``frontal_camera``. Raises AssetError when no draw within ``settings.max_draws`` is acceptable."""
    if kind not in EDIT_KINDS:
        raise ValueError(f"unknown edit kind {kind!r}; use one of {', '.join(EDIT_KINDS)}")
    s = settings
    hits, dist = renderer.face_hits(frontal_camera, layers=s.layers if kind == "local" else 1)
    front = hits[0]
    fg = int((front >= 0).sum())
    if fg == 0:
        raise AssetError(f"{asset.source}: the frontal view shows no garment; nothing to edit")
    _, faces, part_of_face = asset.merged()
    redraws: list[str] = []
    if kind == "part":
        groups = []
        comps = face_components(faces)
        groups += [("component", comps, label, frac) for label, frac in _candidates(comps, front, fg)]
        if len(asset.parts) > 1:
            groups += [("material", part_of_face.astype(np.int64), label, frac)
                       for label, frac in _candidates(part_of_face.astype(np.int64), front, fg)]
        for _ in range(s.max_draws):
            if not groups:
                break
            source, labels, label, frac = groups[int(rng.integers(len(groups)))]
            if not (s.min_visible_fraction <= frac <= s.max_visible_fraction):
                redraws.append(f"{source} {label}: shows {frac:.3f} of the front view, outside "
                               f"[{s.min_visible_fraction}, {s.max_visible_fraction}]")
                groups = [g for g in groups if not (g[0] == source and g[2] == label)]
                continue
            removed = np.flatnonzero(labels == label)
            region = {"source": source, "label": label}
            if source == "material":
                region["material"] = asset.parts[label].material.name
            return Edit("part", removed, region, frac, redraws)
        raise AssetError(f"{asset.source}: no part shows between {s.min_visible_fraction} and "
                         f"{s.max_visible_fraction} of the front view ({len(redraws)} rejected)")
    rows, cols = np.nonzero(front >= 0)
    extent = max(np.ptp(rows), np.ptp(cols)) + 1
    yy, xx = np.mgrid[0:front.shape[0], 0:front.shape[1]]
    for _ in range(s.max_draws):
        k = int(rng.integers(len(rows)))
        cy, cx = float(rows[k]), float(cols[k])
        ry, rx = (rng.uniform(*s.local_radius_fraction, size=2) * extent).tolist()
        angle = float(rng.uniform(0.0, np.pi))
        c, sn = np.cos(angle), np.sin(angle)
        u = ((xx - cx) * c + (yy - cy) * sn) / rx
        v = (-(xx - cx) * sn + (yy - cy) * c) / ry
        inside = (u * u + v * v <= 1.0) & (front >= 0)
        frac = float(inside.sum()) / fg
        region = {"shape": "ellipse", "centre_px": [cx, cy], "semi_axes_px": [rx, ry], "angle_rad": angle,
                  "thickness": s.thickness}
        if not (s.min_visible_fraction <= frac <= s.max_visible_fraction):
            redraws.append(f"ellipse at ({cx:.0f}, {cy:.0f}): shows {frac:.3f} of the front view, outside "
                           f"[{s.min_visible_fraction}, {s.max_visible_fraction}]")
            continue
        first = dist[0][inside]
        within = (hits[:, inside] >= 0) & (dist[:, inside] <= first[None, :] + s.thickness)
        removed = np.unique(hits[:, inside][within])
        return Edit("local", removed, region, frac, redraws)
    raise AssetError(f"{asset.source}: no local edit within bounds in {s.max_draws} draws")


def edit_region_mask(renderer, camera, removed: np.ndarray) -> np.ndarray:
    """Pixels of ``camera`` whose pixel-centre ray first meets removed surface of the full garment (H,W) bool."""
    front = renderer.face_hits(camera, layers=1)[0][0]
    return np.isin(front, removed) & (front >= 0)
