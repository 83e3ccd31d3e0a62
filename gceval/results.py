"""The on-disk layout of evaluation results (``gceval run``).

::

    RESULTS/
      ground_truth/              the protocol render (a `gcdata render` folder), shared by every method
      samples/                   the embedded sample garments (the default test split), when no --assets/--data
      NAME/                      one run: a method with its options (``EvalConfig.run_name``)
        summary.json             derived from the asset markers, rebuilt by every run (schema: docs/results.md)
        ASSET/
          points.ply             the method's point cloud, as scored
          mesh.ply               its mesh (per-vertex colours), as rendered
          mesh.glb               the same mesh as binary glTF (for viewers: the leaderboard's 3D view)
          nvs/eval6_NNN.png      the novel views it synthesized (only if it synthesizes)
          renders/VIEW.png       the mesh rendered unlit at the protocol's views where they are scored: the
                                 reconstruction views (eval12_*), and the novel views (eval6_*) of a method that
                                 synthesizes none
          method.json            what the method reported about itself
          metrics.json           written last: per-view metrics, Chamfer, the inputs' hashes, status
          sheet.png              this asset's block of the run's contact sheet

``gceval run --method precomputed --pred RESULTS/NAME`` reads ``points.ply``, ``mesh.*`` and ``nvs/`` back.
"""
from __future__ import annotations

from pathlib import Path

from gcdata.layout import AssetFolder, read_json, write_json


class ResultAssetDir(AssetFolder):
    """One asset's results (finished when ``metrics.json`` says complete)."""

    ENTRIES = ("metrics.json", "points.ply", "mesh.ply", "mesh.glb", "nvs", "renders", "method.json", "work",
               "method_error.txt", "sheet.png")
    COMPLETE_FIELDS = {"reconstruction": "object", "nvs": "object", "settings_fingerprint": "string"}

    @property
    def meta_path(self) -> Path:
        return self.root / "metrics.json"

    @property
    def points_path(self) -> Path:
        return self.root / "points.ply"

    @property
    def mesh_path(self) -> Path:
        return self.root / "mesh.ply"

    @property
    def glb_path(self) -> Path:
        return self.root / "mesh.glb"

    def nvs_path(self, view_name: str) -> Path:
        return self.root / "nvs" / f"{view_name}.png"

    def render_path(self, view_name: str) -> Path:
        return self.root / "renders" / f"{view_name}.png"

    @property
    def method_path(self) -> Path:
        return self.root / "method.json"

    @property
    def sheet_path(self) -> Path:
        """This asset's block of the run's contact sheet (made beside its scoring, in the worker)."""
        return self.root / "sheet.png"

    @property
    def workdir(self) -> Path:
        return self.root / "work"


class RunDir:
    """One run's folder: RESULTS/NAME."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    @property
    def summary_path(self) -> Path:
        return self.root / "summary.json"

    def asset(self, asset_id: str) -> ResultAssetDir:
        return ResultAssetDir(self.root / asset_id)

    def write_summary(self, summary: dict) -> None:
        write_json(self.summary_path, summary)

    def summary(self) -> dict:
        return read_json(self.summary_path)
