"""``gcdata variants INPUTS... OUT``: many garments made from few, for training data.

Real garments are few; a learned completer needs many. Variant ``i`` takes source ``i mod n`` (the asset files
under INPUTS, sorted by resolved path, however they were spelled) and, from the generator
``named_rng(seed, "variant/<i>/<source id>")``:

* **fabrics**: each UV-mapped part gets, with probability ``fabric_probability``, a procedural fabric of
  :mod:`gcdata.samples` (plaid, stripes, dots, denim, rib, houndstooth) painted into its UVs; the other parts keep
  their texture or colour with its hue turned at random (``hue_jitter``);
* **a smooth deformation** in the garment's Y-up frame, normalised by its bounding box (u in about [-0.5, 0.5]):
  per-axis scale in ``scale_range``; a taper (x, z scaled by 1 + t u_y, |t| <= ``taper``); a bend (x and z shifted
  by b u_y^2, |b| <= ``bend``); a low-frequency wobble (each axis shifted by a u sin(2 pi f . u + phi), a <= ``wobble``);
* **a plane cut**, with probability ``cut_probability``: the faces beyond a plane across one axis (-y: a shorter hem
  or legs; +-x: shorter sleeves) removed, at a random ``cut_fraction`` of the extent -- the edit code's face removal
  (:func:`gcdata.simulate.edit.remove_faces`).

Each variant is written as ``OUT/<source id>_v<i>/<source id>_v<i>.glb`` (the toolkit's GLB writer, Y-up, so it
renders in the same frame as its source) and described in ``OUT/variants.json`` (source, every draw). The same
inputs, config and seed give the same bytes; existing variants are kept (a killed run resumes).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .camera import transform_points
from .config import key
from .errors import ConfigError
from .seeding import named_rng

VARIANTS_SCHEMA = "gcdata-variants/1"


@dataclass
class VariantsConfig:
    """``gcdata variants``: garments made from garments (procedural fabrics, smooth deformations, plane cuts)."""


    count: int = key(40, help="variants to write (sources taken in turn)")
    seed: int = key(0, help="seeds every draw (recorded in variants.json)")
    fabric_probability: float = key(0.6, help="chance that a UV-mapped part gets a procedural fabric")
    hue_jitter: float = key(0.5, help="largest hue turn of the parts that keep their own colours (1 = a full turn)")
    texture_size: int = key(256, help="size of the painted fabric textures, pixels")
    scale_range: tuple[float, float] = key((0.85, 1.15), help="per-axis scale range")
    taper: float = key(0.25, help="largest taper (x, z scaled by 1 + t * u_y)")
    bend: float = key(0.2, help="largest bend (x, z shifted by b * u_y^2), in bounding-box units")
    wobble: float = key(0.03, help="largest low-frequency wobble amplitude, bounding-box units")
    cut_probability: float = key(0.35, help="chance of a plane cut (shorter hem, legs or sleeves)")
    cut_fraction: tuple[float, float] = key((0.08, 0.25), help="fraction of the extent cut off")
    force: bool = key(False, help="write variants again although they exist")

    def validate(self) -> None:
        if self.count < 1:
            raise ValueError(f"key 'count': at least 1, got {self.count}")
        for k in ("fabric_probability", "cut_probability"):
            if not 0.0 <= getattr(self, k) <= 1.0:
                raise ValueError(f"key '{k}': a probability in [0, 1], got {getattr(self, k)}")
        lo, hi = self.scale_range
        if not 0.1 <= lo <= hi:
            raise ValueError(f"key 'scale_range': 0.1 <= LO <= HI, got {self.scale_range}")
        lo, hi = self.cut_fraction
        if not 0.0 <= lo <= hi < 0.6:
            raise ValueError(f"key 'cut_fraction': 0 <= LO <= HI < 0.6, got {self.cut_fraction}")


def _hue_turn(rgb: np.ndarray, turn: float) -> np.ndarray:
    """Rotate the hue of sRGB colours in [0, 1] (..., 3) by ``turn`` of a circle (about the grey axis)."""
    a = 2.0 * np.pi * turn
    k = np.ones(3) / np.sqrt(3.0)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    m = np.eye(3) * np.cos(a) + np.sin(a) * kx + (1 - np.cos(a)) * np.outer(k, k)  # Rodrigues' rotation
    return np.clip(rgb @ m.T, 0.0, 1.0)


def deform(vertices: np.ndarray, rng: np.random.Generator, cfg: VariantsConfig) -> tuple[np.ndarray, dict]:
    """The smooth deformation of Y-up vertices (see the module docstring) and its draws."""
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    centre, extent = (lo + hi) / 2.0, float(np.max(hi - lo)) or 1.0
    u = (vertices - centre) / extent
    scale = rng.uniform(*cfg.scale_range, size=3)
    taper = rng.uniform(-cfg.taper, cfg.taper)
    bend = rng.uniform(-cfg.bend, cfg.bend, size=2)
    freq = rng.uniform(0.5, 1.5, size=(3, 3))
    phase = rng.uniform(0, 2 * np.pi, size=3)
    amp = rng.uniform(0, cfg.wobble, size=3)
    y = u[:, 1:2]
    w = u * scale
    w[:, [0, 2]] *= 1.0 + taper * y
    w[:, 0] += bend[0] * y[:, 0] ** 2
    w[:, 2] += bend[1] * y[:, 0] ** 2
    w += amp * np.sin(2 * np.pi * u @ freq.T + phase)
    draws = {"scale": scale.tolist(), "taper": taper, "bend": bend.tolist(), "wobble_amplitude": amp.tolist(),
             "wobble_frequency": freq.tolist(), "wobble_phase": phase.tolist()}
    return w * extent + centre, draws


def make_variant(asset, index: int, cfg: VariantsConfig):
    """(the variant of ``asset`` number ``index`` as a list of Y-up mesh parts, its record)."""
    from .samples import FABRICS
    from .simulate.edit import remove_faces

    rng = named_rng(cfg.seed, f"variant/{index}/{asset.asset_id}")
    record: dict = {"index": index, "source": asset.asset_id, "source_file": str(asset.source), "parts": []}
    parts = []
    for p in asset.parts:
        rec = {"part": p.name}
        m = p.material
        if p.uv is not None and rng.random() < cfg.fabric_probability:
            name = sorted(FABRICS)[int(rng.integers(len(FABRICS)))]
            img = FABRICS[name](rng, cfg.texture_size)
            m = replace(m, texture=np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8),
                        base_color=np.ones(3), texture_source=f"fabric:{name}")
            rec["fabric"] = name
        else:
            turn = float(rng.uniform(-cfg.hue_jitter, cfg.hue_jitter))
            rec["hue_turn"] = turn
            if m.texture is not None:
                m = replace(m, texture=np.rint(_hue_turn(m.texture / 255.0, turn) * 255).astype(np.uint8))
            from .imageio import linear_to_srgb, srgb_to_linear

            m = replace(m, base_color=srgb_to_linear(_hue_turn(linear_to_srgb(np.asarray(m.base_color)), turn)))
            vc = None if p.vertex_colors is None else _hue_turn(p.vertex_colors, turn)
            p = replace(p, vertex_colors=vc)
        parts.append(replace(p, material=m, vertices=transform_points(asset.to_y_up, p.vertices)))
        record["parts"].append(rec)
    asset = replace(asset, parts=parts, to_y_up=np.eye(4))
    verts, faces, _ = asset.merged()
    new_verts, record["deformation"] = deform(verts, rng, cfg)
    start, moved = 0, []
    for p in asset.parts:
        moved.append(replace(p, vertices=new_verts[start:start + len(p.vertices)]))
        start += len(p.vertices)
    asset = replace(asset, parts=moved)
    if rng.random() < cfg.cut_probability:
        axis_name = ["-y", "+x", "-x"][int(rng.integers(3))]
        axis = {"-y": np.array([0, -1.0, 0]), "+x": np.array([1.0, 0, 0]), "-x": np.array([-1.0, 0, 0])}[axis_name]
        frac = float(rng.uniform(*cfg.cut_fraction))
        verts, faces, _ = asset.merged()
        t = verts[faces].mean(axis=1) @ axis
        proj = verts @ axis
        lo, hi = float(proj.min()), float(proj.max())
        removed = np.nonzero(t > hi - frac * (hi - lo))[0]
        if 0 < len(removed) < 0.6 * len(faces):
            asset = remove_faces(asset, removed)
            record["cut"] = {"axis": axis_name, "fraction": frac, "removed_faces": int(len(removed))}
    return asset.parts, record


def write_variants(inputs: list[str | Path], out: str | Path, cfg: VariantsConfig, log=print) -> list[Path]:
    """Write ``cfg.count`` variants of the assets under ``inputs`` into ``out`` (see the module docstring)."""
    from .exchange import find_assets, load_asset
    from .exchange.gltf import write_glb
    from .identity import assign_ids
    from .layout import read_json, write_json

    # by resolved path: "../shared/x.obj" and "/work/shared/x.obj" are one file, and must not reorder the sources
    # (which source a variant takes); the order of absolute paths is what the shipped weights' data were made with
    files = sorted({f for i in inputs for f in find_assets(Path(i))}, key=lambda f: str(f.resolve()))
    if not files:
        raise ConfigError(f"{', '.join(map(str, inputs))}: no asset files to make variants of")
    ids = assign_ids(files)
    out = Path(out)
    doc_path = out / "variants.json"
    doc = read_json(doc_path) if doc_path.is_file() else {}
    records = {r["name"]: r for r in doc.get("variants", [])}
    cache: dict[Path, object] = {}
    paths = []
    for i in range(cfg.count):
        f = files[i % len(files)]
        name = f"{ids[f]}_v{i:03d}"
        path = out / name / f"{name}.glb"
        if path.is_file() and name in records and not cfg.force:
            paths.append(path)
            continue
        if f not in cache:  # every source once (variants take the sources in turn)
            cache[f] = load_asset(f, ids[f])
        parts, rec = make_variant(cache[f], i, cfg)
        write_glb(parts, path)
        records[name] = {"name": name, **rec}
        write_json(doc_path, {"schema": VARIANTS_SCHEMA, "seed": cfg.seed,
                              "config": {k: v for k, v in cfg.__dict__.items() if k != "force"},
                              "variants": [records[k] for k in sorted(records)]})
        log(f"{path}")
        paths.append(path)
    return paths


def variant_sources(variants_json: str | Path) -> dict[str, str]:
    """{sha256 of an asset file: the source garment's id} for every variant a ``variants.json`` lists and for its
    sources (where their files still exist): what tells, from an asset's recorded ``sha256``, which garment it was
    made from -- so a split can keep every variant of a garment with it (:mod:`gcdata.splits`)."""
    from .identity import content_key
    from .layout import LayoutError, check_fields, read_json

    path = Path(variants_json)
    if path.is_dir():
        path = path / "variants.json"
    if not path.is_file():
        raise LayoutError(f"{path}: file not found (a `gcdata variants` output's variants.json)")
    doc = check_fields(read_json(path), {"schema": "string", "variants": "list[object]"},
                       f"{path} (a {VARIANTS_SCHEMA} file)")
    if doc["schema"] != VARIANTS_SCHEMA:
        raise LayoutError(f"{path}: key 'schema': expected {VARIANTS_SCHEMA!r}, got {doc['schema']!r}")
    out: dict[str, str] = {}
    hashed: set[str] = set()
    for i, rec in enumerate(doc["variants"]):
        check_fields(rec, {"name": "string", "source": "string"}, f"{path}: variants[{i}]")
        glb = path.parent / rec["name"] / f"{rec['name']}.glb"
        if not glb.is_file():
            raise LayoutError(f"{glb}: file not found (listed in {path}; run `gcdata variants` again)")
        out[content_key(glb)] = rec["source"]
        src = rec.get("source_file")
        if isinstance(src, str) and src not in hashed and Path(src).is_file():  # each source hashed once
            hashed.add(src)
            out.setdefault(content_key(src), rec["source"])
    return out
