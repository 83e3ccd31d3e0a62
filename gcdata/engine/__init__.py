"""The one engine for per-asset batch work: render, simulate, evaluate and the report's per-asset figures all run
through :func:`run_batch`.

A command turns its inputs into :class:`Job` s (one per asset) and gives them to :func:`run_batch` with a
:class:`Task` that knows how to do one job and how to tell, from the on-disk layout's marker, that a job is already
done. The engine

* skips finished jobs (:meth:`Task.completed`), so a re-run, also after a kill, resumes;
* runs the rest in this process (``workers: 1``) or in worker processes (:mod:`.local`) that live across jobs and
  are recycled after ``worker_max_jobs`` (Mitsuba leaks memory over many scene loads) and die with the driver; a
  task that runs code from outside the toolkit (``Task.isolated``: ``gceval run``'s plug-in methods) always runs in
  a worker process, with ``workers: 1`` too, so that a segfault or ``os._exit`` in it fails one asset, not the run;
* isolates every failure to its job -- any exception, ``sys.exit``, or a worker process that dies -- and names it
  in one :class:`BatchSummary` with the warnings of the jobs that finished (:func:`run_job`, the one place a job is
  run, in this process, a worker process or a Ray worker);
* shows progress over jobs and over each job's units (views, steps).

The Ray backend (:mod:`.ray`, ``engine: ray``) runs the same Tasks on a cluster.
"""
from __future__ import annotations

import abc
import os
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Literal, cast, get_args

from ..config import Config, key
from ..errors import GcdataError
from .summary import BatchSummary

__all__ = ["Job", "Task", "EngineOptions", "BatchSummary", "run_batch", "run_job", "describe_failure", "ENGINES",
           "RUNTIME_KEYS"]
EngineName = Literal["local", "ray"]
ENGINES: tuple[str, ...] = get_args(EngineName)
#: engine keys that change where and how fast work runs, never its bytes (left out of output fingerprints)
RUNTIME_KEYS = ("workers", "worker_max_jobs", "kernel_cache", "engine", "address", "retries", "devices")


@dataclass(frozen=True)
class Job:
    """One asset's work. ``key`` names it in progress and the summary (the asset id); ``label`` is what a failure
    names when the error does not name a file itself (the source file or folder); ``args`` go to the task."""

    key: str
    label: str
    args: tuple = ()


@dataclass
class EngineOptions(Config):
    """Engine keys shared by every batch command's config."""

    workers: int = key(1, help="parallel worker processes (1: in this process; 0: one per CPU core, at most one per "
                               "asset; ray: tasks in flight, 0 = as many as the cluster's CPUs allow)", ge=0)
    worker_max_jobs: int = key(20, help="jobs a worker process does before it is replaced (0: never)", ge=0)
    kernel_cache: str | None = key(None, help="folder whose .drjit holds Dr.Jit's compiled kernels, shared by the "
                                              "workers (default: $GCDATA_KERNEL_CACHE, else your home)")
    engine: EngineName = key("local", help="where the per-asset work runs: local (processes on this machine) or ray "
                                           "(a Ray cluster: pip install 'garmentcrafter-toolkit[ray]')")
    address: str | None = key(None, help="ray: the cluster to join (e.g. auto, or HEAD:6379); default: a Ray instance "
                                         "started on this machine for the run")
    retries: int = key(2, help="ray: times a task whose worker died (crash, out of memory) runs again elsewhere",
                       ge=0)
    devices: str | None = key(None, help="local: GPUs to pin workers to, comma-separated (e.g. 0,1): one worker "
                                         "process per device, which sees only it (CUDA_VISIBLE_DEVICES); replaces "
                                         "workers")

    def validate(self) -> None:
        parse_devices(self.devices)


def local_workers(requested: int, jobs: int) -> int:
    """Worker processes a local batch of ``jobs`` starts: ``requested`` (0: one per CPU core), never more than the
    jobs (a worker without a job would only hold back the threads of the others)."""
    n = (os.cpu_count() or 1) if requested == 0 else requested
    return max(1, min(n, jobs))


def parse_devices(devices: str | None) -> list[str]:
    """``"0,1"`` -> ``["0", "1"]`` (device ids or UUIDs as CUDA_VISIBLE_DEVICES takes them; each once)."""
    if devices is None or str(devices).strip() == "":
        return []
    out = [d.strip() for d in str(devices).split(",")]
    if any(not d or any(c.isspace() for c in d) for d in out) or len(set(out)) != len(out):
        raise ValueError(f"key 'devices': comma-separated distinct device ids (e.g. 0,1), got {devices!r}")
    return out


class Task(abc.ABC):
    """How to do one kind of job. Subclasses must be picklable (they are sent to worker processes)."""

    verb = "done"  # 'rendered', 'simulated', 'evaluated'
    #: True: jobs run code from outside the toolkit (plug-ins) and always run in worker processes, whose crash
    #: fails the one job (in this process a segfault would end the whole batch without its summary)
    isolated = False

    def units(self, job: Job) -> int:
        """Progress units of one job (views, steps); 0 for none."""
        return 0

    def completed(self, job: Job) -> dict | None:
        """The result of finished work for ``job``, judged by the layout's marker (the job is skipped), or None.
        May raise :class:`GcdataError` (e.g. a collision): the job then fails with that reason, untouched."""
        return None

    def output(self, job: Job):
        """The :class:`gcdata.layout.AssetFolder` the job writes (None: it writes no asset folder)."""
        return None

    @abc.abstractmethod
    def run(self, job: Job, progress: Callable[[int], None]) -> dict:
        """Do the job; return its result (JSON-able; a ``warnings`` list is collected into the summary)."""

    def execute(self, job: Job, progress: Callable[[int], None]) -> dict:
        """What every backend calls: the job's output folder loses its marker and its old files
        (:meth:`gcdata.layout.AssetFolder.begin_rewrite`), then :meth:`run` writes it. A job the engine runs was not
        judged complete, so whatever the folder holds is stale: left by a killed run, or made under other settings."""
        folder = self.output(job)
        if folder is not None:
            folder.begin_rewrite()
        return self.run(job, progress)

    def setup_worker(self, threads: int) -> None:
        """Called once in each worker process, before its first job: a task that renders sets its backend up here
        (:func:`gcdata.render.variant.setup_backend`: kernel cache, variant, ``threads``); the engine itself knows
        nothing of it. In-process runs (``workers: 1``) rely on the driver's own set-up."""

    def uses_gpu(self) -> bool:
        """Whether a job needs a GPU (a CUDA variant): the Ray engine then asks one per task (``num_gpus``)."""
        return False

    def finished(self, job: Job, result: dict | None, failure: str | None) -> None:
        """Called in the driver after each job that ran (dataset indexes)."""

    def detail(self, key: str, result: dict) -> str | None:
        """One summary line for a result, or None."""
        return None


def describe_failure(e: BaseException, job: Job) -> str:
    """One line: a user-facing error as it is (it names its file), anything else with the job's label and type."""
    if isinstance(e, GcdataError):
        return str(e)
    if isinstance(e, SystemExit):
        return f"{job.label}: the job called sys.exit({e.code!r})"
    return f"{job.label}: {type(e).__name__}: {' '.join(str(e).split())}"


def run_job(task: Task, job: Job, progress: Callable[[int], None]) -> tuple[dict | None, str | None, str | None]:
    """Do one job: (result, None, None), or (None, failure line, traceback or None). Every exception and
    ``sys.exit`` stays with its job (a KeyboardInterrupt stops the batch)."""
    try:
        return task.execute(job, progress), None, None
    except (Exception, SystemExit) as e:
        trace = None if isinstance(e, (GcdataError, SystemExit)) else traceback.format_exc()
        return None, describe_failure(e, job), trace


def run_batch(jobs: list[Job], task: Task, options: EngineOptions, out_dir: Path, show_progress: bool = True,
              summary: BatchSummary | None = None) -> BatchSummary:
    """Run ``jobs`` with ``task`` under ``options``; never raises for a job's failure (KeyboardInterrupt stops the
    batch, finished work is kept)."""
    from .progress import Progress

    t0 = time.perf_counter()
    summary = summary or BatchSummary(Path(out_dir), task.verb, detail=task.detail)
    todo = []
    for job in jobs:
        try:
            result = task.completed(job)
        except GcdataError as e:
            summary.failed[job.key] = str(e)
            continue
        if result is not None:
            summary.skipped.append(job.key)
            summary.results[job.key] = result
        else:
            todo.append(job)
    units = sum(task.units(j) for j in todo)
    progress = Progress(len(jobs), len(jobs) - len(todo), units, enabled=show_progress, stream=sys.stderr)

    def finish(job: Job, result: dict | None, failure: str | None, trace: str | None = None) -> None:
        if failure is None:
            kept = cast(dict, result)  # a job without a failure has its result
            summary.done.append(job.key)
            summary.results[job.key] = kept
            warns = list(kept.get("warnings") or [])
            if warns:
                summary.warnings[job.key] = warns
                for w in warns:
                    progress.write(f"warning: {w}")
        else:
            summary.failed[job.key] = failure
            if trace:
                progress.write(trace.rstrip())
            progress.write(f"FAILED {job.key}: {failure}")
        task.finished(job, result, failure)
        progress.job_done()

    try:
        if getattr(options, "engine", "local") == "ray" and todo:
            from .ray import run_on_ray

            threads = max(1, (os.cpu_count() or 1) // max(1, options.workers))
            summary.engine = run_on_ray(todo, task, options.workers, options.worker_max_jobs, threads, options.retries,
                                        options.address, progress.units_done, finish)
        elif parse_devices(getattr(options, "devices", None)) and todo:
            from .local import run_in_workers

            devices = parse_devices(options.devices)
            threads = max(1, (os.cpu_count() or 1) // len(devices))
            run_in_workers(todo, task, len(devices), options.worker_max_jobs, threads, progress.units_done, finish,
                           devices=devices)
            summary.engine = {"engine": "local", "devices": devices}
        elif local_workers(options.workers, len(todo)) == 1 and not task.isolated:
            for job in todo:
                finish(job, *run_job(task, job, progress.units_done))
        elif todo:
            from .local import run_in_workers

            workers = local_workers(options.workers, len(todo))
            threads = max(1, (os.cpu_count() or 1) // workers)
            run_in_workers(todo, task, workers, options.worker_max_jobs, threads, progress.units_done, finish)
    finally:
        progress.close()
        summary.seconds = time.perf_counter() - t0
    return summary
