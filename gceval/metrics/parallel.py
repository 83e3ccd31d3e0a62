"""Deterministic parallel BLAS work for the image metrics: single-threaded BLAS calls, a fixed split, a thread pool.

Why: the LPIPS Winograd path and the SSIM filter make many modest GEMM calls. With OpenBLAS's own threading every
call is a barrier between its threads, and when another process holds a core each barrier waits for a scheduler
time slice (a 2-core machine with one busy core ran the batched product 40x slower). Worse for scoring, a threaded
GEMM splits its rows/columns by the thread count, and rows in a tail block can go through another micro-kernel
(another summation order): the bits of a result would depend on the thread count.

So while :meth:`SingleThreadedBlas.__call__` is in effect, the process's BLAS libraries run one thread each
(threadpoolctl sets it and restores the previous limits when the last concurrent user leaves; BLAS calls made
meanwhile by other threads of the process run single-threaded too), and the caller splits its products into jobs
whose shapes depend only on the data's shape, never on the number of threads, and runs them with :meth:`run` on a
pool of as many Python threads as BLAS had before (numpy releases the GIL in matmul). Each job's bits are then the
same whichever thread runs it and however loaded the machine is.
"""
from __future__ import annotations

import concurrent.futures
import contextlib
import os
import threading

from threadpoolctl import ThreadpoolController


class SingleThreadedBlas:
    """``with BLAS(): BLAS.run(jobs)``: run the callables ``jobs`` (each a few single-threaded BLAS calls) on a pool."""

    def __init__(self):
        self._lock = threading.Lock()
        self._controller: ThreadpoolController | None = None
        self._limiter = None
        self._depth = 0
        self._pools: dict[int, concurrent.futures.ThreadPoolExecutor] = {}
        self._local = threading.local()

    def _blas_threads(self) -> int:
        if self._controller is None:
            self._controller = ThreadpoolController()
        info = self._controller.select(user_api="blas").info()
        return max([1] + [int(lib["num_threads"]) for lib in info])

    @contextlib.contextmanager
    def __call__(self):
        with self._lock:  # nested / concurrent users: the first one in sets the limit, the last one out restores it
            if self._depth == 0:
                self._workers = self._blas_threads()
                self._limiter = self._controller.limit(limits=1, user_api="blas")
            self._depth += 1
            workers = self._workers
        prev = getattr(self._local, "workers", None)
        self._local.workers = workers
        try:
            yield
        finally:
            self._local.workers = prev
            with self._lock:
                self._depth -= 1
                if self._depth == 0:
                    self._limiter.restore_original_limits()
                    self._limiter = None

    def run(self, jobs) -> None:
        """Call every function of ``jobs`` (on the pool inside ``with BLAS():``, in order here outside it)."""
        workers = getattr(self._local, "workers", None) or 1
        if workers == 1 or len(jobs) <= 1 or threading.current_thread().name.startswith("gceval-blas"):
            for j in jobs:
                j()
            return
        with self._lock:
            pool = self._pools.get(workers)
            if pool is None:
                pool = self._pools[workers] = concurrent.futures.ThreadPoolExecutor(
                    workers, thread_name_prefix="gceval-blas")
        for f in [pool.submit(j) for j in jobs]:
            f.result()


BLAS = SingleThreadedBlas()


def _after_fork_in_child():
    # a forked worker inherits the pools' bookkeeping but not their threads
    BLAS._lock = threading.Lock()
    BLAS._pools = {}
    BLAS._depth = 0
    BLAS._limiter = None
    BLAS._local = threading.local()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
