"""The one engine for per-asset batch work: render, simulate and evaluate all run through :func:`run_batch`.

A command turns its inputs into :class:`Job` s (one per asset) and gives them to :func:`run_batch` with a
:class:`Task` that knows how to do one job and how to tell, from the on-disk layout's marker, that a job is already
done. The engine

* skips finished jobs (:meth:`Task.completed`), so a re-run, also after a kill, resumes;
* runs the rest in this process (``workers: 1``) or in worker processes (:mod:`.local`) that live across jobs and
  are recycled after ``worker_max_jobs`` (Mitsuba leaks memory over many scene loads) and die with the driver;
* isolates every failure to its job -- any exception, or a worker process that dies -- and names it in one
  :class:`BatchSummary` with the warnings of the jobs that finished;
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
from typing import Callable

from ..config import key
from ..errors import GcdataError
from .summary import BatchSummary

__all__ = ["Job", "Task", "EngineOptions", "BatchSummary", "run_batch", "describe_failure", "ENGINES",
           "RUNTIME_KEYS"]
ENGINES = ("local", "ray")
#: engine keys that change where and how fast work runs, never its bytes (left out of output fingerprints)
RUNTIME_KEYS = ("workers", "worker_max_jobs", "kernel_cache", "engine", "address", "retries")


@dataclass(frozen=True)
class Job:
    """One asset's work. ``key`` names it in progress and the summary (the asset id); ``label`` is what a failure
    names when the error does not name a file itself (the source file or folder); ``args`` go to the task."""

    key: str
    label: str
    args: tuple = ()


@dataclass
class EngineOptions:
    """Engine keys shared by every batch command's config."""

    workers: int = key(1, help="parallel worker processes (1: in this process)")
    worker_max_jobs: int = key(20, help="jobs a worker process does before it is replaced (0: never)")
    kernel_cache: str | None = key(None, help="folder whose .drjit holds Dr.Jit's compiled kernels, shared by the "
                                              "workers (default: $GCDATA_KERNEL_CACHE, else your home)")
    engine: str = key("local", help="where the per-asset work runs: local (processes on this machine) or ray (a Ray "
                                    "cluster: pip install 'garmentcrafter-toolkit[ray]')")
    address: str | None = key(None, help="ray: the cluster to join (e.g. auto, or HEAD:6379); default: a Ray instance "
                                         "started on this machine for the run")
    retries: int = key(2, help="ray: times a task whose worker died (crash, out of memory) runs again elsewhere")

    def validate_engine(self) -> None:
        if self.workers < 1:
            raise ValueError(f"key 'workers': must be >= 1, got {self.workers}")
        if self.worker_max_jobs < 0:
            raise ValueError(f"key 'worker_max_jobs': must be >= 0, got {self.worker_max_jobs}")
        if self.engine not in ENGINES:
            raise ValueError(f"key 'engine': must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.retries < 0:
            raise ValueError(f"key 'retries': must be >= 0, got {self.retries}")


class Task(abc.ABC):
    """How to do one kind of job. Subclasses must be picklable (they are sent to worker processes)."""

    verb = "done"  # 'rendered', 'simulated', 'evaluated'

    def units(self, job: Job) -> int:
        """Progress units of one job (views, steps); 0 for none."""
        return 0

    def completed(self, job: Job) -> dict | None:
        """The result of finished work for ``job``, judged by the layout's marker (the job is skipped), or None.
        May raise :class:`GcdataError` (e.g. a collision): the job then fails with that reason, untouched."""
        return None

    @abc.abstractmethod
    def run(self, job: Job, progress: Callable[[int], None]) -> dict:
        """Do the job; return its result (JSON-able; a ``warnings`` list is collected into the summary)."""

    def setup_worker(self, threads: int) -> None:
        """Called once in each worker process, before its first job: a task that renders sets its backend up here
        (:func:`gcdata.render.variant.setup_backend`: kernel cache, variant, ``threads``); the engine itself knows
        nothing of it. In-process runs (``workers: 1``) rely on the driver's own set-up."""

    def finished(self, job: Job, result: dict | None, failure: str | None) -> None:
        """Called in the driver after each job that ran (dataset indexes)."""

    def detail(self, key: str, result: dict) -> str | None:
        """One summary line for a result, or None."""
        return None


def describe_failure(e: BaseException, job: Job) -> str:
    """One line: a user-facing error as it is (it names its file), anything else with the job's label and type."""
    if isinstance(e, GcdataError):
        return str(e)
    return f"{job.label}: {type(e).__name__}: {' '.join(str(e).split())}"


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
            summary.done.append(job.key)
            summary.results[job.key] = result
            warns = list(result.get("warnings") or [])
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
        elif options.workers <= 1 or len(todo) <= 1:
            for job in todo:
                try:
                    result = task.run(job, progress.units_done)
                except Exception as e:  # any failure stays with its job
                    trace = None if isinstance(e, GcdataError) else traceback.format_exc()
                    finish(job, None, describe_failure(e, job), trace)
                else:
                    finish(job, result, None)
        else:
            from .local import run_in_workers

            threads = max(1, (os.cpu_count() or 1) // options.workers)
            run_in_workers(todo, task, options.workers, options.worker_max_jobs, threads, progress.units_done, finish)
    finally:
        progress.close()
        summary.seconds = time.perf_counter() - t0
    return summary
