"""Ray backend of :func:`gcdata.engine.run_batch` (``--engine ray [--address ADDRESS]``; ``pip install '.[ray]'``).

The same :class:`gcdata.engine.Task` objects as the local engine: one Ray task per asset, run by a worker that sets
itself up once (the task's ``setup_worker``: variant, thread count, kernel cache) and writes the asset's files with
the same atomic writes, so both engines give the same bytes. The driver submits at most ``workers`` tasks at a time
(``workers: 0`` = as many as the cluster has CPUs for), shows progress per finished asset and collects every failure
into the same summary.

* Recycling: a worker process exits after ``worker_max_jobs`` tasks (Ray's ``max_calls``): Mitsuba leaks memory across
  many scene loads (its issues #1890 and #703).
* A worker that dies (an LLVM abort, an out-of-memory kill) is not the asset's fault: Ray runs the task again on another
  worker up to ``retries`` times (``max_retries``; an exception the task raises is never retried: it is the asset's
  failure and is reported as such), then the asset is recorded as failed, naming the cause.
* Resume is the layout's, as for the local engine: finished assets are skipped by their markers, also after the driver
  was killed (a task the dead driver left running finishes or is cancelled by Ray; its atomic writes leave no torn
  file, and a re-run redoes only what has no marker).

``ray`` is imported only when this engine is used; without it the error says how to install it.
"""
from __future__ import annotations

from typing import Callable

from ..errors import ConfigError

_setup_done = False


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ConfigError("key 'engine': 'ray' needs the ray package: pip install 'garmentcrafter-toolkit[ray]' "
                          "(or pip install ray)") from None
    return ray


def _run_one(task, job, threads: int):
    """Body of the Ray task: set the worker up once (the task's own set-up: it carries what it needs, e.g. the
    kernel cache folder), do the job, return ('done', result) or ('failed', why, trace)."""
    global _setup_done
    from . import run_job

    if not _setup_done:
        task.setup_worker(threads)
        _setup_done = True
    report: Callable[..., None] = lambda n=1: None
    result, failure, trace = run_job(task, job, report)  # a failure is reported, not retried
    return ("done", result, None) if failure is None else ("failed", failure, trace)


def task_options(task, threads: int, max_jobs: int, retries: int) -> dict:
    """The ``ray.remote`` options of one asset's task: its CPUs, one GPU when the task needs one (a CUDA variant:
    Ray then sets the worker's CUDA_VISIBLE_DEVICES to the GPU it was given, and the worker chooses its variant
    itself), recycling and retries."""
    return {"num_cpus": threads, "num_gpus": 1 if task.uses_gpu() else 0, "max_calls": max_jobs or 0,
            "max_retries": retries, "retry_exceptions": False}


def tasks_in_flight(workers: int, resources: dict, threads: int, gpu: bool) -> int:
    """How many tasks the driver keeps submitted: ``workers``, or (0) as many as the cluster's CPUs, or its GPUs for
    GPU tasks. A GPU task on a cluster without GPUs would wait forever: ConfigError instead."""
    gpus = int(resources.get("GPU", 0))
    if gpu and gpus == 0:
        raise ConfigError("key 'variant': a CUDA variant on --engine ray needs GPUs, and the Ray cluster has none "
                          "(ray start --num-gpus N on the GPU nodes, or choose an llvm variant)")
    if workers > 0:
        return workers
    return max(1, gpus) if gpu else max(1, int(resources.get("CPU", 1)) // threads)


def run_on_ray(todo: list, task, workers: int, max_jobs: int, threads: int, retries: int, address: str | None,
               progress: Callable[[int], None], finish: Callable) -> dict:
    """Run ``todo`` as Ray tasks; ``finish(job, result, failure, trace)`` per job, in completion order. Returns what
    the run used (Ray version, address, CPUs) for the summary."""
    ray = _import_ray()
    started_here = False
    if not ray.is_initialized():
        kw = {"address": address} if address else {"num_cpus": max(1, workers) * threads}
        ray.init(**kw, include_dashboard=False, log_to_driver=False, configure_logging=False)
        started_here = True
    try:
        resources = ray.cluster_resources()
        cpus = int(resources.get("CPU", 1))
        in_flight_max = tasks_in_flight(workers, resources, threads, task.uses_gpu())
        remote = ray.remote(**task_options(task, threads, max_jobs, retries))(_run_one)
        task_ref = ray.put(task)
        pending = list(todo)
        running: dict = {}
        while pending or running:
            while pending and len(running) < in_flight_max:
                job = pending.pop(0)
                running[remote.remote(task_ref, job, threads)] = job
            done, _ = ray.wait(list(running), num_returns=1)
            for ref in done:
                job = running.pop(ref)
                try:
                    kind, payload, trace = ray.get(ref)
                except ray.exceptions.RayError as e:  # the worker died on every try: the asset is recorded failed
                    cause = type(e).__name__
                    finish(job, None, f"{job.label}: Ray worker died while working on this asset ({cause}; tried "
                                      f"{retries + 1} times)", None)
                    continue
                if kind == "done":
                    progress(task.units(job))
                    finish(job, payload, None, None)
                else:
                    finish(job, None, payload, trace)
        return {"engine": "ray", "ray": ray.__version__, "address": address or "local", "cpus": cpus,
                "gpus": int(resources.get("GPU", 0)), "gpu_per_task": task.uses_gpu(), "tasks_in_flight": in_flight_max}
    finally:
        if started_here:
            ray.shutdown()
