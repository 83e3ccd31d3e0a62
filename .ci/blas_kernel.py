"""Print the kernel numpy's OpenBLAS runs (threadpoolctl) and fail unless it is the one named: ``blas_kernel.py NAME``.

``make test-blas`` calls it under ``OPENBLAS_CORETYPE=NAME`` to show that the variable really changed the kernel."""
import sys

import numpy  # noqa: F401  (loads numpy's OpenBLAS)
from threadpoolctl import threadpool_info

want = sys.argv[1]
libs = [lib for lib in threadpool_info() if lib.get("internal_api") == "openblas"]
for lib in libs:
    print(f"OpenBLAS {lib.get('version')}: kernel {lib.get('architecture')} ({lib.get('filepath')})")
if not libs or any(str(lib.get("architecture")).lower() != want.lower() for lib in libs):
    sys.exit(f"OPENBLAS_CORETYPE={want} did not select the {want} kernel")
