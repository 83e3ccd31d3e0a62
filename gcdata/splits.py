"""Train/val/test splits by asset (never by pair, so no garment is seen in training and scored in testing).

``gcdata split DATASET`` writes ``DATASET/splits.json`` once, from the dataset's complete assets and a seed; an
existing file is never reassigned (``--force`` draws it again). ``gcdata simulate`` carries it into the pairs
folder, :class:`gcdata.dataset.PairDataset` reads it (``split="train"``), and ``gceval run`` evaluates its ``test``
assets when the evaluated folder has one.

The draw: asset ids sorted, permuted by ``named_rng(seed, "splits")``; the first ``round(n * test)`` are test, the
next ``round(n * val)`` val, the rest train. The seed, fractions and method are recorded in the file.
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

    def validate(self) -> None:
        if self.val + self.test >= 1.0:
            raise ConfigError(f"keys 'val' + 'test': must leave assets for training, got {self.val} + {self.test}")


def draw_splits(asset_ids: list[str], seed: int, val: float, test: float) -> dict[str, list[str]]:
    """The split of ``asset_ids`` (see the module docstring); every id in exactly one split, each list sorted."""
    ids = sorted(set(asset_ids))
    order = [ids[i] for i in named_rng(seed, "splits").permutation(len(ids))]
    n_test, n_val = round(len(ids) * test), round(len(ids) * val)
    return {"train": sorted(order[n_test + n_val:]), "val": sorted(order[n_test:n_test + n_val]),
            "test": sorted(order[:n_test])}


def splits_document(asset_ids: list[str], cfg: SplitConfig) -> dict:
    return {"schema": SCHEMA, "seed": cfg.seed, "fractions": {"val": cfg.val, "test": cfg.test},
            "method": "sorted asset ids permuted by numpy default_rng(SeedSequence([seed, crc32('splits')])); first "
                      "round(n*test) test, next round(n*val) val, rest train",
            "splits": draw_splits(asset_ids, cfg.seed, cfg.val, cfg.test)}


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
    ids = [a.asset_id for a in RenderDir(root).complete_assets()]  # render and pairs folders mark assets alike
    if not ids:
        raise LayoutError(f"{root}: no complete asset (a `gcdata render` or `gcdata simulate` output folder)")
    doc = splits_document(ids, cfg)
    write_json(out, doc)
    from .card import refresh_card

    refresh_card(root)  # the dataset card states the split
    return out, doc
