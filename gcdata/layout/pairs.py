"""The on-disk layout of a training-pairs dataset (``gcdata simulate``). A pairs folder is self-contained: it holds
every image a pair names (the anchor and target views are the render's bytes, hard-linked where possible), so it
can be copied alone to a training machine.

::

    PAIRS/
      index.jsonl                       derived: the pairs.jsonl lines of every complete asset (paths relative
                                        to PAIRS/; R, T, K and both c2w as in pose.json), rebuilt by every run
      splits.json                       the render's train/val/test split, when it has one (gcdata.splits)
      ASSET/
        anchor/rgb.png, depth.exr, mask.png   the anchor view I_0 (render bytes)
        step_NN_VIEW/warped_rgb.png     RGBA: warped colour (stored sRGB), alpha = known mask
        step_NN_VIEW/warped_depth.exr   warped z-depth (channel Z), 0 where unknown
        step_NN_VIEW/known_mask.png     255 where known
        step_NN_VIEW/pose.json          R, T (anchor -> target camera), absolute c2w of both, K
        step_NN_VIEW/target_rgb.png, target_depth.exr, target_mask.png   the ground truth I_i, D_i (render bytes)
        edits/eK/                       editing pairs (--task edit), one folder per edit:
          mesh.glb, removed_faces.npy     G' (normalised frame) and the removed face indices (GarmentAsset.merged order)
          known/rgb|depth|mask/VIEW.*   G' rendered at every loop view (the render's settings and seeds)
          region/VIEW.png               255 where the full garment shows removed surface
          step_NN_VIEW/...              as above; warped_* are the merged conditions I''_i, D''_i
          pointcloud.ply                the edit cloud; edit.json (written last): the draw, per-step statistics,
                                        the coverage/Chamfer report and this edit's index lines
        pairs.jsonl                     this asset's lines of index.jsonl (task recon, and task edit with edit,
                                        edit_kind and edit_mask)
        pointcloud.ply                  the final merged cloud (xyz, rgb, normal, step)
        meta.json                       written last: per-step statistics (CVCS, ...), cloud report, settings
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LayoutError
from ..exchange.ply import write_point_cloud
from ..imageio import link_or_copy, to_uint8, write_exr, write_png
from ..views import ViewFiles
from . import AssetFolder, read_jsonl, write_json, write_jsonl
from .render import BACKGROUND_DEPTH, DEPTH_CHANNEL, AssetDir

#: what every line of index.jsonl and pairs.jsonl holds for a reader (:class:`gcdata.dataset.PairDataset`): the
#: pair's identity and the paths of its files, relative to the pairs root (the cameras: ``K`` ... or a ``pose`` file)
INDEX_FIELDS = {"asset": "string", "task": "string", "step": "integer", "view": "string",
                **{k: "string" for k in ("warped_rgb", "warped_depth", "target_rgb", "target_depth", "target_mask",
                                         "anchor_rgb", "anchor_depth", "anchor_mask")},
                "edit_mask?": "string", "K?": "list[list[number]]", "pose?": "string"}


def read_index_lines(path: Path) -> list[dict]:
    """The lines of an index.jsonl or pairs.jsonl, each checked (:data:`INDEX_FIELDS`): LayoutError naming the file,
    the line and the key."""
    rows = read_jsonl(path, INDEX_FIELDS)
    for i, row in enumerate(rows, start=1):
        if "K" not in row and "pose" not in row:
            raise LayoutError(f"{path}: pair {i} ({row['asset']} step {row['step']}) has neither 'K' nor 'pose'")
    return rows


class PairAssetDir(AssetFolder):
    """One asset's folder of a pairs dataset (complete when meta.json says so and pairs.jsonl exists)."""

    ENTRIES = ("meta.json", "pairs.jsonl", "pointcloud.ply", "anchor", "step_*", "edits", "preview.png")
    KEEP_ON_REWRITE = ("edits",)  # each edit's edit.json says whether it can be reused (gcdata.simulate.edit)

    def __init__(self, pairs_root: Path, asset_id: str):
        self.pairs_root = Path(pairs_root)
        super().__init__(self.pairs_root / asset_id)

    @property
    def pairs_path(self) -> Path:
        return self.root / "pairs.jsonl"

    def step_dir(self, index: int, view_name: str) -> Path:
        return self.root / f"step_{index:02d}_{view_name}"

    def _rel(self, p: Path) -> str:
        return p.relative_to(self.pairs_root).as_posix()

    def _copy_view(self, render: AssetDir, files: ViewFiles, folder: Path, prefix: str) -> dict:
        """The render's rgb/depth/mask of one view as ``folder/PREFIXrgb.png`` etc.; their paths for the index."""
        out = {}
        for kind, rel, ext in (("rgb", files.rgb, ".png"), ("depth", files.depth, ".exr"), ("mask", files.mask, ".png")):
            dst = folder / f"{prefix}{kind}{ext}"
            link_or_copy(render.root / rel, dst)
            out[kind] = self._rel(dst)
        return out

    def write_anchor(self, render: AssetDir, files: ViewFiles) -> dict:
        """The anchor view's files; returns {'anchor_rgb', 'anchor_depth', 'anchor_mask'} relative paths."""
        return {f"anchor_{k}": v for k, v in self._copy_view(render, files, self.root / "anchor", "").items()}

    def write_step(self, index: int, view_name: str, rgb: np.ndarray, depth: np.ndarray, known: np.ndarray,
                   pose: dict, render: AssetDir, target: ViewFiles) -> dict:
        """One step's pair files; returns their paths relative to the pairs root, keyed as in index.jsonl."""
        d = self.step_dir(index, view_name)
        rgba = np.concatenate([to_uint8(np.clip(rgb, 0.0, 1.0)), np.where(known, 255, 0).astype(np.uint8)[..., None]], -1)
        write_png(d / "warped_rgb.png", rgba)
        write_exr(d / "warped_depth.exr", {DEPTH_CHANNEL: np.where(known, depth, BACKGROUND_DEPTH).astype(np.float32)})
        write_png(d / "known_mask.png", np.where(known, 255, 0).astype(np.uint8))
        write_json(d / "pose.json", pose)
        out = {"warped_rgb": self._rel(d / "warped_rgb.png"), "warped_depth": self._rel(d / "warped_depth.exr"),
               "known_mask": self._rel(d / "known_mask.png"), "pose": self._rel(d / "pose.json")}
        out.update({f"target_{k}": v for k, v in self._copy_view(render, target, d, "target_").items()})
        return out

    def write_cloud(self, xyz: np.ndarray, rgb: np.ndarray, normal: np.ndarray, step: np.ndarray) -> None:
        """``pointcloud.ply``: float xyz, uchar rgb, float normals and a short step index per point."""
        write_point_cloud(self.root / "pointcloud.ply", xyz, rgb, normal, step)

    def write_pairs(self, lines: list[dict]) -> None:
        write_jsonl(self.pairs_path, lines)

    def is_complete(self) -> bool:
        return super().is_complete() and self.pairs_path.is_file()

    def pairs(self) -> list[dict]:
        return read_index_lines(self.pairs_path)

    def line_path(self, line: dict, key: str) -> Path:
        """The file a ``pairs.jsonl`` line names under ``key``, confined to the pairs folder (else OutsideRootError
        naming pairs.jsonl, the key and the path)."""
        from ..paths import confine

        return confine(self.pairs_root, line[key], f"{self.pairs_path}: {key}")


class PairsDir:
    """The root of a pairs dataset."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def asset(self, asset_id: str) -> PairAssetDir:
        return PairAssetDir(self.root, asset_id)

    @property
    def index_path(self) -> Path:
        return self.root / "index.jsonl"

    def complete_assets(self) -> list[PairAssetDir]:
        if not self.root.is_dir():
            return []
        found = (self.asset(p.parent.name) for p in sorted(self.root.glob("*/meta.json")))
        return [a for a in found if a.is_complete()]

    def write_index(self, edit_share: float | None = None, seed: int = 0) -> dict:
        """Rebuild ``index.jsonl`` from every complete asset's ``pairs.jsonl`` (sorted by asset id); returns the count
        of lines per task. ``edit_share``: in a dataset with both tasks, the more plentiful kind is thinned so that
        edit pairs make up about that share -- each line kept or not by a draw of its own (a hash of ``seed`` and the
        line's asset, task, edit and step), so the choice of one line does not depend on the others; the assets'
        ``pairs.jsonl`` keep every pair."""
        from ..seeding import stable_hash

        lines = []
        for a in self.complete_assets():
            lines += a.pairs()
        n_edit = sum(l.get("task") == "edit" for l in lines)
        n_recon = len(lines) - n_edit
        if edit_share is not None and n_edit and n_recon:
            thin, keep_p = ("edit", edit_share / (1.0 - edit_share) * n_recon / n_edit) \
                if n_edit / len(lines) > edit_share else ("recon", n_edit * (1.0 - edit_share) / edit_share / n_recon)

            def kept(l: dict) -> bool:
                key = f"{seed}/{l['asset']}/{l.get('task')}/{l.get('edit', '')}/{l['step']}"
                return l.get("task") != thin or stable_hash(key) / 2.0 ** 63 < keep_p

            lines = [l for l in lines if kept(l)]
        write_jsonl(self.index_path, lines)
        counts: dict[str, int] = {}
        for l in lines:
            counts[l.get("task", "recon")] = counts.get(l.get("task", "recon"), 0) + 1
        return counts

    def read_index(self) -> list[dict]:
        if not self.index_path.is_file():
            raise LayoutError(f"{self.index_path}: file not found (run `gcdata simulate` first)")
        return read_index_lines(self.index_path)
