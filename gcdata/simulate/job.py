"""`gcdata simulate`: a rendered dataset -> training pairs, one engine job per rendered asset."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from ..config import fingerprint, key, load_config, to_dict
from ..engine import RUNTIME_KEYS, BatchSummary, EngineOptions, Job, Task, run_batch
from ..errors import LayoutError
from ..imageio import sweep_temp_files, write_bytes_atomic
from ..layout import read_json
from ..layout.pairs import PairsDir
from ..layout.render import AssetDir, RenderDir
from ..progressive import ProgressiveConfig
from ..splits import SPLITS_FILE, read_splits
from ..trajectory import LoopTrajectory
from .edit import EditKind
from .recon import render_identity, simulate_asset

TASKS = ("recon", "edit")


@dataclass
class SimulateConfig(EngineOptions):
    """Keys of ``configs/simulate.yaml`` (every `gcdata simulate` flag sets one of them)."""


    task: str = key("recon", help="pair types, comma-separated: recon (progressive reconstruction pairs), edit "
                                  "(editing pairs); recon,edit makes the joint dataset")
    edits: int = key(2, help="edit: edits per asset (each a region removed; without edit_share, edit pairs make up "
                             "edits / (1 + edits) of a joint index)", ge=0)
    edit_kinds: list[EditKind] = key(help="edit: kinds drawn in turn, part (a whole component or material) and "
                                          "local (a region cut through the cloth)", factory=lambda: ["part", "local"])
    edit_share: float | None = key(None, help="joint dataset: index.jsonl thins the more plentiful kind so that edit "
                                              "pairs are about this share (null: every pair; each asset's "
                                              "pairs.jsonl keeps all)", gt=0, lt=1)
    edit_thickness: float = key(0.02, help="edit: a local cut removes the surfaces this far behind the first one "
                                           "(normalised units)", ge=0)
    trajectory: LoopTrajectory = key("zigzag", help="which rendered trajectory the loop follows: zigzag or circular")
    random_views: int = key(4, help="rendered random views processed after the trajectory", ge=0)
    seed: int = key(0, help="seeds the surface samples of the final Chamfer / coverage report")
    force: bool = key(False, help="redo assets whose pairs are complete")
    report_samples: int = key(50_000, help="surface samples for the final Chamfer / coverage report (0: no report)",
                              ge=0)
    coverage_threshold: float = key(0.01, help="coverage: fraction of surface samples within this distance of a "
                                               "point (normalised units)", gt=0)
    progressive: ProgressiveConfig = key(help="the progressive engine's measures", factory=ProgressiveConfig)

    def validate(self) -> None:
        super().validate()
        for t in self.tasks():
            if t not in TASKS:
                raise ValueError(f"key 'task': each of its comma-separated names must be one of {', '.join(TASKS)}, "
                                 f"got {t!r}")
        if not self.tasks():
            raise ValueError("key 'task': names no pair type")
        if "edit" in self.tasks() and (self.edits == 0 or not self.edit_kinds):
            raise ValueError(f"key 'edits': the edit task needs at least one edit and one kind, got {self.edits}")

    def tasks(self) -> list[str]:
        """The pair types ``task`` names, in the order written."""
        return [t.strip() for t in str(self.task).split(",") if t.strip()]

    def output_settings(self) -> dict:
        """The keys that change the pairs' bytes (workers/force do not; edit_share changes only the derived index)."""
        d = to_dict(self)
        for k in (*RUNTIME_KEYS, "force", "edit_share"):
            d.pop(k)
        if not self.progressive.carve_new_points:  # (keys added later, off: datasets made before keep their identity)
            for k in CARVE_KEYS:
                d["progressive"].pop(k)
        return d


#: the new points' carving keys (:class:`gcdata.progressive.ProgressiveConfig`), left out of the identity while off
CARVE_KEYS = tuple(f.name for f in dataclasses.fields(ProgressiveConfig) if f.name.startswith("carve_"))


def load_simulate_config(path=None, overrides: dict | None = None) -> SimulateConfig:
    return load_config(SimulateConfig, path, overrides)


class SimulateTask(Task):
    verb = "simulated"

    def __init__(self, out_dir: Path, cfg: SimulateConfig, backend: dict | None = None):
        self.pairs = PairsDir(out_dir)
        self.cfg = cfg
        self.fingerprint = fingerprint(cfg.output_settings())
        self.backend = backend  # the driver's gcdata.render.variant.setup_backend() state; None: no Mitsuba used

    def setup_worker(self, threads: int) -> None:
        if self.backend is not None:  # only the edit task renders (G')
            from ..render.variant import setup_backend

            setup_backend("auto", self.cfg.kernel_cache, threads, state=self.backend)

    def units(self, job: Job) -> int:
        return 0

    def completed(self, job: Job) -> dict | None:
        done = self.pairs.asset(job.key)
        if self.cfg.force or not done.is_complete():
            return None
        meta = done.meta()
        try:
            render_meta = AssetDir(job.args[0]).meta()
        except LayoutError:
            return None
        if meta.get("settings_fingerprint") != self.fingerprint or meta.get("render") != render_identity(render_meta):
            return None
        return meta

    def output(self, job: Job):
        return self.pairs.asset(job.key)

    def run(self, job: Job, progress) -> dict:
        return simulate_asset(AssetDir(job.args[0]), self.pairs, self.cfg)

    def detail(self, key: str, r: dict) -> str | None:
        parts = []
        if r.get("cvcs_mean") is not None:
            rep = r.get("cloud_report") or {}
            cov = f", chamfer {rep['chamfer']:.4f}, coverage {rep['coverage']:.3f}" if "chamfer" in rep else ""
            parts.append(f"{len(r['steps'])} steps, CVCS {r['cvcs_mean']:.4f}{cov}")
        reps = [e["report"] for e in r.get("edits") or [] if e.get("report")]
        if reps:
            covered = [x["removed_seen_covered"] for x in reps if x["removed_seen_covered"] is not None]
            parts.append(f"{len(r['edits'])} edits, removed surface covered >= {min(covered):.3f}, chamfer of G' + "
                         f"cloud <= {max(x['chamfer_edited_plus_cloud'] for x in reps):.4f}" if covered else
                         f"{len(r['edits'])} edits")
        return "; ".join(parts) or None


def simulate_dataset(render_dir: Path, out_dir: Path, cfg: SimulateConfig, show_progress: bool = True,
                     command: str | None = None) -> BatchSummary:
    """Simulate every complete asset of a rendered dataset; failures are reported, never raised (a folder that is
    not a rendered dataset is a LayoutError)."""
    from ..locking import output_lock
    from ..paths import check_separate

    render = RenderDir(render_dir)
    render.check()
    check_separate([render_dir], out_dir, output_inside_input="refused")
    with output_lock(out_dir):
        return _simulate_locked(render, Path(render_dir), Path(out_dir), cfg, show_progress, command)


def _simulate_locked(render: RenderDir, render_dir: Path, out_dir: Path, cfg: SimulateConfig,
                     show_progress: bool, command: str | None) -> BatchSummary:
    sweep_temp_files(out_dir, recursive=False)  # an index write a kill interrupted
    backend = None
    if "edit" in cfg.tasks():
        from ..render.variant import setup_backend

        backend = setup_backend("auto", cfg.kernel_cache)  # before this process's first Dr.Jit import
    task = SimulateTask(Path(out_dir), cfg, backend)
    summary = BatchSummary(Path(out_dir), task.verb, detail=task.detail)
    complete = []
    for a in render.asset_dirs():  # a damaged marker is reported by name, not skipped in silence
        try:
            meta = a.meta()
        except LayoutError as e:
            summary.failed[a.asset_id] = f"render folder damaged: {e}"
            continue
        if meta.get("status") == "complete":
            complete.append(a)
    done_ids = {a.asset_id for a in complete} | set(summary.failed)
    if render.index_path.is_file():  # assets whose render failed, as the render run recorded them
        try:
            for aid, entry in read_json(render.index_path).get("assets", {}).items():
                if entry.get("status") == "failed" and aid not in done_ids:
                    summary.failed[aid] = f"render failed: {entry.get('reason', 'unknown')}"
        except LayoutError:
            pass
    splits = Path(render_dir) / SPLITS_FILE
    if splits.is_file():  # the pairs folder carries the render's split (self-contained; PairDataset reads it)
        read_splits(splits)
        write_bytes_atomic(Path(out_dir) / SPLITS_FILE, splits.read_bytes())
    jobs = [Job(a.asset_id, str(a.root), (str(a.root),)) for a in complete]
    summary = run_batch(jobs, task, cfg, Path(out_dir), show_progress, summary)
    task.pairs.write_index(cfg.edit_share, cfg.seed)
    from ..card import write_card

    write_card(out_dir, "pairs", command=command)
    return summary
