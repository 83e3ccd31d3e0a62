"""Worker processes on this machine for :func:`gcdata.engine.run_batch`.

``workers`` spawned processes (never forked: Dr.Jit/Mitsuba state must not be copied) each take one job at a time
from their own inbox and report progress and results on a shared queue. A worker lives across jobs and exits after
``max_jobs`` (0: never), and the driver starts a fresh one when work remains; a worker that dies (a crash, an
out-of-memory kill) fails the job it held and only that one. Workers die with the driver: on Linux the kernel kills
them when it exits (``PR_SET_PDEATHSIG``), elsewhere they notice within a second while idle.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import sys
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable


def _die_with_parent(parent_pid: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the driver is already gone
        os._exit(1)


def _exit_reason(code: int | None) -> str:
    """'exit code 3', or the signal that killed a process ('killed by SIGSEGV')."""
    import signal

    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            pass
    return f"exit code {code}"


def _worker_main(task, threads: int, inbox, outbox, max_jobs: int, wid: int, parent_pid: int) -> None:
    from ..engine import run_job

    _die_with_parent(parent_pid)
    task.setup_worker(threads)
    done = 0
    while max_jobs == 0 or done < max_jobs:
        try:
            job = inbox.get(timeout=1.0)
        except queue_mod.Empty:
            if os.getppid() != parent_pid:
                return
            continue
        if job is None:
            return
        report: Callable[..., None] = lambda n=1: outbox.put(("progress", wid, n))
        result, failure, trace = run_job(task, job, report)
        outbox.put(("done", wid, result, None) if failure is None else ("failed", wid, failure, trace))
        done += 1


@dataclass
class _Worker:
    wid: int
    process: Any  # a multiprocessing Process of the spawn context
    inbox: Any  # its multiprocessing Queue
    job: Any = None
    jobs_taken: int = 0
    pending_msgs: list = field(default_factory=list)
    device: str | None = None  # the GPU it is pinned to (CUDA_VISIBLE_DEVICES), if any


def run_in_workers(todo: list, task, workers: int, max_jobs: int, threads: int, progress: Callable[[int], None],
                   finish: Callable, devices: list[str] | None = None) -> None:
    """Run ``todo`` on up to ``workers`` processes; ``finish(job, result, failure, trace)`` per job. ``devices``: one
    worker per device, started with ``CUDA_VISIBLE_DEVICES`` set to it (so it sees that GPU alone, as device 0); a
    recycled or dead worker's replacement takes the device it freed."""
    ctx = mp.get_context("spawn")
    outbox = ctx.Queue()
    pending = deque(todo)
    pool: dict[int, _Worker] = {}
    next_id = 0

    def start() -> None:
        nonlocal next_id
        inbox = ctx.Queue()
        p = ctx.Process(target=_worker_main, args=(task, threads, inbox, outbox, max_jobs, next_id, os.getpid()),
                        daemon=True, name=f"gcdata-worker-{next_id}")
        device = None
        if devices:
            device = next(d for d in devices if d not in {w.device for w in pool.values()})
            # the child inherits the environment at start: CUDA reads it when it initialises, before any task code
            saved = os.environ.get("CUDA_VISIBLE_DEVICES")
            os.environ["CUDA_VISIBLE_DEVICES"] = device
            try:
                p.start()
            finally:
                if saved is None:
                    os.environ.pop("CUDA_VISIBLE_DEVICES", None)
                else:
                    os.environ["CUDA_VISIBLE_DEVICES"] = saved
        else:
            p.start()
        pool[next_id] = _Worker(next_id, p, inbox, device=device)
        next_id += 1

    def handle(msg) -> None:
        kind, wid = msg[0], msg[1]
        w = pool.get(wid)
        if kind == "progress":
            progress(msg[2])
            return
        if w is None or w.job is None:
            return
        job, w.job = w.job, None
        if kind == "done":
            finish(job, msg[2], None, None)
        else:
            finish(job, None, msg[2], msg[3])

    def drain(block: bool) -> None:
        try:
            handle(outbox.get(timeout=0.2) if block else outbox.get_nowait())
            while True:
                handle(outbox.get_nowait())
        except queue_mod.Empty:
            pass

    try:
        while pending or any(w.job is not None for w in pool.values()):
            # retire workers that took their last job and finished it; start fresh ones while work remains
            for w in list(pool.values()):
                if w.job is None and max_jobs and w.jobs_taken >= max_jobs:
                    w.process.join(timeout=5)
                    if not w.process.is_alive():
                        del pool[w.wid]
            idle = [w for w in pool.values() if w.job is None and not (max_jobs and w.jobs_taken >= max_jobs)]
            while pending and len(pool) < workers and len(idle) < len(pending):
                start()
                idle.append(pool[next_id - 1])
            for w in idle:
                if not pending:
                    break
                w.job = pending.popleft()
                w.jobs_taken += 1
                w.inbox.put(w.job)
            drain(block=True)
            for w in list(pool.values()):
                if not w.process.is_alive():
                    drain(block=False)  # a result it sent just before exiting
                    if w.job is not None:
                        job, w.job = w.job, None
                        finish(job, None, f"{job.label}: worker process died ({_exit_reason(w.process.exitcode)}) "
                                          f"while working on this asset", None)
                    del pool[w.wid]
    finally:
        for w in pool.values():
            try:
                w.inbox.put(None)
            except (OSError, ValueError):
                pass
        for w in pool.values():
            w.process.join(timeout=2)
            if w.process.is_alive():
                w.process.terminate()
                w.process.join(timeout=2)
