"""Single-threaded BLAS products on a Python thread pool (robust to a busy co-tenant core); see BlasThreads."""
from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import threading
from pathlib import Path

import numpy as np


class BlasThreads:
    """Run float32 matmuls as single-threaded BLAS calls on a small Python thread pool.

    The LPIPS Winograd path makes ~200 modest GEMM calls per image pair. With OpenBLAS's own threading every call is a
    barrier between its threads, and when another process holds a core each barrier waits for a scheduler time slice:
    a 2-core machine with one busy core ran the batched product 40x slower (0.9 s instead of 20 ms). So while the
    features are computed, numpy's OpenBLAS is set to one thread (restored after) and the products are split over
    as many Python threads as OpenBLAS had (numpy releases the GIL in matmul). While that is in effect, BLAS calls
    made by other threads of the process run single-threaded too. Without a recognisable OpenBLAS (other
    BLAS builds) the products run as plain ``np.matmul``."""

    _NAMES = [("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
              ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
              ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
              ("openblas_set_num_threads", "openblas_get_num_threads")]

    def __init__(self):
        self._set = self._get = None
        self._pool = None
        self._lock = threading.Lock()
        self._depth = 0
        self._prev = 1
        self.n = 1
        libs = sorted(Path(np.__file__).resolve().parent.parent.glob("numpy.libs/*openblas*"))
        libs += sorted(Path(np.__file__).resolve().parent.glob(".dylibs/*openblas*"))
        for lib_path in libs:
            try:
                lib = ctypes.CDLL(str(lib_path))
            except OSError:
                continue
            for s, g in self._NAMES:
                if hasattr(lib, s) and hasattr(lib, g):
                    self._set, self._get = getattr(lib, s), getattr(lib, g)
                    self._set.argtypes, self._set.restype = [ctypes.c_int], None
                    self._get.argtypes, self._get.restype = [], ctypes.c_int
                    self.n = max(1, int(self._get()))
                    return

    @contextlib.contextmanager
    def single_threaded(self):
        if self._set is None or self.n == 1:
            yield
            return
        with self._lock:  # nested / concurrent users: the first one in saves the setting, the last one out restores
            if self._pool is None:
                self._pool = concurrent.futures.ThreadPoolExecutor(self.n, thread_name_prefix="gceval-blas")
            if self._depth == 0:
                self._prev = int(self._get())
                self._set(1)
            self._depth += 1
        try:
            yield
        finally:
            with self._lock:
                self._depth -= 1
                if self._depth == 0:
                    self._set(self._prev)

    def run(self, jobs):
        """Call the functions ``jobs`` on the pool (in order, here, outside ``single_threaded``)."""
        if self._pool is None or len(jobs) == 1 or self._depth == 0:
            for j in jobs:
                j()
        else:
            for f in [self._pool.submit(j) for j in jobs]:
                f.result()

    def matmul_batched(self, a, b, out):
        """out[i] = a[i] @ b[i], the batch split over the threads."""
        k = max(1, min(self.n, len(a)))
        cuts = np.linspace(0, len(a), k + 1).astype(int)
        self.run([lambda s=slice(cuts[i], cuts[i + 1]): np.matmul(a[s], b[s], out=out[s]) for i in range(k)])

    def matmul_cols(self, a, b, out):
        """out = a @ b with b, out (K, N) split by columns over the threads."""
        k = max(1, min(self.n, b.shape[1] // 256))
        cuts = np.linspace(0, b.shape[1], k + 1).astype(int)
        self.run([lambda s=slice(cuts[i], cuts[i + 1]): np.matmul(a, b[:, s], out=out[:, s]) for i in range(k)])


BLAS = BlasThreads()
