"""Train/val/test splits by asset (never by pair, so no garment is seen in training and scored in testing).

``gcdata split DATASET`` writes ``DATASET/splits.json`` once, from the dataset's complete assets and a seed; an
existing file is never reassigned (``--force`` draws it again). ``gcdata simulate`` carries it into the pairs
folder, :class:`gcdata.dataset.PairDataset` reads it (``split="train"``), and ``gceval run`` evaluates its ``test``
assets when the evaluated folder has one.

The draw: asset ids sorted, permuted by ``named_rng(seed, "splits")``; the first ``round(n * test)`` are test, the
next ``round(n * val)`` val, the rest train. The seed, fractions and method are recorded in the file.

Variants of one garment (``gcdata variants``) are one garment: ``--groups VARIANTS_JSON...`` splits every variant
with its source (matched by the asset's recorded source ``sha256``), so validation scores garments never trained
on, not re-dyed, re-shaped copies of them. Then the draw permutes the sorted group ids instead, ``n`` counts
groups, and the file records each grouped asset's group.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .config import Config, key
from .errors import ConfigError, LayoutError
from .seeding import named_rng

SPLITS_FILE = "splits.json"
SPLIT_NAMES = ("train", "val", "test")
SCHEMA = "gcdata-splits/1"


@dataclass
class SplitConfig(Config):
    """``gcdata split``: the seeded split of a dataset's assets."""
    seed: int = key(0, help="seed of the split's permutation (recorded in splits.json)")
    val: float = key(0.1, help="fraction of assets in the val split", ge=0, lt=1)
    test: float = key(0.1, help="fraction of assets in the test split", ge=0, lt=1)
    force: bool = key(False, help="draw the split again although splits.json exists")
    groups: list[str] = key(help="variants.json files of `gcdata variants`: each variant goes to its source garment's "
                                 "split (fractions then count garments, not assets)", factory=list)

    def validate(self) -> None:
        if self.val + self.test >= 1.0:
            raise ConfigError(f"keys 'val' + 'test': must leave assets for training, got {self.val} + {self.test}")


def draw_splits(asset_ids: list[str], seed: int, val: float, test: float,
                groups: dict[str, str] | None = None) -> dict[str, list[str]]:
    """The split of ``asset_ids`` (see the module docstring); every id in exactly one split, each list sorted.
    ``groups`` ({asset id: group id}; an asset not in it is its own group) keeps each group in one split."""
    ids = sorted(set(asset_ids))
    group_of = {a: (groups or {}).get(a, a) for a in ids}
    names = sorted(set(group_of.values()))  # without groups: the ids themselves, the draw as before groups existed
    order = [names[i] for i in named_rng(seed, "splits").permutation(len(names))]
    n_test, n_val = round(len(names) * test), round(len(names) * val)
    which = {g: "test" if k < n_test else "val" if k < n_test + n_val else "train" for k, g in enumerate(order)}
    return {n: sorted(a for a in ids if which[group_of[a]] == n) for n in SPLIT_NAMES}


def splits_document(asset_ids: list[str], cfg: SplitConfig, groups: dict[str, str] | None = None) -> dict:
    doc = {"schema": SCHEMA, "seed": cfg.seed, "fractions": {"val": cfg.val, "test": cfg.test},
           "method": "sorted asset ids permuted by numpy default_rng(SeedSequence([seed, crc32('splits')])); first "
                     "round(n*test) test, next round(n*val) val, rest train",
           "splits": draw_splits(asset_ids, cfg.seed, cfg.val, cfg.test, groups)}
    if groups:
        doc["method"] = ("sorted group ids (groups.assets; an asset not there is its own group) permuted by numpy "
                         "default_rng(SeedSequence([seed, crc32('splits')])); first round(n*test) groups test, next "
                         "round(n*val) val, rest train")
        doc["groups"] = {"by": "source garment of gcdata variants (an asset's source sha256 looked up in the files)",
                         "files": list(cfg.groups), "assets": dict(sorted(groups.items()))}
    return doc


def asset_groups(assets, files: list[str]) -> dict[str, str]:
    """{asset id: source garment id} for the ``assets`` (AssetFolders of a render or pairs dataset) made by, or
    used as a source of, the variants in ``files``; ConfigError naming a file that matches none of them."""
    from .variants import variant_sources

    metas = {a.asset_id: a.meta() for a in assets}
    # a render's meta records the asset file's hash as source.sha256, a pairs folder's as render_source.sha256
    sha = {aid: (m.get("source") or m.get("render_source") or {}).get("sha256") for aid, m in metas.items()}
    out: dict[str, str] = {}
    for f in files:
        sources = variant_sources(f)
        hits = {aid: sources[h] for aid, h in sha.items() if h in sources}
        if not hits:
            raise ConfigError(f"key 'groups': {f}: none of its variants or sources is an asset of this dataset")
        out.update(hits)
    return out


def read_splits(path: str | Path) -> dict[str, list[str]]:
    """{split name: asset ids} from a splits.json (or the folder holding one), checked."""
    from .layout import check_fields, read_json

    path = Path(path)
    if path.is_dir():
        path = path / SPLITS_FILE
    if not path.is_file():
        raise LayoutError(f"{path}: file not found (write one with `gcdata split DATASET`)")
    doc = check_fields(read_json(path), {"schema": "string", **{f"splits.{n}": "list[string]" for n in SPLIT_NAMES}},
                       f"{path} (a {SCHEMA} splits file)")
    if doc["schema"] != SCHEMA:
        raise LayoutError(f"{path}: key 'schema': expected {SCHEMA!r}, got {doc['schema']!r}")
    splits = doc["splits"]
    seen: dict[str, str] = {}
    for name in SPLIT_NAMES:
        for aid in splits[name]:
            if aid in seen:
                raise LayoutError(f"{path}: asset {aid!r} is in both {seen[aid]} and {name}")
            seen[aid] = name
    return {n: list(splits[n]) for n in SPLIT_NAMES}


def split_assets(path: str | Path, name: str) -> list[str]:
    """The asset ids of split ``name`` in a splits.json (or its folder)."""
    if name not in SPLIT_NAMES:
        raise ConfigError(f"split must be one of {', '.join(SPLIT_NAMES)}, got {name!r}")
    return read_splits(path)[name]


def read_groups(path: str | Path) -> dict[str, str]:
    """{asset id: group id} of a splits.json (or its folder) drawn with ``groups``; {} for one drawn without."""
    from .layout import read_json

    path = Path(path)
    return dict(read_json(path / SPLITS_FILE if path.is_dir() else path).get("groups", {}).get("assets", {}))


def split_groups(path: str | Path, name: str) -> list[str]:
    """The garments of split ``name``: its assets' group ids where the split was drawn with ``groups`` (an
    ungrouped asset is its own), sorted."""
    grouped = read_groups(path)
    return sorted({grouped.get(a, a) for a in split_assets(path, name)})


def write_dataset_splits(dataset: str | Path, cfg: SplitConfig) -> tuple[Path, dict]:
    """Write ``DATASET/splits.json`` from the complete assets of a render or pairs dataset; an existing file is kept
    (and returned) unless ``cfg.force``."""
    from .layout import read_json, write_json
    from .layout.render import RenderDir

    root = Path(dataset)
    out = root / SPLITS_FILE
    if out.is_file() and not cfg.force:
        read_splits(out)
        return out, read_json(out)
    assets = RenderDir(root).complete_assets()  # render and pairs folders mark assets alike
    ids = [a.asset_id for a in assets]
    if not ids:
        raise LayoutError(f"{root}: no complete asset (a `gcdata render` or `gcdata simulate` output folder)")
    groups = asset_groups(assets, cfg.groups) if cfg.groups else None
    doc = splits_document(ids, cfg, groups)
    write_json(out, doc)
    from .card import refresh_card

    refresh_card(root)  # the dataset card states the split
    return out, doc
