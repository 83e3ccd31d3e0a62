"""Editing pairs, first part: the edit itself -- a region E of the garment G chosen in the frontal view and removed,
leaving the known partial garment G' (GarmentCrafter's "Training Data for Editing").

Two kinds, as in the paper:

* ``part``: a whole part seen in the frontal view -- a connected component of the mesh (a sleeve, a pant leg, a
  collar of the shared outfits, which have 7 to 56 components) or a material of a multi-material asset; every face
  of it goes, front, back and inner surfaces alike. A third of the component draws are cut by a plane across the
  component's principal axis instead (a lower sleeve, a hem band): every face beyond the plane goes.
* ``local``: a smaller region of the frontal view (an ellipse, pocket-sized to neckline-sized): the surface seen
  through it goes, with every surface the same pixel rays cross within ``thickness`` behind it (so the cut goes
  through the fabric, not through the body of cloth behind it).

A draw that removes too little of what the frontal view shows, or too much, is drawn again and the reason recorded.
Draws come from the generator passed in (:func:`gcdata.seeding.asset_rng` with purpose ``edit:K``), so one edit is
reproduced alone. Face indices are those of :meth:`gcdata.asset.GarmentAsset.merged` (parts in order).

:func:`simulate_edits` then replays the editing loop on a rendered asset: per edit, G' is rendered at every view
of the loop with the render's own settings and seeds; P_0 holds the edit region of the frontal view only; at each
step the conditions I''_i, D''_i are the warped edit cloud merged by depth test (the nearer surface wins, the known
mask is the union) with G''s known observation -- G''s render where the full garment shows G''s own surface, i.e.
outside the edit region (through the hole G' shows cloth that the edited garment hides); the completed view is the
full garment's render and only its pixels inside the edit region join the cloud. The edit cloud with G' is the
reconstructed garment.

Not here yet: strokes and boxes as local shapes (ellipses only).
"""
from __future__ import annotations

import shutil
from dataclasses import dataclass, field, replace
from typing import Literal, get_args

import numpy as np

from ..asset import GarmentAsset
from ..errors import AssetError, LayoutError

EditKind = Literal["part", "local"]
EDIT_KINDS: tuple[str, ...] = get_args(EditKind)


@dataclass(frozen=True)
class EditSettings:
    """Bounds of a draw, as fractions of the garment's pixels in the frontal view (lengths in normalised units)."""

    min_visible_fraction: float = 0.02   # the edit must remove at least this much of what the front view shows
    max_visible_fraction: float = 0.45   # and leave most of it
    local_radius_fraction: tuple[float, float] = (0.08, 0.22)  # ellipse semi-axes, of the garment's pixel extent
    thickness: float = 0.02              # local: surfaces this far behind the first one along a ray go too
    layers: int = 4                      # local: surfaces followed along each ray
    cut_share: float = 1.0 / 3.0         # part: share of component draws cut by a plane across it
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


def _plane_cut(verts: np.ndarray, faces: np.ndarray, members: np.ndarray, label: int,
               rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """The faces of a component beyond a plane across its longest (principal) axis, at a random 30-70% of its
    faces; which side goes is drawn too."""
    centroids = verts[faces[members]].mean(axis=1)
    centre = centroids.mean(axis=0)
    axis = np.linalg.svd(centroids - centre, full_matrices=False)[2][0]
    t = (centroids - centre) @ axis
    side = 1.0 if rng.random() < 0.5 else -1.0
    offset = float(np.quantile(t * side, rng.uniform(0.3, 0.7)))
    removed = members[t * side > offset]
    return removed, {"source": "cut", "label": label, "axis": axis.tolist(), "centre": centre.tolist(),
                     "side": side, "offset": offset}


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
        verts = asset.merged()[0]
        for _ in range(s.max_draws):
            if not groups:
                break
            source, labels, label, frac = groups[int(rng.integers(len(groups)))]
            removed = np.flatnonzero(labels == label)
            region = {"source": source, "label": label}
            if source == "material":
                region["material"] = asset.parts[label].material.name
            elif rng.random() < s.cut_share:  # a plane across the component (a lower sleeve, a hem band)
                removed, region = _plane_cut(verts, faces, removed, label, rng)
                frac = float(np.isin(front, removed).sum()) / fg
            if not (s.min_visible_fraction <= frac <= s.max_visible_fraction):
                redraws.append(f"{region['source']} {label}: shows {frac:.3f} of the front view, outside "
                               f"[{s.min_visible_fraction}, {s.max_visible_fraction}]")
                if region["source"] != "cut":
                    groups = [g for g in groups if not (g[0] == source and g[2] == label)]
                continue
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


def edit_region_mask(renderer, camera, removed: np.ndarray, first_faces: np.ndarray | None = None) -> np.ndarray:
    """Pixels of ``camera`` whose pixel-centre ray first meets removed surface of the full garment (H,W) bool
    (``first_faces``: that view's first-hit face map, when already cast)."""
    front = renderer.face_hits(camera, layers=1)[0][0] if first_faces is None else first_faces
    return np.isin(front, removed) & (front >= 0)


# -- the editing loop ------------------------------------------------------------------------------------------------
EDIT_MARKER = "edit.json"


#: the layers of G''s renders that an edit writes (``edits/eK/known/``)
KNOWN_LAYERS = ("rgb", "depth", "mask")


def _known_observation(renderer, view, region: np.ndarray):
    """G''s render of ``view`` (with its seed; the :class:`ViewRender` of :data:`KNOWN_LAYERS`) and the known
    observation (stored sRGB rgb, depth, mask outside ``region``)."""
    from ..layout.render import encode_rgba

    r = renderer.render_view(view.camera, view.seed, layers=KNOWN_LAYERS)
    known = r.mask & ~region
    rgb = encode_rgba(r.rgba)[..., :3].astype(np.float32) / 255.0
    return r, (rgb, np.where(known, r.depth, 0.0).astype(np.float32), known)


def merge_conditions(warped, known_rgb: np.ndarray, known_depth: np.ndarray, known: np.ndarray):
    """I''_i, D''_i: the warped view and a known observation merged by depth test (where both know a pixel the
    nearer wins); the known mask is the union. Returns a :class:`gcdata.progressive.splat.SplatResult`."""
    from ..progressive.splat import SplatResult

    use_known = known & (~warped.mask | (known_depth < warped.depth))
    rgb = np.where(use_known[..., None], known_rgb, warped.rgb).astype(np.float32)
    depth = np.where(use_known, known_depth, warped.depth).astype(np.float32)
    return SplatResult(rgb, depth, warped.mask | known, warped.weight)


def _visible_samples(points: np.ndarray, views, gt_depth: dict, tolerance: float = 2e-3) -> np.ndarray:
    """Which ``points`` some view sees: their z-depth within ``tolerance`` of that view's ground-truth depth."""
    seen = np.zeros(len(points), bool)
    for v in views:
        cam = v.camera
        uv, z = cam.project(points)
        ok = np.isfinite(uv).all(axis=1) & (z > 0)
        col = np.floor(np.where(ok, uv[:, 0], -1)).astype(int)
        row = np.floor(np.where(ok, uv[:, 1], -1)).astype(int)
        inside = ok & (col >= 0) & (col < cam.width) & (row >= 0) & (row < cam.height)
        d = np.zeros(len(points))
        d[inside] = gt_depth[v.name][row[inside], col[inside]]
        seen |= inside & (d > 0) & (np.abs(d - z) < tolerance)
    return seen


def edit_report(full: GarmentAsset, removed: np.ndarray, edited: GarmentAsset, cloud_xyz: np.ndarray, views,
                gt_depth: dict, samples: int, threshold: float, rng: np.random.Generator) -> dict:
    """Coverage of the removed surface the loop's views see by the edit cloud, and Chamfer of (G' + cloud) to G."""
    from scipy.spatial import cKDTree

    from ..geometry import sample_surface, surface_distances

    v, f, _ = full.merged()
    pts = sample_surface((v, f[removed]), samples, rng)
    seen = _visible_samples(pts, views, gt_depth)
    covered = None
    if len(cloud_xyz) and seen.any():
        covered = float(np.mean(cKDTree(cloud_xyz).query(pts[seen])[0] < threshold))
    ev, ef, _ = edited.merged()
    recon = np.concatenate([sample_surface((ev, ef), samples, rng), cloud_xyz.astype(np.float64)])
    d = surface_distances(recon, (v, f), samples, rng)
    return {"removed_surface_seen": float(seen.mean()), "removed_seen_covered": covered, "threshold": threshold,
            "chamfer_edited_plus_cloud": d.chamfer, "samples": samples,
            "coverage_definition": f"fraction of the {samples} removed-surface samples some loop view sees (z within "
                                   f"2e-3 of its depth) that lie within {threshold} of an edit-cloud point"}


def simulate_edits(render, out, cfg, anchor, steps, gt, anchor_paths: dict, meta: dict) -> tuple:
    """Every edit of one rendered asset: (edit summaries, index lines). ``out`` is the asset's pairs folder
    (:class:`gcdata.layout.pairs.PairAssetDir`), ``gt`` its :class:`GroundTruthCompletion`; an edit whose marker
    (``edits/eK/edit.json``) records the same settings is reused, not redone."""
    from ..config import fingerprint
    from ..exchange.gltf import write_glb
    from ..imageio import WriteBehind, write_png
    from ..layout import read_json, write_json
    from ..layout.pairs import PairAssetDir
    from ..layout.render import AssetDir, view_files
    from ..progressive import ProgressiveEngine, consistency
    from ..render.scene import SceneRenderer, settings_of_render
    from ..render.variant import choose_variant
    from ..seeding import asset_rng

    choose_variant()  # the edit's scenes render with Mitsuba (probed once per process)
    full = render.load_mesh()
    settings = settings_of_render(meta, where=str(render.meta_path))
    key = meta["seeding"]["asset_key"]
    # what an edit's bytes depend on (not which other tasks the run makes)
    ident = fingerprint({"settings": {k: v for k, v in cfg.output_settings().items() if k != "task"},
                         "render": meta.get("settings_fingerprint"), "source": (meta.get("source") or {}).get("sha256")})
    renderer = None
    first_faces: dict[str, np.ndarray] = {}
    loop = [anchor] + list(steps)
    gt_depth = {v.name: render.read_depth(v.files) for v in loop}
    summaries, lines = [], []
    for k in range(cfg.edits):
        eid = f"e{k}"
        edir = PairAssetDir(out.pairs_root, f"{render.asset_id}/edits/{eid}")
        marker = edir.root / EDIT_MARKER
        if marker.is_file():
            try:
                done = read_json(marker)
                if done.get("fingerprint") == ident:
                    summaries.append(done["summary"])
                    lines += done["lines"]
                    continue
            except LayoutError:
                pass
        if edir.root.exists():  # an edit a killed run left unfinished, or one made under other settings
            shutil.rmtree(edir.root)
        if renderer is None:
            renderer = SceneRenderer(full, settings)
        kind = cfg.edit_kinds[k % len(cfg.edit_kinds)]
        rng = asset_rng(cfg.seed, key, f"edit:{k}")
        edit = draw_edit(full, renderer, anchor.camera, rng, kind, EditSettings(thickness=cfg.edit_thickness))
        edited = remove_faces(full, edit.removed)
        write_glb(edited.parts, edir.root / "mesh.glb")
        np.save(edir.root / "removed_faces.npy", edit.removed.astype(np.int64), allow_pickle=False)
        g_renderer = SceneRenderer(edited, settings)
        known_dir = AssetDir(edir.root / "known")
        regions, known_obs, region_paths = {}, {}, {}

        def write_known(name, r, region):
            known_dir.write_layers(view_files(name, KNOWN_LAYERS), {n: r.layers[n] for n in KNOWN_LAYERS})
            write_png(edir.root / "region" / f"{name}.png", np.where(region, 255, 0).astype(np.uint8))

        with WriteBehind() as files:  # G''s files are written while its next view renders
            for v in loop:
                if v.name not in first_faces:  # the full garment's face maps serve every edit
                    first_faces[v.name] = renderer.face_hits(v.camera, layers=1)[0][0]
                regions[v.name] = edit_region_mask(renderer, v.camera, edit.removed, first_faces[v.name])
                r, known_obs[v.name] = _known_observation(g_renderer, v, regions[v.name])
                files.submit(write_known, v.name, r, regions[v.name])
                region_paths[v.name] = (edir.root / "region" / f"{v.name}.png").relative_to(out.pairs_root).as_posix()
        anchor_gt = gt.load(anchor.name)
        engine = ProgressiveEngine(gt, cfg.progressive,
                                   conditions=lambda i, view, warped: merge_conditions(warped, *known_obs[view.name]),
                                   merge_region=lambda i, view: regions[view.name])
        stats, edit_lines, written = [], [], []
        recs = engine.run(anchor, anchor_gt.rgb, anchor_gt.depth, anchor_gt.mask & regions[anchor.name], steps)
        with WriteBehind() as writer:  # a step's pair files are written while the next step runs
            for rec in recs:
                w = rec.warped
                cameras = {"K": rec.view.camera.intrinsics.K.tolist(), "anchor_c2w_opencv": anchor.camera.c2w.tolist(),
                           "target_c2w_opencv": rec.view.camera.c2w.tolist()}
                written.append(writer.submit(edir.write_step, rec.index, rec.view.name, w.rgb, w.depth, w.mask, {
                    "R": rec.R.tolist(), "T": rec.T.tolist(), "convention": "x_target = R @ x_anchor + T (OpenCV camera "
                                                                            "axes)", **cameras}, render, rec.view.files))
                known = int(w.mask.sum())
                score = consistency(rec.target.rgb, w.rgb, w.mask) if known else None
                d_ok = float(np.mean(np.abs(w.depth[w.mask] - rec.target.depth[w.mask]) < 1e-3)) if known else None
                stats.append({"step": rec.index, "view": rec.view.name, "known_pixels": known,
                              "edit_region_pixels": int(regions[rec.view.name].sum()), "cvcs": score,
                              "depth_within_1e-3": d_ok, "merged_pixels": int(rec.merged_mask.sum())})
                edit_lines.append({"asset": render.asset_id, "task": "edit", "edit": eid, "edit_kind": edit.kind,
                                   "step": rec.index, "view": rec.view.name, **anchor_paths,
                                   "edit_mask": region_paths[rec.view.name], "known_pixels": known,
                                   "anchor_view": anchor.name, "R": rec.R.tolist(), "T": rec.T.tolist(), **cameras,
                                   "cvcs": score})
        for line, done in zip(edit_lines, written):
            line.update(done.result())  # the step files' paths
        cloud = engine.cloud
        edir.write_cloud(cloud.xyz, cloud.rgb, cloud.normal, cloud.step)
        report = None
        if cfg.report_samples > 0:
            report = edit_report(full, edit.removed, edited, cloud.xyz, loop, gt_depth, cfg.report_samples,
                                 cfg.coverage_threshold, asset_rng(cfg.seed, key, f"edit-report:{k}"))
        summary = {"edit": eid, **edit.record(), "seeding": {"seed": cfg.seed, "purpose": f"edit:{k}"},
                   "mesh": (edir.root / "mesh.glb").relative_to(out.root).as_posix(), "steps": stats,
                   "points": len(cloud), "report": report}
        write_json(marker, {"fingerprint": ident, "summary": summary, "lines": edit_lines})  # last: the marker
        summaries.append(summary)
        lines += edit_lines
    root = out.root / "edits"
    for stale in sorted(root.glob("e*")) if root.is_dir() else []:  # edits of an earlier run with more of them
        if stale.is_dir() and stale.name[1:].isdigit() and int(stale.name[1:]) >= cfg.edits:
            shutil.rmtree(stale)
    return summaries, lines
