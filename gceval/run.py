"""``gceval run``: the evaluation protocol over a test split, one engine job per asset, and the run's summary.

The test split is the embedded sample garments (default), a folder of garment files (``--assets``: their protocol
ground truth is rendered into ``RESULTS/ground_truth``, cached), or a protocol render made earlier (``--data``: one
made under other conditions is refused, the mismatch named). Results: :mod:`gceval.results`; summary schema:
``docs/results.md``.
"""
from __future__ import annotations

import math
import platform
import time
from pathlib import Path

import numpy as np

from gcdata.config import fingerprint, to_dict
from gcdata.engine import RUNTIME_KEYS
from gcdata.engine import BatchSummary, Job, Task, run_batch
from gcdata.errors import ConfigError, GcdataError, LayoutError
from gcdata.imageio import ensure_dir, write_png
from gcdata.layout.render import AssetDir, RenderDir

from . import __version__
from .config import EvalConfig
from .protocol import EVAL6_ANGLES, EVAL12_ANGLES, protocol_source
from .methods import METHODS
from .results import RunDir

GT_FOLDER = "ground_truth"
SAMPLES_FOLDER = "samples"
# the evaluation views renders made before protocols owned their views were given (gcdata's eval12 and eval6)
LEGACY_VIEW_TABLES = {"eval12": EVAL12_ANGLES, "eval6": EVAL6_ANGLES}  # the default protocol's tables


def gt_folder(cfg: EvalConfig) -> str:
    """RESULTS/ground_truth for the default protocol; RESULTS/ground_truth-NAME for another (its own views)."""
    from gcdata.paths import safe_component

    from .protocol import DEFAULT_PROTOCOL

    name = cfg.protocol.definition().name
    return GT_FOLDER if name == DEFAULT_PROTOCOL else safe_component(f"{GT_FOLDER}-{name}", "key 'protocol.name'")


def protocol_mismatches(meta: dict, cfg: EvalConfig) -> list[str]:
    """How a rendered asset's settings differ from the protocol's ('key: rendered X, protocol Y')."""
    have = meta.get("settings", {})
    out = []
    for k, want in cfg.protocol.render_settings().items():
        # renders made before lighting and sampler were settings: uniform environment, independent samples; a render
        # without the rays_in_box key cast whole-frame rays
        got = have.get(k, {"lighting": "uniform", "random_lighting": False, "sampler": "independent",
                           "rays_in_box": False}.get(k))
        if k == "trajectories":
            if not set(want) <= set(got or []):
                out.append(f"trajectories: rendered {got}, protocol needs {' and '.join(want)}")
        elif k == "view_tables":
            tables = have.get("view_tables") or LEGACY_VIEW_TABLES
            for t, angles in want.items():
                if t in tables and (len(tables[t]) != len(angles) or
                                    not np.allclose(np.asarray(tables[t], float), np.asarray(angles, float))):
                    out.append(f"view_tables.{t}: rendered at other angles than the protocol's")
        elif k == "random_views":
            continue
        elif got is None or (isinstance(want, float) and not math.isclose(float(got), want)) or \
                (not isinstance(want, float) and got != want):
            out.append(f"{k}: rendered {got!r}, protocol {want!r}")
    from gcdata.render import RenderConfig

    defaults = RenderConfig().output_settings()
    for k in ("integrator", "env_radiance", "max_depth", "target_extent"):
        if have.get(k) != defaults[k]:
            out.append(f"{k}: rendered {have.get(k)!r}, protocol {defaults[k]!r}")
    return out


def split_file(cfg: EvalConfig) -> Path | None:
    """The splits.json whose test assets are evaluated (``cfg.split``: auto, none or a path), or None for all."""
    from gcdata.splits import SPLITS_FILE

    if cfg.split == "none":
        return None
    if cfg.split == "auto":
        folder = cfg.data or cfg.assets
        found = Path(folder) / SPLITS_FILE if folder else None
        return found if found is not None and found.is_file() else None
    p = Path(cfg.split)
    if not p.is_file():
        raise ConfigError(f"key 'split': {p}: file not found (a splits.json from `gcdata split`, auto or none)")
    return p


def assets_folder(cfg: EvalConfig) -> Path:
    """The garment files of the test split: ``--assets``, or the embedded samples written under OUT."""
    if cfg.assets:
        return Path(cfg.assets)
    from gcdata.samples import write_samples

    assets = Path(cfg.out) / SAMPLES_FOLDER
    write_samples(assets, seed=0)
    return assets


def prepare_ground_truth(cfg: EvalConfig, show_progress: bool) -> tuple[Path, list[str], dict[str, str]]:
    """The protocol render folder, the ids of the assets to evaluate, and the assets that could not be rendered.
    With a split (:func:`split_file`) only its test assets; one that is not among the inputs fails by name."""
    from gcdata.render import load_render_config, render_dataset
    from gcdata.splits import split_assets

    out = Path(cfg.out)
    splits = split_file(cfg)
    test = set(split_assets(splits, "test")) if splits else None
    if test is not None and not test:
        raise ConfigError(f"{splits}: the test split is empty")
    if cfg.data:
        root = Path(cfg.data)
        render = RenderDir(root)
        render.check()
        ids = []
        complete, failed = [], {}
        for a in render.asset_dirs():  # a damaged marker is named, not skipped in silence
            try:
                if a.meta().get("status") == "complete":
                    complete.append(a)
            except LayoutError as e:
                failed[a.asset_id] = f"ground truth damaged: {e}"
        if test is not None:
            have = {a.asset_id for a in complete}
            failed = {aid: failed.get(aid, f"in the test split of {splits} but not a complete asset of {root}")
                      for aid in sorted(test - have)}
            complete = [a for a in complete if a.asset_id in test]
        for a in complete:
            bad = protocol_mismatches(a.meta(), cfg)
            if bad:
                # gcdata render casts the RGB rays through the garment's box by default; the protocol does not
                box = ", and `gcdata render --no-rays-in-box`" if any(b.startswith("rays_in_box:") for b in bad) else ""
                raise ConfigError(f"{a.meta_path}: rendered under other conditions than the protocol: "
                                  f"{'; '.join(bad)} (render it with `gceval run --assets`, or set --resolution, "
                                  f"--spp ... to match{box})")
            ids.append(a.asset_id)
        if not ids:
            first = next(iter(failed.values()), None)
            raise LayoutError(f"{root}: no complete asset to evaluate" + (f" (first of {len(failed)} failed: {first})"
                                                                         if first else ""))
        return root, ids, failed
    assets = assets_folder(cfg)
    rcfg = load_render_config(None, {**cfg.protocol.render_settings(), "workers": cfg.workers,
                                     **{k: getattr(cfg, k) for k in RUNTIME_KEYS}})
    summary = render_dataset([assets], out / gt_folder(cfg), rcfg, show_progress=show_progress, only=test)
    failed = {k: f"ground truth not rendered: {v}" for k, v in summary.failed.items()}
    for aid in sorted((test or set()) - set(summary.done + summary.skipped) - set(failed)):
        failed[aid] = f"in the test split of {splits} but not among the assets of {assets}"
    return out / gt_folder(cfg), sorted(summary.done + summary.skipped), failed


def build_method(cfg: EvalConfig):
    """The run's method: built with the options every method gets and, for one that declares its own (``Options``),
    those too (``method_options``)."""
    own = cfg.method_options()
    return METHODS.build(cfg.method, cfg.options, **({"method_options": own} if own is not None else {}))


class EvalTask(Task):
    verb = "evaluated"
    isolated = True  # the method may be anyone's plug-in: its crash or os._exit fails its asset, not the run

    def __init__(self, cfg: EvalConfig, gt_root: Path, run: RunDir, backend: dict | None = None):
        self.cfg, self.gt_root, self.run_dir = cfg, Path(gt_root), run
        self.backend = backend  # the driver's gcdata.render.variant.setup_backend() state
        self.name = cfg.run_name()
        self._method = None

    def __getstate__(self):
        return {**self.__dict__, "_method": None}

    def method(self):
        if self._method is None:
            self._method = build_method(self.cfg)
        return self._method

    def fingerprint(self, gt: AssetDir, metrics: bool = True) -> str:
        """What a finished asset's results depend on; ``metrics=False``: what its outputs depend on (the method's
        settings and the ground truth, not the metric set they were scored with)."""
        meta = gt.meta()
        settings = self.cfg.method_settings()
        if not metrics:
            settings.pop("metrics")
        return fingerprint({**settings, "gt": {"source": meta["source"]["sha256"],
                                               "render": meta.get("settings_fingerprint")}})

    def completed(self, job: Job) -> dict | None:
        out = self.run_dir.asset(job.key)
        if self.cfg.force or not out.is_complete():
            return None
        m = out.meta()
        return m if m.get("settings_fingerprint") == self.fingerprint(AssetDir(self.gt_root / job.key)) else None

    def output(self, job: Job):
        return self.run_dir.asset(job.key)

    def setup_worker(self, threads: int) -> None:
        from gcdata.render.variant import setup_backend

        setup_backend("auto", self.cfg.kernel_cache, threads, state=self.backend)

    def execute(self, job: Job, progress) -> dict:
        """A finished asset whose outputs were made under these settings, and only the metric set changed since, is
        scored again from its saved outputs (:func:`gceval.evaluate.rescore_asset`: the method is not run, nothing
        is cleared; a kill leaves its old marker, whose fingerprint no longer matches); any other runs afresh."""
        from .evaluate import MethodError, rescorable, rescore_asset

        gt = AssetDir(self.gt_root / job.key)
        out = self.run_dir.asset(job.key)
        outputs_fp = self.fingerprint(gt, metrics=False)
        if not rescorable(out, self.cfg, self.method(), outputs_fp):
            return super().execute(job, progress)
        keep: dict = {}
        try:
            metrics = rescore_asset(gt, self.method(), self.name, self.cfg, out, self.fingerprint(gt), outputs_fp,
                                    keep)
        except MethodError:  # the saved outputs cannot be read back as scored (a mesh outside the layout): run afresh
            return super().execute(job, progress)
        self.sheet_block(job.key, metrics, keep)
        return metrics

    def run(self, job: Job, progress) -> dict:
        from .evaluate import evaluate_asset

        gt = AssetDir(self.gt_root / job.key)
        out = self.run_dir.asset(job.key)
        keep: dict = {}
        metrics = evaluate_asset(gt, self.method(), self.name, self.cfg, out, self.fingerprint(gt),
                                 self.fingerprint(gt, metrics=False), keep)
        self.sheet_block(job.key, metrics, keep)
        return metrics

    def sheet_block(self, aid: str, metrics: dict, scored: dict | None = None) -> None:
        """This asset's block of the contact sheet, made here in the worker (the run's sheet stacks the blocks; one
        the worker could not make is made there, and a failure is reported there). ``scored``: the scoring's
        ``keep`` (:func:`gceval.evaluate.score_outputs`): its scene of the mesh draws the shaded views."""
        from .sheet import asset_block

        out = self.run_dir.asset(aid)
        scored = scored or {}
        scene = scored.get("renderer") if scored.get("mesh_file") == out.mesh_path else None
        try:
            doc = build_summary(self.cfg, self.method(), self.gt_root, [aid], {aid: metrics}, {})
            write_png(out.sheet_path, np.asarray(asset_block(doc, self.run_dir, self.gt_root, aid, scene)))
        except Exception:  # a by-product after the asset's marker: never its failure (the driver makes and reports it)
            out.sheet_path.unlink(missing_ok=True)

    def detail(self, key: str, r: dict) -> str | None:
        from .metrics.table import format_value, table_metrics

        chosen = self.cfg.protocol.definition().table_keys
        line = lambda t, label: f"{label} " + " ".join(f"{m.label} {format_value(m.key, (r.get(t) or {}).get(m.key))}"
                                                      for m in table_metrics(t) if m.key in chosen(t))
        return f"{line('reconstruction', 'recon')} | {line('nvs', 'NVS')}"


def _split_record(cfg: EvalConfig) -> dict | None:
    import hashlib

    p = split_file(cfg)
    if p is None:
        return None
    return {"file": str(p.resolve()), "sha256": hashlib.sha256(p.read_bytes()).hexdigest(), "split": "test"}


def _mean(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def alignment_record(cfg: EvalConfig, done: dict) -> dict:
    """How the outputs were placed in the ground truth's frame: ``mode`` none or similarity, ``label`` ("aligned to
    the ground truth" for a similarity: a protocol variant, never ranked beside unaligned runs), the --frame file,
    and whether novel views were scored at the method's own cameras."""
    from .align import ALIGNED_LABEL
    from .evaluate import OWN_VIEWS_SOURCE

    frame = None
    if cfg.frame:
        from .align import read_frame_file

        doc = read_frame_file(cfg.frame)
        frame = {"file": doc["file"], "sha256": doc["sha256"]}
    own = sorted(k for k, r in done.items() if r["nvs"].get("source") == OWN_VIEWS_SOURCE)
    return {"mode": cfg.align, "label": ALIGNED_LABEL if cfg.align != "none" else None, "frame": frame,
            "nvs_at_method_cameras": own}


def build_summary(cfg: EvalConfig, method, gt_root: Path, ids: list[str], results: dict[str, dict],
                  failed: dict[str, str], benchmark: dict | None = None) -> dict:
    """summary.json: the run's method, protocol, toolkit, inputs, means over assets and per-asset values."""
    from gcdata import __version__ as gcdata_version
    from gcdata.render.job import versions

    from .metrics.table import conventions

    done = {k: results[k] for k in ids if k in results}
    prot = cfg.protocol.definition()
    recon_keys, nvs_keys = prot.table_keys("reconstruction"), prot.table_keys("nvs")
    spec = METHODS.resolve(cfg.method)
    return {
        "schema": "gceval-summary/1",
        "method": {"name": cfg.run_name(), "method": cfg.method, "spec": spec.spec, "origin": spec.origin,
                   "options": to_dict(cfg.options),
                   **({"method_options": to_dict(method.method_options)}
                      if getattr(method, "method_options", None) is not None else {}),
                   "options_read": method.options_read(),
                   "describe": method.describe(),
                   "uses_ground_truth": bool(getattr(method, "uses_ground_truth", False)),
                   "seed": cfg.seed},
        "protocol": {**to_dict(cfg.protocol), "name": prot.name, "file": protocol_source(cfg.protocol.name),
                     "description": prot.description, "citation": prot.citation, "views": prot.record(),
                     "metrics": prot.metrics(),
                     "ground_truth": {"renderer": "gcdata render (Mitsuba 3, direct lighting under a uniform white "
                                                  "environment)", "settings": cfg.protocol.render_settings()},
                     "reconstruction_rendering": "the method's mesh rendered unlit (surface colour only, "
                                                 f"{cfg.protocol.albedo_samples}x{cfg.protocol.albedo_samples} rays "
                                                 "per pixel, box filter); its colours carry the shading it saw",
                     "metric_conventions": {**conventions(),
                                            "images": f"stored sRGB composited over {cfg.protocol.background}, "
                                                      "full frame; per-asset values are means over views, run "
                                                      "values means over assets"}},
        "toolkit": {"gceval": __version__, "gcdata": gcdata_version, **versions(),
                    "platform": platform.platform()},
        "benchmark": benchmark,
        "alignment": alignment_record(cfg, done),
        "inputs": {"ground_truth": str(Path(gt_root).resolve()), "split": _split_record(cfg),
                   "assets": {k: r.get("inputs") for k, r in done.items()}},
        "reconstruction": {k: _mean(r["reconstruction"].get(k) for r in done.values()) for k in recon_keys},
        "nvs": {k: _mean(r["nvs"].get(k) for r in done.values()) for k in nvs_keys},
        "assets": {k: {"status": "complete", "reconstruction": r["reconstruction"], "nvs": r["nvs"],
                       "timings": r.get("timings"), "alignment": r.get("alignment"),
                       "texture_problems": r.get("texture_problems") or []} for k, r in done.items()},
        "failed": dict(sorted(failed.items())),
        "counts": {"assets": len(ids) + len([f for f in failed if f not in ids]), "complete": len(done),
                   "failed": len(failed)},
    }


def with_resolved_paths(cfg: EvalConfig) -> EvalConfig:
    """A copy of ``cfg`` whose method options name folders by absolute path (``options.pred``): what a run records
    (summary.json, the settings fingerprint, method.json) is then the same from every working directory."""
    import copy

    cfg = copy.deepcopy(cfg)
    if cfg.options.pred:
        cfg.options.pred = Path(cfg.options.pred).resolve().as_posix()
    return cfg


def run_eval(cfg: EvalConfig, show_progress: bool = True) -> tuple[BatchSummary, dict]:
    """Evaluate ``cfg.method`` under the protocol; returns the batch summary and the written summary.json."""
    from gcdata.render.variant import setup_backend

    from gcdata.locking import output_lock

    t0 = time.perf_counter()
    cfg = with_resolved_paths(cfg)
    backend = setup_backend("auto", cfg.kernel_cache)  # before this process's first Dr.Jit import
    method = build_method(cfg)  # a bad name, spec or option fails here, before any work
    run = RunDir(run_folder(cfg))  # a name that would leave --out fails here, before any work
    with output_lock(cfg.out):
        return _run_locked(cfg, run, method, show_progress, t0, backend)


def run_folder(cfg: EvalConfig) -> Path:
    """``OUT/NAME`` of the run: NAME one plain folder name (``..``, separators and the folders the results share
    are refused, naming the key), the folder confined to ``OUT`` (:mod:`gcdata.paths`)."""
    from gcdata.paths import confine, safe_component

    name = safe_component(cfg.run_name(), "key 'name' (the run's results folder under --out)")
    if name in (GT_FOLDER, SAMPLES_FOLDER) or name.startswith(GT_FOLDER + "-"):
        raise ConfigError(f"key 'name': {name!r} is the folder of the shared {name.split('-')[0].replace('_', ' ')} under --out; "
                          f"give the run another name")
    confine(cfg.out, name, "key 'name' (the run's results folder under --out)")  # a symbolic link out of it
    return Path(cfg.out) / name


def expected_cost(gt: Path) -> int:
    """What an asset's evaluation is expected to cost, for ordering the work: the garment's pixels over the ground
    truth's views (the points a method makes, the pixels it completes and the scoring all grow with them); 0 when the
    render does not record them."""
    try:
        views = AssetDir(gt).meta()["timings"]["views"]
        return int(sum(int(v.get("foreground_pixels", 0)) for v in views))
    except (GcdataError, KeyError, TypeError, ValueError):
        return 0


def _run_locked(cfg: EvalConfig, run: RunDir, method, show_progress: bool, t0: float,
                backend: dict) -> tuple[BatchSummary, dict]:
    bench = None
    if cfg.benchmark:  # every file checked against the test-set manifest before anything is rendered or scored
        from .benchmark import check_benchmark

        bench = check_benchmark(cfg.benchmark, assets_folder(cfg), cfg.protocol)
    gt_root, ids, failed = prepare_ground_truth(cfg, show_progress)
    ensure_dir(run.root)
    task = EvalTask(cfg, gt_root, run, backend)
    # the largest garments first: worker processes finish together instead of one running alone at the end (the
    # order of the work only; every result and the summary are the same in any order)
    order = sorted(ids, key=lambda aid: (-expected_cost(Path(gt_root) / aid), aid))
    jobs = [Job(aid, str(Path(gt_root) / aid), ()) for aid in order]
    summary = BatchSummary(run.root, task.verb, detail=task.detail)
    summary.failed.update(failed)
    summary = run_batch(jobs, task, cfg, run.root, show_progress, summary)
    doc = build_summary(cfg, method, gt_root, ids, summary.results, summary.failed, bench)
    run.write_summary(doc)
    if doc["assets"]:
        from .sheet import contact_sheet

        try:
            contact_sheet(run.root, gt_root)
        except GcdataError as e:
            summary.warnings.setdefault("(sheet)", []).append(f"no contact sheet: {e}")
    summary.seconds = time.perf_counter() - t0
    return summary, doc
