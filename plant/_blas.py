"""One BLAS/LAPACK thread for a block, cheaply: a threadpoolctl controller made once per process.

``threadpoolctl.threadpool_limits`` scans every loaded shared library on each call (with numpy,
scipy and numba loaded that costs more than a short closed-loop run); the controller made here
scans once, after numpy's and scipy's BLAS copies are loaded, and each :func:`limited` block then
only gets and sets the pools' thread counts. A BLAS library loaded later than the first call is not
limited by it (numpy and scipy are the only ones avc uses).
"""
from __future__ import annotations

_controller = None


def controller():
    """The process's threadpoolctl ThreadpoolController (made at the first call)."""
    global _controller
    if _controller is None:
        import numpy  # noqa: F401  (its OpenBLAS)
        import scipy.linalg  # noqa: F401  (scipy's own OpenBLAS copy)
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


def limited(n: int = 1):
    """Context manager: the BLAS/OpenMP pools at ``n`` threads inside the block, restored after."""
    return controller().limit(limits=int(n))
